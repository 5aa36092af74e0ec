"""The confined tube's physics as pure functions: parameters and growth (:mod:`.params`),
energy and Hessian assembly (:mod:`.energy`), step bounds and retraction (:mod:`.feasibility`),
observables (:mod:`.observables`), stability operators (:mod:`.modes`), self-contact data
(:mod:`.contact`) and path events (:mod:`.events`). Nothing here drives a solve: see
:mod:`jaxgrow.drivers`."""

from .contact import ContactData, ContactOptions  # noqa: F401
from .events import lumen_angles_deg, lumen_area, path_events, phase_of  # noqa: F401
from .feasibility import FeasibilityOptions  # noqa: F401
from .params import (DEFAULT_KAPPA, DIAGONAL_SHIFT, Growth, TubeParams,  # noqa: F401
                     TubeTopology)

__all__ = ["ContactData", "ContactOptions", "FeasibilityOptions", "DEFAULT_KAPPA",
           "DIAGONAL_SHIFT", "Growth", "TubeParams", "TubeTopology", "lumen_angles_deg",
           "lumen_area", "path_events", "phase_of"]
