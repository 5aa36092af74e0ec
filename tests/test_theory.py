"""Closed-form base state (jaxgrow.theory) against MODEL.md's tables and independent identities."""

import numpy as np
import pytest

from jaxgrow import theory

# MODEL.md, "Reference values": A/B -> (g_c, g_close), δ = 0.
CRITICAL_TABLE = [
    (0.5, 1.08200, 1.15470),
    (0.6, 1.12509, 1.25000),
    (0.7, 1.18331, 1.40028),
    (0.75, 1.21999, 1.51186),
    (0.8, 1.26323, 1.66667),
    (0.9, 1.37686, 2.29416),
]

# MODEL.md, A/B = 0.6, δ = 0: g -> (a/B, σθθ(a)/μ, σrr(B)/μ, σθθ(B)/μ).
STRESS_TABLE = [
    (1.05, 0.542586, -0.606417, -0.223415, -0.418886),
    (1.10, 0.474974, -1.412945, -0.594096, -0.977650),
    (1.15, 0.391918, -2.776988, -1.314431, -1.880787),
    (1.20, 0.280000, -6.461010, -3.348263, -4.093818),
]

TOL = 1e-5


@pytest.mark.parametrize("ab, gc, gclose", CRITICAL_TABLE)
def test_critical_growth_table(ab, gc, gclose):
    assert abs(theory.g_crease(ab) - gc) < TOL
    assert abs(theory.g_close(ab) - gclose) < TOL


@pytest.mark.parametrize("g, a, stt_a, srr_b, stt_b", STRESS_TABLE)
def test_stress_table(g, a, stt_a, srr_b, stt_b):
    ab = 0.6
    assert abs(theory.inner_radius(g, ab) - a) < TOL
    assert abs(theory.sigma_tt_inner(g, ab) - stt_a) < TOL
    assert abs(theory.sigma_rr_outer(g, ab) - srr_b) < TOL
    # outer surface r = Rc = B = 1 for δ = 0
    assert abs(theory.sigma_rr(1.0, g, ab) - srr_b) < TOL
    assert abs(theory.sigma_tt(1.0, g, ab) - stt_b) < TOL


@pytest.mark.parametrize(
    "gap, g_contact, g_c, g_close",
    [(0.2, 1.08, 1.21509, None), (0.8, 1.32, 1.48512, 1.65)],
)
def test_gap_table(gap, g_contact, g_c, g_close):
    ab = 0.6
    assert abs(theory.g_contact(ab, gap) - g_contact) < TOL
    assert abs(theory.g_crease(ab, gap) - g_c) < TOL
    if g_close is not None:
        assert abs(theory.g_close(ab, gap) - g_close) < TOL


def test_gap_contact_formula_and_zero_gap():
    # Rc/B = 1 + (δ/h)(1 − A/B); δ = 0 recovers contact at g = 1
    ab = np.array([0.5, 0.6, 0.9])
    gap = np.array([0.0, 0.3, 1.7])
    np.testing.assert_allclose(theory.g_contact(ab, gap), 1.0 + gap * (1.0 - ab), rtol=0, atol=1e-15)
    np.testing.assert_allclose(theory.g_contact(ab), 1.0, atol=0)


@pytest.mark.parametrize("ab, gap", [(0.6, 0.0), (0.75, 0.0), (0.6, 0.5)])
def test_inner_surface_traction_free(ab, gap):
    g = np.linspace(theory.g_contact(ab, gap) + 0.01, 0.98 * theory.g_close(ab, gap), 7)
    a = theory.inner_radius(g, ab, gap)
    np.testing.assert_allclose(theory.sigma_rr(a, g, ab, gap), 0.0, atol=1e-13)


@pytest.mark.parametrize("ab, gap, g", [(0.6, 0.0, 1.15), (0.9, 0.0, 1.5), (0.6, 0.8, 1.5)])
def test_radial_equilibrium_by_finite_differences(ab, gap, g):
    """dσrr/dr = (σθθ − σrr)/r through the wall (plane-strain equilibrium, no body force)."""
    a = float(theory.inner_radius(g, ab, gap))
    rc = float(theory.confinement_radius(ab, gap))
    r = np.linspace(a + 0.05 * (rc - a), rc - 0.05 * (rc - a), 9)
    h = 1e-5
    dsrr = (theory.sigma_rr(r + h, g, ab, gap) - theory.sigma_rr(r - h, g, ab, gap)) / (2 * h)
    rhs = (theory.sigma_tt(r, g, ab, gap) - theory.sigma_rr(r, g, ab, gap)) / r
    np.testing.assert_allclose(dsrr, rhs, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize("ab, gap, g", [(0.6, 0.0, 1.1), (0.8, 0.3, 1.4)])
def test_hoop_minus_radial_equals_neo_hookean_from_stretches(ab, gap, g):
    """σθθ − σrr = μ(λθ² − λr²) for the incompressible neo-Hookean, with λ from stretches()."""
    R = np.linspace(ab, 1.0, 11)
    lam_r, lam_t = theory.stretches(R, g, ab, gap)
    r = theory.deformed_radius(R, g, ab, gap)
    diff = theory.sigma_tt(r, g, ab, gap) - theory.sigma_rr(r, g, ab, gap)
    np.testing.assert_allclose(diff, lam_t**2 - lam_r**2, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("ab, gap", [(0.5, 0.0), (0.6, 0.0), (0.9, 0.0), (0.6, 0.2), (0.6, 0.8)])
def test_crease_criterion_at_g_crease(ab, gap):
    gc = theory.g_crease(ab, gap)
    assert abs(theory.stretch_ratio_inner(gc, ab, gap) - theory.CREASE_STRETCH_RATIO) < 1e-12
    # the same ratio from the stretches at R = A
    lam_r, lam_t = theory.stretches(ab, gc, ab, gap)
    assert abs(lam_r / lam_t - 2.4) < 1e-12


@pytest.mark.parametrize("ab, gap", [(0.6, 0.0), (0.75, 0.0), (0.6, 0.8)])
def test_lumen_closes_at_g_close(ab, gap):
    gcl = theory.g_close(ab, gap)
    assert abs(theory.inner_radius(gcl, ab, gap)) < 1e-7
    assert theory.inner_radius(gcl * (1 - 1e-6), ab, gap) > 0
    assert np.isnan(theory.inner_radius(gcl * 1.01, ab, gap))


@pytest.mark.parametrize("ab, gap, g", [(0.6, 0.0, 1.1), (0.75, 0.0, 1.3), (0.6, 0.8, 1.45)])
def test_incompressibility_and_boundary_radii(ab, gap, g):
    R = np.linspace(ab, 1.0, 13)
    lam_r, lam_t = theory.stretches(R, g, ab, gap)
    np.testing.assert_allclose(lam_r * lam_t, 1.0, rtol=1e-13)
    # λθ = r/(gR) must agree with the mapped radius, and the outer radius sits on the wall
    r = theory.deformed_radius(R, g, ab, gap)
    np.testing.assert_allclose(lam_t, r / (g * R), rtol=1e-13)
    assert abs(r[-1] - theory.confinement_radius(ab, gap)) < 1e-13
    assert abs(r[0] - theory.inner_radius(g, ab, gap)) < 1e-13
    # area conservation of the grown annulus: π(Rc² − a²) = g² π(B² − A²)
    assert abs((r[-1] ** 2 - r[0] ** 2) - g**2 * (1 - ab**2)) < 1e-12
    # λr = dr/d(gR): differentiate the mapping numerically
    eps = 1e-6
    Rm = R[1:-1]
    drdR = (theory.deformed_radius(Rm + eps, g, ab, gap) - theory.deformed_radius(Rm - eps, g, ab, gap)) / (2 * eps)
    np.testing.assert_allclose(drdR / g, lam_r[1:-1], rtol=1e-8)


def test_free_growth_before_contact_is_stress_free():
    ab, gap = 0.6, 0.5
    g = 0.99 * theory.g_contact(ab, gap)
    R = np.linspace(ab, 1, 5)
    np.testing.assert_allclose(theory.deformed_radius(R, g, ab, gap), g * R, rtol=1e-15)
    lam_r, lam_t = theory.stretches(R, g, ab, gap)
    np.testing.assert_allclose(lam_r, 1.0, rtol=1e-14)
    np.testing.assert_allclose(lam_t, 1.0, rtol=1e-14)
    assert theory.inner_radius(g, ab, gap) == pytest.approx(g * ab, rel=1e-15)
    assert theory.sigma_rr(g * 0.8, g, ab, gap) == 0.0
    assert theory.sigma_tt(g * 0.8, g, ab, gap) == 0.0
    assert theory.stretch_ratio_inner(g, ab, gap) == pytest.approx(1.0, rel=1e-14)


def test_radius_continuous_at_contact():
    ab, gap = 0.6, 0.5
    gc = float(theory.g_contact(ab, gap))
    R = np.linspace(ab, 1, 5)
    below = theory.deformed_radius(R, gc * (1 - 1e-10), ab, gap)
    above = theory.deformed_radius(R, gc * (1 + 1e-10), ab, gap)
    np.testing.assert_allclose(below, above, atol=1e-8)


def test_vectorisation_matches_scalar_loops():
    g = np.array([1.05, 1.1, 1.15, 1.2])
    ab = np.array([0.6, 0.65, 0.7, 0.75])
    gap = np.array([0.0, 0.0, 0.05, 0.0])
    r = np.array([0.9, 0.95, 0.92, 0.99])
    funcs = {
        "g_crease": (lambda i: (ab[i], gap[i]), theory.g_crease, (ab, gap)),
        "g_close": (lambda i: (ab[i], gap[i]), theory.g_close, (ab, gap)),
        "inner_radius": (lambda i: (g[i], ab[i], gap[i]), theory.inner_radius, (g, ab, gap)),
        "sigma_rr": (lambda i: (r[i], g[i], ab[i], gap[i]), theory.sigma_rr, (r, g, ab, gap)),
        "sigma_tt": (lambda i: (r[i], g[i], ab[i], gap[i]), theory.sigma_tt, (r, g, ab, gap)),
        "sigma_tt_inner": (lambda i: (g[i], ab[i], gap[i]), theory.sigma_tt_inner, (g, ab, gap)),
        "sigma_rr_outer": (lambda i: (g[i], ab[i], gap[i]), theory.sigma_rr_outer, (g, ab, gap)),
        "stretch_ratio_inner": (lambda i: (g[i], ab[i], gap[i]), theory.stretch_ratio_inner, (g, ab, gap)),
    }
    for name, (scalar_args, f, vec_args) in funcs.items():
        vec = f(*vec_args)
        loop = np.array([float(f(*scalar_args(i))) for i in range(len(g))])
        np.testing.assert_allclose(vec, loop, rtol=1e-15, atol=0, err_msg=name)
    # broadcasting: a radius profile (n,) against a growth column (m, 1)
    rr = np.linspace(0.5, 1.0, 6)
    gg = np.array([[1.05], [1.1]])
    grid = theory.sigma_tt(rr, gg, 0.6)
    assert grid.shape == (2, 6)
    for i in range(2):
        for k in range(6):
            assert grid[i, k] == pytest.approx(float(theory.sigma_tt(rr[k], gg[i, 0], 0.6)), rel=1e-15)
    lam_r, lam_t = theory.stretches(np.linspace(0.6, 1, 4), gg, 0.6)
    assert lam_r.shape == lam_t.shape == (2, 4)


@pytest.mark.parametrize(
    "ab, gap",
    [(0.0, 0.0), (-0.2, 0.0), (1.0, 0.0), (1.3, 0.0), (np.nan, 0.0), (np.inf, 0.0),
     (0.6, -0.1), (0.6, np.nan), (0.6, np.inf), ([0.5, 1.0], 0.0)],
)
def test_validate_geometry_rejects(ab, gap):
    with pytest.raises(ValueError):
        theory.validate_geometry(ab, gap)


@pytest.mark.parametrize("ab, gap", [(0.01, 0.0), (0.6, 0.0), (0.99, 2.0), ([0.5, 0.9], [0.0, 1.0])])
def test_validate_geometry_accepts(ab, gap):
    assert theory.validate_geometry(ab, gap) is None
