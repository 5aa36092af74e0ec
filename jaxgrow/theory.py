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
    "bonded_state",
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
    "LayeredState",
    "layered_state",
    "layered_inner_radius",
    "layered_critical_g",
    "compliant_g_close",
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


# ---------------------------------------------------------------- layered tubes, compliant walls
#
# Incompressible, isotropic growth g_i in layer i (reference radii R_i ≤ R ≤ R_{i+1}):
#
# - (L1) area conservation: r² = g_i² R² + c_i in each layer, c_i fixed by continuity of r,
#   and by the outer radius b at R = B;
# - (L2) equilibrium dσrr/dr = (σθθ − σrr)/r with σθθ − σrr = μ_i (λθ² − λr²),
#   λθ = r/(g_i R) = 1/λr, integrated from σrr(a) = 0:
#   σrr(R) = σrr(R_i) + μ_i [ln(R/R_i) − ln(r/r_i) − (c_i/2)(r⁻² − r_i⁻²)]
#   (M4 for one layer, whose c is −c_i);
# - (L3) the outer radius b: a rigid wall of radius Rc holds b = Rc once the traction-free b
#   (σrr(B) = 0) exceeds Rc; an elastic confinement Rc ≤ R ≤ D (modulus μ_c, not growing,
#   traction free at R = D) is the same equations for one more layer with g = 1, and b solves
#   σrr_tube(B) = σrr_confinement(Rc) once b > Rc (bonded and frictionless are the same in the
#   axisymmetric state).


def _layer_arrays(g, ab, layers):
    """(bounds (k + 2,), g_i (k + 1,), μ_i (k + 1,)) of a tube with ``layers`` (None: one)."""
    if layers is None:
        return np.asarray([ab, 1.0]), np.asarray([float(g)]), np.asarray([1.0])
    return layers.bounds(ab), layers.layer_growth(float(g)), np.asarray(layers.mu, float)


def _profile(b, bounds, gi):
    """(r at the bounds (k + 2,), c_i (k + 1,)) from the outer radius b (L1), or None when the
    lumen would have closed (a² ≤ 0)."""
    r = np.empty(len(bounds))
    c = np.empty(len(gi))
    r2 = b * b
    r[-1] = b
    for i in range(len(gi) - 1, -1, -1):
        c[i] = r2 - gi[i] ** 2 * bounds[i + 1] ** 2
        r2 = gi[i] ** 2 * bounds[i] ** 2 + c[i]
        if r2 <= 0:
            return None
        r[i] = np.sqrt(r2)
    return r, c


def _sigma_rr_bounds(r, c, bounds, mu_i):
    """σrr/μ at each bound (L2), σrr(a) = 0."""
    s = np.zeros(len(bounds))
    for i in range(len(mu_i)):
        R0, R1, r0, r1 = bounds[i], bounds[i + 1], r[i], r[i + 1]
        s[i + 1] = s[i] + mu_i[i] * (np.log(R1 / R0) - np.log(r1 / r0)
                                     - 0.5 * c[i] * (r1**-2 - r0**-2))
    return s


def _confinement_sigma(b, rc, outer, mu_c):
    """σrr/μ at the confinement's inner surface (deformed radius b ≥ Rc), traction free at D."""
    c = b * b - rc * rc
    d = np.sqrt(outer * outer + c)
    return -mu_c * (np.log(outer / rc) - np.log(d / b) - 0.5 * c * (d**-2 - b**-2))


class LayeredState:
    """The axisymmetric state of a (layered) tube at growth g (closed form, L1–L3).

    Attributes: g; b, a (deformed outer and inner radius); bounds, r_bounds (reference and
    deformed layer bounds); growth (g_i), mu (μ_i/μ); c (L1 constants); sigma_bounds (σrr/μ at
    the bounds); in_contact; pressure (−σrr/μ at the outer surface).
    """

    def __init__(self, g, bounds, gi, mu_i, b, in_contact):
        self.g, self.bounds, self.growth, self.mu = float(g), bounds, gi, mu_i
        self.r_bounds, self.c = _profile(b, bounds, gi)
        self.b, self.a = float(b), float(self.r_bounds[0])
        self.sigma_bounds = _sigma_rr_bounds(self.r_bounds, self.c, bounds, mu_i)
        self.in_contact = bool(in_contact)
        self.pressure = float(-self.sigma_bounds[-1])

    def _layer(self, R):
        return np.clip(np.searchsorted(self.bounds, R, side="right") - 1, 0, len(self.mu) - 1)

    def radius(self, R):
        """Deformed radius r(R) (L1)."""
        R = np.asarray(R, float)
        i = self._layer(R)
        return np.sqrt(self.growth[i] ** 2 * R**2 + self.c[i])

    def stretches(self, R):
        """Elastic stretches (λr, λθ) at reference radius R."""
        R = np.asarray(R, float)
        lam_t = self.radius(R) / (self.growth[self._layer(R)] * R)
        return 1.0 / lam_t, lam_t

    def sigma_rr(self, R):
        """σrr/μ at reference radius R (L2)."""
        R = np.asarray(R, float)
        i = self._layer(R)
        r, r0, R0 = self.radius(R), self.r_bounds[i], self.bounds[i]
        return self.sigma_bounds[i] + self.mu[i] * (
            np.log(R / R0) - np.log(r / r0) - 0.5 * self.c[i] * (r**-2 - r0**-2))

    def sigma_tt(self, R):
        """σθθ/μ at reference radius R: σrr + μ_i (λθ² − λr²)."""
        lam_r, lam_t = self.stretches(R)
        return self.sigma_rr(R) + self.mu[self._layer(np.asarray(R, float))] * (
            lam_t**2 - lam_r**2)


def layered_state(g, ab, layers=None, gap=0.0, mu_confinement=None, confinement_outer=None,
                  tol=1e-14) -> LayeredState:
    """Closed-form axisymmetric state of a tube of ``layers`` (None: one material) at growth g
    (scalar), in a rigid wall (``mu_confinement`` None) or in an elastic confinement
    Rc ≤ R ≤ D of modulus μ_c/μ = ``mu_confinement`` and D = ``confinement_outer`` (L3).
    The outer radius b is found by bisection on σrr (monotone in b) to ``tol``."""
    validate_geometry(ab, gap)
    bounds, gi, mu_i = _layer_arrays(g, ab, layers)
    rc = float(confinement_radius(ab, gap))
    elastic = mu_confinement is not None
    if elastic and not (confinement_outer is not None and confinement_outer > rc):
        raise ValueError(f"the confinement's outer radius D must exceed Rc = {rc:g}; "
                         f"got {confinement_outer}")
    b_min = np.sqrt(np.sum(gi**2 * (bounds[1:] ** 2 - bounds[:-1] ** 2)))  # a = 0

    def mismatch(b):
        prof = _profile(b, bounds, gi)
        if prof is None:
            return -np.inf
        s_out = _sigma_rr_bounds(*prof, bounds, mu_i)[-1]
        if elastic and b > rc:
            return s_out - _confinement_sigma(b, rc, confinement_outer, mu_confinement)
        return s_out

    def bisect(lo, hi):
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mismatch(mid) > 0:
                hi = mid
            else:
                lo = mid
            if hi - lo <= tol * hi:
                break
        return 0.5 * (lo + hi)

    if elastic:
        hi = max(2.0 * float(np.max(gi)), 2.0 * rc)
        while mismatch(hi) <= 0:
            hi *= 2.0
        b = bisect(b_min, hi)
        return LayeredState(g, bounds, gi, mu_i, b, b > rc)
    if rc <= b_min:
        raise ValueError(f"the lumen closes before g = {g:g} in a rigid wall of radius {rc:g}")
    if mismatch(rc) > 0:  # the traction-free tube is smaller than the wall: no contact
        return LayeredState(g, bounds, gi, mu_i, bisect(b_min, rc), False)
    return LayeredState(g, bounds, gi, mu_i, rc, True)


def bonded_state(g, ab, layers=None, mu_confinement=1.0, confinement_outer=4.0) -> LayeredState:
    """The tube of :func:`layered_state` bonded in its elastic confinement 1 ≤ R ≤ D (no gap),
    as one layered body A ≤ R ≤ D whose outermost layer is the confinement (modulus
    ``mu_confinement``, no growth), in the same closed form (L1–L3): its deformed outer
    radius is √(D² + b² − 1), b the tube's, and σrr vanishes on it. (No wall: ``in_contact``
    and ``pressure`` describe the traction-free outer surface.)"""
    tube = layered_state(g, ab, layers, 0.0, mu_confinement, confinement_outer)
    outer = float(confinement_outer)
    return LayeredState(g, np.append(tube.bounds, outer), np.append(tube.growth, 1.0),
                        np.append(tube.mu, float(mu_confinement)),
                        np.sqrt(outer**2 + tube.b**2 - 1.0), False)


def layered_inner_radius(g, ab, layers=None, gap=0.0, mu_confinement=None,
                         confinement_outer=None):
    """Deformed inner radius a/B of :func:`layered_state` (vectorised over g)."""
    return np.vectorize(lambda gg: layered_state(gg, ab, layers, gap, mu_confinement,
                                                 confinement_outer).a)(np.asarray(g, float))


def _bisect_g(pred, lo, hi, n=100):
    """Smallest g in (lo, hi] with pred(g) True, pred monotone (False at lo)."""
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if pred(mid) else (mid, hi)
    return hi


def layered_critical_g(ab, layers=None, gap=0.0, ratio=CREASE_STRETCH_RATIO) -> dict:
    """{"g_contact", "g_crease", "g_close"} of a layered tube in a rigid wall (M1, M6, M7 for
    one material or layers that all grow with g; otherwise by bisection on the closed form:
    contact where the traction-free outer radius reaches Rc, closure where
    Σ g_i² (R_{i+1}² − R_i²) = Rc², crease where λr/λθ = ``ratio`` at R = A)."""
    if layers is None or layers.uniform_growth:
        return {"g_contact": float(g_contact(ab, gap)), "g_crease": float(g_crease(ab, gap, ratio)),
                "g_close": float(g_close(ab, gap))}
    rc = float(confinement_radius(ab, gap))
    bounds, share = layers.bounds(ab), np.asarray(layers.share)
    area = lambda g: float(np.sum((1 + share * (g - 1)) ** 2 * np.diff(bounds**2)))  # noqa: E731
    hi = 2.0
    while area(hi) < rc**2:
        hi = 2.0 * hi
    close = _bisect_g(lambda g: area(g) >= rc**2, 1.0, hi)
    contact = _bisect_g(lambda g: layered_state(g, ab, layers, gap).in_contact, 1.0, close)

    def creased(g):
        lam_r, lam_t = layered_state(g, ab, layers, gap).stretches(ab)
        return lam_r / lam_t >= ratio

    g_hi = close * (1 - 1e-9)
    crease = _bisect_g(creased, contact, g_hi) if creased(g_hi) else None
    return {"g_contact": contact, "g_crease": crease, "g_close": close}


def compliant_g_close(ab, layers=None, gap=0.0, mu_confinement=1.0, confinement_outer=4.0,
                      g_max=4.0, n_scan=200):
    """g at which the lumen of a tube in an elastic confinement first closes
    (:func:`layered_state` with its inner radius a ≤ 10⁻³ A), or None where it stays open up to
    ``g_max``. a(g) need not fall monotonically (a soft confinement expands as the tube
    grows), so the first closed g of a scan of ``n_scan`` points is bisected against the
    point before it."""
    def closed(g):
        return layered_state(g, ab, layers, gap, mu_confinement, confinement_outer).a \
            <= 1e-3 * ab

    gs = np.linspace(1.0, g_max, n_scan + 1)
    for lo, hi in zip(gs[:-1], gs[1:]):
        if closed(hi):
            return _bisect_g(closed, lo, hi, n=60)
    return None
