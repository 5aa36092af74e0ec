"""Inverse fitting: recovery of uniform growth from a contour made on a finer mesh, the
non-identifiable anisotropic split, and validation of observations."""

import warnings

import numpy as np
import pytest

import jaxgrow as jg
from jaxgrow import growth_fields as gf
from jaxgrow import inverse as inv

# The Inverse stage is work in progress (see the issue): its tests run in the slow tier.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def uniform_obs():
    fine = jg.ConfinedTube(jg.annulus_mesh(0.6, 128, 12))  # synthetic data: finer mesh
    f = gf.uniform()
    return inv.synthesize(fine, f, f.from_natural([1.1]))


@pytest.fixture(scope="module")
def fit_tube():
    return jg.ConfinedTube(jg.annulus_mesh(0.6, 64, 8))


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


def test_anisotropic_split_is_reported_non_identifiable(uniform_obs, fit_tube):
    prob = inv.InverseProblem(fit_tube, gf.anisotropic(), inv.Observation(contour=uniform_obs))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        res = inv.fit(prob, max_steps=10)
    assert not res.identifiable
    assert any(issubclass(x.category, inv.NonIdentifiableWarning) for x in w)
    v = np.asarray(res.non_identifiable[0]["vector_theta"])
    # the null direction is ln g_r − ln g_θ (only g_r·g_θ shapes the axisymmetric lumen)
    assert abs(abs(v @ np.array([1, -1]) / np.sqrt(2)) - 1) < 1e-3
    assert np.isinf(res.sigma["g_r"]) and np.isinf(res.sigma["g_theta"])
    # the product is identified
    assert abs(res.value["g_r"] * res.value["g_theta"] - 1.21) < 2.5e-3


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
