"""Closed-form axisymmetric base state of a growing tube in a rigid circular confinement.

All functions are plain NumPy, vectorised over their arguments (broadcasting), and use
the units of ``../shared/reference/MODEL.md``: lengths in units of the outer reference
radius B (so B = 1), stresses in units of the shear modulus μ. Growth is isotropic,
G = diag(g, g, 1), the material incompressible neo-Hookean, plane strain.

Notation: ``ab`` = A/B (inner/outer reference radius), ``gap`` = δ/h with h = B − A, so the
confinement radius is Rc = B + δ = 1 + gap·(1 − ab).

Equations (MODEL.md, which corrects the paper's typos):

- (M1) contact starts at g = Rc/B;
- (M2) after contact r² = Rc² + g²(R² − B²), inner radius a = sqrt(Rc² − g²(B² − A²))
  (paper Eq. 14 for δ = 0);
- (M3) stretches λr = gR/r, λθ = r/(gR), λz = 1 (paper Eq. 10);
- (M4) σrr/μ = ½[ln((r²+c)/(a²+c)) − ln(r²/a²) + c(r⁻² − a⁻²)], c = g²B² − Rc²
  (paper Eq. 18; for δ = 0, c = B²(g² − 1));
- (M5) σθθ/μ = σrr/μ + r²/(r²+c) − (r²+c)/r² (paper Eq. 19);
- (M6) lumen closure g_close = Rc/sqrt(B² − A²) (paper Eq. 15);
- (M7) crease onset (Hong, Zhao & Suo 2009) λr/λθ = 2.4 at R = A:
  g_c = (Rc/B)·sqrt(2.4/(2.4 − 1.4(A/B)²)) (paper Eq. 22 for δ = 0).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "CREASE_STRETCH_RATIO",
    "confinement_radius",
    "g_contact",
    "g_crease",
    "g_close",
    "inner_radius",
    "deformed_radius",
    "stretches",
    "sigma_rr",
    "sigma_tt",
    "stretch_ratio_inner",
    "sigma_tt_inner",
    "sigma_rr_outer",
    "validate_geometry",
]

#: λr/λθ at the free surface at which a crease nucleates in plane strain (Hong et al. 2009).
CREASE_STRETCH_RATIO = 2.4


def validate_geometry(ab, gap=0.0) -> None:
    """Raise ``ValueError`` naming the argument unless 0 < A/B < 1 and δ/h ≥ 0 (finite)."""
    ab_arr = np.asarray(ab, dtype=float)
    gap_arr = np.asarray(gap, dtype=float)
    if not np.all(np.isfinite(ab_arr)) or np.any(ab_arr <= 0) or np.any(ab_arr >= 1):
        raise ValueError(f"A/B must lie in the open interval (0, 1); got {ab}")
    if not np.all(np.isfinite(gap_arr)) or np.any(gap_arr < 0):
        raise ValueError(f"the gap δ/h must be finite and ≥ 0; got {gap}")


def confinement_radius(ab, gap=0.0):
    """Rc/B = 1 + (δ/h)(1 − A/B)."""
    ab = np.asarray(ab, dtype=float)
    return 1.0 + np.asarray(gap, dtype=float) * (1.0 - ab)


def g_contact(ab, gap=0.0):
    """Growth ratio at which the outer surface first touches the wall, Rc/B (M1)."""
    return confinement_radius(ab, gap)


def g_close(ab, gap=0.0):
    """Growth ratio at which the lumen closes, a = 0: Rc/sqrt(B² − A²) (M6, paper Eq. 15)."""
    ab = np.asarray(ab, dtype=float)
    return confinement_radius(ab, gap) / np.sqrt(1.0 - ab**2)


def g_crease(ab, gap=0.0, ratio=CREASE_STRETCH_RATIO):
    """Crease onset growth ratio from λr/λθ = 2.4 at R = A (M7, paper Eq. 22 with the gap).

    λr/λθ = g²A²/a², so g_c = (Rc/B)·sqrt(ratio/(ratio − (ratio − 1)(A/B)²)).
    """
    ab = np.asarray(ab, dtype=float)
    return confinement_radius(ab, gap) * np.sqrt(ratio / (ratio - (ratio - 1.0) * ab**2))


def _c(g, ab, gap):
    """c = g²B² − Rc² so that r² + c = g²R² (M4)."""
    return np.asarray(g, dtype=float) ** 2 - confinement_radius(ab, gap) ** 2


def inner_radius(g, ab, gap=0.0):
    """Deformed inner radius a/B (M2); free growth gA before contact. NaN past closure."""
    g = np.asarray(g, dtype=float)
    ab = np.asarray(ab, dtype=float)
    rc = confinement_radius(ab, gap)
    a2 = rc**2 - g**2 * (1.0 - ab**2)
    with np.errstate(invalid="ignore"):
        confined = np.sqrt(np.where(a2 >= 0, a2, np.nan))
    return np.where(g <= rc, g * ab, confined)


def deformed_radius(R, g, ab, gap=0.0):
    """Deformed radius r(R)/B of the reference radius R/B (M2; r = gR before contact)."""
    R = np.asarray(R, dtype=float)
    g = np.asarray(g, dtype=float)
    rc = confinement_radius(ab, gap)
    with np.errstate(invalid="ignore"):
        confined = np.sqrt(rc**2 + g**2 * (R**2 - 1.0))
    return np.where(g <= rc, g * R, confined)


def stretches(R, g, ab, gap=0.0):
    """Elastic principal stretches (λr, λθ) at reference radius R (M3)."""
    R = np.asarray(R, dtype=float)
    r = deformed_radius(R, g, ab, gap)
    lam_t = r / (np.asarray(g, dtype=float) * R)
    return 1.0 / lam_t, lam_t


def sigma_rr(r, g, ab, gap=0.0):
    """Radial Cauchy stress σrr/μ at deformed radius r/B (M4, paper Eq. 18); 0 before contact."""
    r = np.asarray(r, dtype=float)
    g = np.asarray(g, dtype=float)
    a = inner_radius(g, ab, gap)
    c = _c(g, ab, gap)
    with np.errstate(invalid="ignore", divide="ignore"):  # the confined branch, unused before contact
        val = 0.5 * (np.log((r**2 + c) / (a**2 + c)) - np.log(r**2 / a**2) + c * (r**-2 - a**-2))
    return np.where(g <= confinement_radius(ab, gap), 0.0, val)


def sigma_tt(r, g, ab, gap=0.0):
    """Hoop Cauchy stress σθθ/μ at deformed radius r/B (M5, paper Eq. 19); 0 before contact."""
    r = np.asarray(r, dtype=float)
    c = _c(g, ab, gap)
    with np.errstate(invalid="ignore", divide="ignore"):  # as in sigma_rr
        val = sigma_rr(r, g, ab, gap) + r**2 / (r**2 + c) - (r**2 + c) / r**2
    return np.where(np.asarray(g) <= confinement_radius(ab, gap), 0.0, val)


def stretch_ratio_inner(g, ab, gap=0.0):
    """λr/λθ at the inner surface R = A: (gA/a)² (M3); 1 before contact."""
    g = np.asarray(g, dtype=float)
    return (g * np.asarray(ab, dtype=float) / inner_radius(g, ab, gap)) ** 2


def sigma_tt_inner(g, ab, gap=0.0):
    """σθθ/μ at the inner surface r = a (M5 with σrr(a) = 0)."""
    return sigma_tt(inner_radius(g, ab, gap), g, ab, gap)


def sigma_rr_outer(g, ab, gap=0.0):
    """σrr/μ at the outer surface r = Rc: the contact pressure on the wall, negative (M4)."""
    return sigma_rr(confinement_radius(ab, gap), g, ab, gap)
