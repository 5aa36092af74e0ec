"""jaxgrow: differentiable finite-element mechanics in JAX for growing soft tissue.

Importing jaxgrow changes no JAX setting. Solves need float64: enable it at your entry point
with ``jax.config.update("jax_enable_x64", True)`` (the CLI, tests and notebooks do).
"""

__version__ = "0.1.0"

from . import theory  # noqa: F401
from .layers import Layers  # noqa: F401
from .mesh import AnnulusMesh, annulus_mesh  # noqa: F401
from .contact_tube import ContactTube  # noqa: F401
from .model import ConfinedTube, Growth, GrowthPath, PathStatus, SolveFailed, TubeParams  # noqa: F401
from .solvers.newton import NewtonOptions, NewtonStatus  # noqa: F401

__all__ = ["theory", "Layers", "AnnulusMesh", "annulus_mesh", "ConfinedTube", "ContactTube", "Growth",
           "GrowthPath", "PathStatus", "SolveFailed", "TubeParams", "NewtonOptions",
           "NewtonStatus"]
