"""Closed forms of layered tubes and compliant confinements (jaxgrow.theory, L1–L3).

References: the single-layer closed forms (M2, M4, M5), equilibrium by finite differences,
incompressibility (area conservation), the traction conditions, and the rigid limit."""

import numpy as np
import pytest

from jaxgrow import theory
from jaxgrow.layers import Layers

AB = 0.6


@pytest.mark.parametrize("g", [1.05, 1.15, 1.2])
@pytest.mark.parametrize("T", [0.2, 0.7])
def test_equal_moduli_reduce_to_the_single_layer_forms(g, T):
    st = theory.layered_state(g, AB, Layers.inner_layer(AB, T, 1.0))
    R = np.linspace(AB, 1.0, 9)
    r = theory.deformed_radius(R, g, AB)
    assert abs(st.a - theory.inner_radius(g, AB)) < 1e-12
    assert np.max(np.abs(st.radius(R) - r)) < 1e-12
    assert np.max(np.abs(st.sigma_rr(R) - theory.sigma_rr(r, g, AB))) < 1e-10
    assert np.max(np.abs(st.sigma_tt(R) - theory.sigma_tt(r, g, AB))) < 1e-10


def test_vanishing_layer_is_the_single_layer_state():
    for T in (1e-12, 1 - 1e-12):
        st = theory.layered_state(1.15, AB, Layers.inner_layer(AB, T, 10.0))
        one = theory.layered_state(1.15, AB, None)
        mu = 10.0 if T > 0.5 else 1.0  # a whole-tube layer of modulus M: stresses scale by M
        assert abs(st.a - one.a) < 1e-10
        assert abs(st.pressure - mu * one.pressure) < 1e-9 * mu


@pytest.mark.parametrize("grow", ["both", "inner"])
def test_layered_state_satisfies_equilibrium_and_area_conservation(grow):
    layers = Layers.inner_layer(AB, 0.2, 10.0, grow)
    g = 1.15
    st = theory.layered_state(g, AB, layers)
    gi = layers.layer_growth(g)
    # area: π(b² − a²) = Σ g_i² π (R_{i+1}² − R_i²)
    assert st.b**2 - st.a**2 == pytest.approx(np.sum(gi**2 * np.diff(layers.bounds(AB) ** 2)),
                                              rel=1e-13)
    # dσrr/dR = (σθθ − σrr)/r · dr/dR, central differences inside each layer
    for R in (0.62, 0.67, 0.8, 0.95):
        h = 1e-6
        lhs = (st.sigma_rr(R + h) - st.sigma_rr(R - h)) / (2 * h)
        drdR = (st.radius(R + h) - st.radius(R - h)) / (2 * h)
        rhs = (st.sigma_tt(R) - st.sigma_rr(R)) / st.radius(R) * drdR
        assert lhs == pytest.approx(rhs, rel=1e-6)
    # traction free lumen, σrr continuous at the interface, the wall holds the outer surface
    assert abs(st.sigma_rr(AB)) < 1e-14
    c = layers.radii[0]
    assert st.sigma_rr(c * (1 - 1e-12)) == pytest.approx(st.sigma_rr(c * (1 + 1e-12)), abs=1e-9)
    assert st.b == 1.0 and st.in_contact and st.pressure > 0


def test_inner_growth_only_leaves_the_outer_layer_unstretched():
    """Only the inner layer grows, no gap: the outer layer keeps r = R (area conservation
    with b = B) and carries a uniform pressure (σθθ = σrr)."""
    st = theory.layered_state(1.15, AB, Layers.inner_layer(AB, 0.2, 10.0, "inner"))
    R = np.linspace(0.7, 1.0, 5)
    assert np.max(np.abs(st.radius(R) - R)) < 1e-12
    assert np.max(np.abs(st.sigma_tt(R) - st.sigma_rr(R))) < 1e-12
    assert np.max(np.abs(st.sigma_rr(R) + st.pressure)) < 1e-12


def test_stiff_elastic_confinement_recovers_the_rigid_wall():
    layers = Layers.inner_layer(AB, 0.2, 10.0)
    rigid = theory.layered_state(1.15, AB, layers)
    stiff = theory.layered_state(1.15, AB, layers, mu_confinement=1e4, confinement_outer=4.0)
    stiffer = theory.layered_state(1.15, AB, layers, mu_confinement=1e5, confinement_outer=4.0)
    assert abs(stiff.a / rigid.a - 1) < 5e-3
    assert stiff.b > stiffer.b > 1.0
    # the confinement's give b − B ∝ 1/μ_c, and so does the error of the pressure
    err4, err5 = (abs(s.pressure / rigid.pressure - 1) for s in (stiff, stiffer))
    assert err4 < 1e-2 and err5 == pytest.approx(err4 / 10, rel=0.1)


def test_elastic_confinement_tractions():
    """μ_c/μ = 1, D = 4: the interface pressure equals the confinement's σrr at its inner
    surface, which integrates (L2 with g = 1) to zero at D; the confinement's own state by
    central differences of equilibrium."""
    st = theory.layered_state(1.15, AB, None, mu_confinement=1.0, confinement_outer=4.0)
    # tube + confinement as one two-layer body of outer radius D, lengths scaled by 1/D, the
    # outer layer not growing, far from any wall (gap 10): traction free at D
    whole = theory.layered_state(1.15, AB / 4.0, Layers(radii=(0.25,), mu=(1.0, 1.0),
                                                          share=(1.0, 0.0)), gap=10.0)
    assert not whole.in_contact
    assert st.a == pytest.approx(4.0 * whole.a, rel=1e-10)
    assert st.b == pytest.approx(4.0 * whole.r_bounds[1], rel=1e-10)
    assert st.pressure == pytest.approx(-whole.sigma_bounds[1], rel=1e-8)


def test_critical_g_of_layers_growing_alike_are_the_single_layer_ones():
    crit = theory.layered_critical_g(AB, Layers.inner_layer(AB, 0.3, 5.0))
    assert crit == {"g_contact": 1.0, "g_crease": float(theory.g_crease(AB)),
                    "g_close": float(theory.g_close(AB))}


def test_critical_g_of_inner_growth():
    """Only the inner layer grows: closure when g² (C² − A²) = C² (the outer layer fills
    B² − C² unchanged), crease where λr/λθ = 2.4 on the closed form."""
    layers = Layers.inner_layer(AB, 0.2, 10.0, "inner")
    c = layers.radii[0]
    crit = theory.layered_critical_g(AB, layers)
    assert crit["g_close"] == pytest.approx(c / np.sqrt(c**2 - AB**2), rel=1e-12)
    st = theory.layered_state(crit["g_crease"], AB, layers)
    lam_r, lam_t = st.stretches(AB)
    assert lam_r / lam_t == pytest.approx(theory.CREASE_STRETCH_RATIO, rel=1e-9)


@pytest.mark.parametrize("kw, match", [
    (dict(thickness=0.0, mu_ratio=2.0), "thickness"), (dict(thickness=1.0, mu_ratio=2.0), "thickness"),
    (dict(thickness=0.3, mu_ratio=0.0), "modulus"), (dict(thickness=0.3, mu_ratio=-1.0), "modulus"),
    (dict(thickness=0.3, mu_ratio=2.0, grow="outer"), "grow")])
def test_inner_layer_rejects(kw, match):
    with pytest.raises(ValueError, match=match):
        Layers.inner_layer(AB, **kw)


def test_confinement_outer_radius_must_exceed_the_wall():
    with pytest.raises(ValueError, match="outer radius D"):
        theory.layered_state(1.1, AB, None, mu_confinement=1.0, confinement_outer=1.0)


def test_compliant_lumen_closure_by_bisection_of_the_closed_form():
    """compliant_g_close is where the closed form's inner radius reaches 10⁻³ A (open just
    below it), tends to the rigid wall's closure g = 1/√(1 − (A/B)²) as the confinement
    stiffens, and is None where the lumen stays open up to g_max (a gel of μ_c/μ = 10⁴ holds
    it above 10⁻² B)."""
    from jaxgrow import theory

    ab = 0.6
    g = theory.compliant_g_close(ab, None, 0.0, 1e8, 4.0, g_max=1.3)
    a = lambda gg: theory.layered_state(gg, ab, None, 0.0, 1e8, 4.0).a  # noqa: E731
    assert a(g) <= 1e-3 * ab < a(g * (1 - 1e-9))
    stiff = theory.compliant_g_close(ab, None, 0.0, 1e10, 4.0, g_max=1.3)
    assert abs(stiff / theory.g_close(ab) - 1) < 1e-4 < abs(g / theory.g_close(ab) - 1)
    assert theory.compliant_g_close(ab, None, 0.0, 1e4, 4.0, g_max=1.3) is None
