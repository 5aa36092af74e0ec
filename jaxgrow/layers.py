"""Radially layered tubes: the material layers' interfaces, moduli and growth.

A layered tube A ≤ R ≤ B is split at reference radii A < C_1 < … < C_k < B into k + 1
layers (inner first). Layer i has shear modulus μ_i = m_i·μ and bulk-like modulus
κ_i = m_i·κ (the same κ/μ in every layer, so every layer is nearly incompressible), and grows
isotropically by

    g_i = 1 + s_i (g − 1),

where g is the path's load parameter and s_i the layer's growth share (1: the layer grows with
g; 0: it does not grow). The mucosa of an airway or a gut (a thin, stiff inner layer on a soft
submucosa) is :meth:`Layers.inner_layer` with thickness fraction T = (C − A)/(B − A) and
modulus ratio M = μ_inner/μ_outer; stresses are then in units of the outer layer's μ.

The mesh puts a node ring on every interface (:func:`jaxgrow.mesh.annulus_mesh` with
``interfaces=``), so no element straddles one and each element has one material.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["Layers", "GROW_CHOICES", "fitted_radial_positions"]

#: ``--grow`` choices of a two-layer tube: both layers grow, or only the inner one.
GROW_CHOICES = ("both", "inner")


def fitted_radial_positions(ab: float, n_r: int, grading: float, interfaces=(),
                            min_layer_cells: int = 4):
    """(R (n_r + 1,), rings): the graded radii R_j = A + h (j/n_r)^grading with one node ring
    moved onto each interface radius (``rings``: their indices) and the cells between two
    fixed rings rescaled affinely, which keeps the grading inside each layer.

    Each interface takes the ring nearest to it, moved where needed so that every layer has at
    least min(``min_layer_cells``, n_r // (k + 1)) cells (k interfaces): a thin stiff layer
    bends, and linear triangles need several cells across it. ``ValueError`` when an interface
    lies outside (A, B) or n_r cannot give every layer a cell."""
    s = (np.arange(n_r + 1) / n_r) ** grading
    R = ab + (1.0 - ab) * s
    radii = [float(c) for c in interfaces]
    if not radii:
        return R, ()
    if any(not (np.isfinite(c) and ab < c < 1.0) for c in radii) or radii != sorted(set(radii)):
        raise ValueError(f"layer interfaces must be increasing radii inside (A, B) = ({ab:g}, 1); "
                         f"got {tuple(radii)}")
    k = len(radii)
    m = min(int(min_layer_cells), n_r // (k + 1))
    if m < 1:
        raise ValueError(f"n_r = {n_r} cells cannot give each of {k + 1} layers a cell; "
                         "raise n_r")
    rings, prev = [], 0
    for i, c in enumerate(radii):
        j = int(np.argmin(np.abs(R - c)))
        j = min(max(j, prev + m), n_r - m * (k - i))
        rings.append(j)
        prev = j
    fixed_j, fixed_r = [0] + rings + [n_r], [ab] + radii + [1.0]
    out = R.copy()
    for (j0, r0), (j1, r1) in zip(zip(fixed_j, fixed_r), zip(fixed_j[1:], fixed_r[1:])):
        t = (R[j0:j1 + 1] - R[j0]) / (R[j1] - R[j0])
        out[j0:j1 + 1] = r0 + (r1 - r0) * t
    return out, tuple(rings)


@dataclasses.dataclass(frozen=True)
class Layers:
    """Material layers of a tube (frozen configuration, lengths in units of B).

    Attributes:
        radii: (k,) increasing interface reference radii C_j/B.
        mu: (k + 1,) each layer's moduli relative to the reference material (μ, κ).
        share: (k + 1,) each layer's growth share s_i (g_i = 1 + s_i (g − 1)).
    """

    radii: tuple
    mu: tuple
    share: tuple

    def __post_init__(self):
        radii = tuple(float(c) for c in self.radii)
        mu = tuple(float(m) for m in self.mu)
        share = tuple(float(s) for s in self.share)
        object.__setattr__(self, "radii", radii)
        object.__setattr__(self, "mu", mu)
        object.__setattr__(self, "share", share)
        if len(mu) != len(radii) + 1 or len(share) != len(radii) + 1:
            raise ValueError(f"{len(radii)} interfaces need {len(radii) + 1} moduli and growth "
                             f"shares; got {len(mu)} and {len(share)}")
        if any(not (math.isfinite(m) and m > 0) for m in mu):
            raise ValueError(f"layer moduli must be finite and > 0; got {mu}")
        if any(not (math.isfinite(s) and 0.0 <= s <= 1.0) for s in share):
            raise ValueError(f"growth shares must lie in [0, 1]; got {share}")
        if any(not math.isfinite(c) for c in radii) or list(radii) != sorted(set(radii)):
            raise ValueError(f"interface radii must be finite and increasing; got {radii}")

    @classmethod
    def inner_layer(cls, ab: float, thickness: float, mu_ratio: float,
                    grow: str = "both") -> "Layers":
        """Two layers: an inner one of thickness fraction T = (C − A)/(B − A) in (0, 1) and
        modulus μ_inner = M·μ_outer; ``grow`` "both" (both layers grow with g) or "inner"
        (only the inner layer grows; the outer one keeps g = 1)."""
        if not (math.isfinite(thickness) and 0.0 < thickness < 1.0):
            raise ValueError(f"the inner layer's thickness fraction T must lie in (0, 1); "
                             f"got {thickness}")
        if not (math.isfinite(mu_ratio) and mu_ratio > 0):
            raise ValueError(f"the modulus ratio μ_inner/μ_outer must be finite and > 0; "
                             f"got {mu_ratio}")
        if grow not in GROW_CHOICES:
            raise ValueError(f"grow must be one of {GROW_CHOICES}; got {grow!r}")
        c = ab + thickness * (1.0 - ab)
        return cls(radii=(c,), mu=(float(mu_ratio), 1.0),
                   share=(1.0, 1.0 if grow == "both" else 0.0))

    @property
    def n_layers(self) -> int:
        return len(self.mu)

    @property
    def uniform_growth(self) -> bool:
        """True when every layer takes the whole load parameter g."""
        return all(s == 1.0 for s in self.share)

    def bounds(self, ab: float) -> np.ndarray:
        """(k + 2,) layer bounds A, C_1, …, C_k, B."""
        return np.asarray([ab, *self.radii, 1.0], float)

    def layer_growth(self, g) -> np.ndarray:
        """(k + 1,) g_i = 1 + s_i (g − 1) (exactly g where s_i = 1)."""
        return np.asarray([g if s == 1.0 else 1.0 + s * (g - 1.0) for s in self.share], float)

    def check_mesh(self, mesh) -> None:
        """Raise ``ValueError`` unless ``mesh`` has a node ring on each interface."""
        have = mesh.interface_radii()
        if len(have) != len(self.radii) or not np.allclose(have, self.radii, rtol=0,
                                                             atol=1e-12):
            raise ValueError(
                f"the mesh's layer interfaces {tuple(float(c) for c in have)} are not the layers' "
                f"{self.radii}: build it with annulus_mesh(..., interfaces=layers.radii)")
        outer = float(mesh.layer_radii()[-1])
        if not all(mesh.ab < c < outer for c in self.radii):
            raise ValueError(f"layer interfaces {self.radii} must lie inside the mesh's "
                             f"({mesh.ab:g}, {outer:g})")

    def element_values(self, mesh):
        """((E,) relative moduli, (E,) growth shares) of ``mesh``'s elements."""
        self.check_mesh(mesh)
        layer = mesh.material_layer()
        return np.asarray(self.mu)[layer], np.asarray(self.share)[layer]

    def tube_arrays(self, mesh):
        """((E,) relative moduli, (E,) growth shares or None where every layer grows with g):
        what :class:`jaxgrow.model.ConfinedTube` needs."""
        stiffness, share = self.element_values(mesh)
        return stiffness, (None if self.uniform_growth else share)

    def describe(self) -> dict:
        """JSON-ready description (for results files)."""
        return {"interfaces": list(self.radii), "mu_relative": list(self.mu),
                "growth_share": list(self.share)}
