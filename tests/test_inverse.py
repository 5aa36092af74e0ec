"""Inverse fitting: recovery of uniform growth from a contour made on a finer mesh, the
non-identifiable anisotropic split, and validation of observations."""

import warnings

import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrow as jg
from jaxgrow import growth_fields as gf
from jaxgrow import inverse as inv

# The fits take minutes: they run in the slow tier; the geometry and validation checks do not.


@pytest.fixture(scope="module")
def uniform_obs():
    fine = jg.ConfinedTube(jg.annulus_mesh(0.6, 128, 12))  # synthetic data: finer mesh
    f = gf.uniform()
    return inv.synthesize(fine, f, f.from_natural([1.1]))


@pytest.fixture(scope="module")
def fit_tube():
    return jg.ConfinedTube(jg.annulus_mesh(0.6, 64, 8))


@pytest.mark.slow
@pytest.mark.xdist_group("inverse_uniform_obs")  # one worker computes the module fixture
def test_uniform_growth_recovered(uniform_obs, fit_tube):
    prob = inv.InverseProblem(fit_tube, gf.uniform(), inv.Observation(contour=uniform_obs))
    res = inv.fit(prob)
    assert abs(res.value["g"] - 1.1) < 1e-3
    assert res.identifiable
    assert res.loss_history[-1] <= res.loss_history[0]
    # second method: the closed form of the lumen area of the data gives nearly the same g
    a2 = inv.Observation(contour=uniform_obs).area_estimate() / np.pi
    g_cf = np.sqrt((1 - a2) / (1 - 0.36))
    assert abs(res.value["g"] - g_cf) < 2e-3
    # a second fit of the same problem reuses the compiled L-BFGS step (traced once) and,
    # being deterministic, lands on the same estimate
    traces = prob.n_step_traces
    assert traces == 1
    again = inv.fit(prob)
    assert prob.n_step_traces == traces
    assert again.value["g"] == res.value["g"]


FOURIER_TRUE = [1.1, 0.02, -0.015, 0.01, 0.02, -0.02, 0.01]  # g0, a1, b1, a2, b2, a3, b3


@pytest.fixture(scope="module")
def fourier_obs():
    # synthetic data on a finer mesh (128×16) than the fit (96×12), 192 points
    fine = jg.ConfinedTube(jg.annulus_mesh(0.6, 128, 16))
    f = gf.fourier(3)
    return inv.synthesize(fine, f, f.from_natural(FOURIER_TRUE), n_points=192)


@pytest.fixture(scope="module")
def fourier_tube():
    return jg.ConfinedTube(jg.annulus_mesh(0.6, 96, 12))


@pytest.mark.slow
@pytest.mark.xdist_group("inverse_fourier_obs")  # one worker computes the module fixture
def test_fourier_field_recovered(fourier_obs, fourier_tube):
    f = gf.fourier(3)
    res = inv.fit(inv.InverseProblem(fourier_tube, f, inv.Observation(contour=fourier_obs)))
    err = np.array([res.value[n] - t for n, t in zip(f.names, FOURIER_TRUE)])
    assert np.all(np.abs(err) < 1e-2)  # the acceptance bound
    assert np.all(np.abs(err) < 1e-3)  # what the method gives on these meshes (max 4e-4)
    assert res.identifiable
    # the fit reproduces the data to far below their sampling scale
    assert res.residual_rms < 2e-4


def test_unknown_optimiser_is_refused_by_name(fit_tube):
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    circle = 0.62 * np.stack([np.cos(t), np.sin(t)], 1)
    prob = inv.InverseProblem(fit_tube, gf.uniform(), inv.Observation(contour=circle))
    with pytest.raises(ValueError, match="'lbfgs' or 'adam'; got 'sgd'"):
        inv.fit(prob, method="sgd")
    assert prob.n_step_traces == 0


@pytest.mark.parametrize("pts,msg", [
    (np.zeros((0, 2)), "empty"),
    (np.full((20, 2), np.nan), "non-finite"),
    (np.zeros((20, 3)), "2 columns"),
    (np.array([[np.cos(t), np.sin(t)] for t in np.linspace(0, 1, 5)]), "too few"),
    (np.array([[np.cos(t), np.sin(t)] for t in np.linspace(0, np.pi, 40)]), "not closed"),
])
def test_bad_contours_name_the_problem(pts, msg):
    with pytest.raises(ValueError, match=msg):
        inv.validate_contour(pts)


def test_signed_distance_closed_form():
    th = np.linspace(0, 2 * np.pi, 2001)[:-1]
    c = np.stack([np.cos(th), np.sin(th)], 1)
    p = np.array([[1.1, 0.0], [0.0, 0.5], [-0.7071, -0.7071]])
    d = np.asarray(inv.signed_distances(p, c))
    np.testing.assert_allclose(d, np.linalg.norm(p, axis=1) - 1.0, atol=2e-6)
    np.testing.assert_allclose(float(inv.polygon_area(c)), np.pi, rtol=1e-5)


@pytest.mark.parametrize("n", [64, 63])
def test_trig_refine_is_exact_for_a_curve_of_few_modes_and_interpolates(n):
    # r(θ) = 1 + 0.1 cos 3θ sampled at n points: z(θ) = e^{iθ} + 0.05(e^{4iθ} + e^{-2iθ}) has
    # three Fourier modes, so the interpolant is the curve itself (to round-off)
    def curve(t):
        r = 1 + 0.1 * np.cos(3 * t)
        return np.stack([r * np.cos(t), r * np.sin(t)], 1)
    t = 2 * np.pi * np.arange(n) / n
    ref = np.asarray(inv.trig_refine(jnp.asarray(curve(t)), 4))
    assert ref.shape == (4 * n, 2)
    np.testing.assert_allclose(ref[::4], curve(t), atol=1e-13)
    np.testing.assert_allclose(ref, curve(2 * np.pi * np.arange(4 * n) / (4 * n)), atol=1e-13)
    # a polygon misses the curve's area by O(n⁻²): the refined one by 1/16 of the coarse one's
    exact = np.pi * (1 + 0.1**2 / 2)
    err_poly = abs(float(inv.polygon_area(jnp.asarray(curve(t)))) - exact)
    err_ref = abs(float(inv.polygon_area(jnp.asarray(ref))) - exact)
    assert err_poly > 1e-3
    assert abs(err_ref * 16 / err_poly - 1) < 0.02


@pytest.mark.slow
def test_anisotropic_fit_on_a_coarser_mesh_stays_on_the_wall():
    """The case of benchmarks/identifiability/anisotropic.py: data of a 96×12 solve at
    A/B = 0.7, g = 1.08, fitted on 48×6. The coarser mesh's model error pushes a free fit
    along ln g_r − ln g_θ until the tube leaves the wall (then another direction is flat and
    the product is lost); the default fit holds that direction, not identifiable at its start,
    fixed: it stays on the wall, recovers g_r = g_θ = 1.08 (closed form of the data) and
    reports ln g_r − ln g_θ (to < 1°) as the one direction the data do not see."""
    data = inv.synthesize(jg.ConfinedTube(jg.annulus_mesh(0.7, 96, 12)), gf.uniform(),
                          gf.uniform().from_natural([1.08]))
    prob = inv.InverseProblem(jg.ConfinedTube(jg.annulus_mesh(0.7, 48, 6)), gf.anisotropic(),
                              inv.Observation(contour=data, noise=1e-3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", inv.NonIdentifiableWarning)
        res = inv.fit(prob, max_steps=40)
        free = inv.fit(prob, max_steps=40, freeze_non_identifiable=False)
    c = res.wall_contact
    assert c["n_in_contact"] == c["n_outer"] == 48
    assert res.frozen == ["-0.707·ln g_r +0.707·ln g_theta"]
    assert res.value["g_r"] == pytest.approx(1.08, abs=1e-4)
    assert res.value["g_theta"] == pytest.approx(1.08, abs=1e-4)
    (d,) = res.non_identifiable
    v = np.asarray(d["vector_theta"])
    assert np.degrees(np.arccos(abs(v @ np.array([1, -1])) / np.sqrt(2))) < 1.0
    # the free fit: off the wall, the ratio drifted
    assert free.wall_contact["n_in_contact"] < 48
    assert free.value["g_r"] / free.value["g_theta"] > 1.2
