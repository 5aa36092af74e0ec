"""Fitting a two-layer tube (``growth_fields.layered``: each layer's growth and the modulus
ratio M): the field's maps, what an axisymmetric lumen can see (closed form), the gradient
through equilibrium in M (finite differences), a fit of a wrinkled contour, and the CLI."""

import json

import jax
import numpy as np
import pytest

import jaxgrow as jg
from jaxgrow import growth_fields as gf
from jaxgrow import inverse
from jaxgrow.cli import main
from jaxgrow.equilibrium import tube_params
from jaxgrow.identifiability import gauss_newton_report

AB, T = 0.6, 0.3


def _tube(M, n_theta=32, n_r=8, imperfection=0.0, mode=None):
    layers = jg.Layers.inner_layer(AB, T, M)
    mesh = jg.annulus_mesh(AB, n_theta=n_theta, n_r=n_r, interfaces=layers.radii)
    if imperfection:
        mesh = mesh.with_imperfection(imperfection, mode=mode)
    return jg.ConfinedTube(mesh, layers=layers)


def test_layered_field_sets_each_layers_growth_and_the_inner_modulus():
    """θ = ln(1.07, 1.02, 7): growth 1.07 on the inner layer's elements and 1.02 on the
    outer's, moduli equal to those jaxgrow.Layers gives a tube of M = 7 (a second
    construction of the same mesh's materials)."""
    tube = _tube(1.0)
    f = gf.parse_field("layered")
    th = f.from_natural([1.07, 1.02, 7.0])
    params = f.material_params(th, tube.params, tube.mesh)
    want_mu, _ = jg.Layers.inner_layer(AB, T, 7.0).element_values(tube.mesh)
    np.testing.assert_allclose(np.asarray(params.stiffness), want_mu, rtol=1e-14)
    growth = f.growth(th, params, tube.mesh)
    want_g = np.where(want_mu == 7.0, 1.07, 1.02)
    np.testing.assert_allclose(np.asarray(growth.g_r), want_g, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(growth.g_theta), want_g, rtol=1e-14)
    assert f.names == ("g_inner", "g_outer", "mu_ratio")


def test_layered_field_refuses_a_single_layer_mesh():
    mesh = jg.annulus_mesh(AB, n_theta=32, n_r=4)
    with pytest.raises(ValueError, match="one layer interface"):
        gf.layered().growth(np.zeros(3), jg.ConfinedTube(mesh).params, mesh)


def test_tube_params_keeps_the_nodes_of_layered_and_imperfect_meshes():
    """The inverse problem's parameters of a layered, imperfect tube are the tube's own (the
    imperfection is not dropped); asking them at another A/B is refused."""
    tube = _tube(10.0, imperfection=0.01, mode=4)
    p, q = tube_params(tube), tube.params
    for name in ("X", "dhat", "wall_stiffness", "wall_weights", "wall_radius", "stiffness"):
        np.testing.assert_allclose(np.asarray(getattr(p, name)), np.asarray(getattr(q, name)),
                                   rtol=1e-14, atol=1e-15, err_msg=name)
    with pytest.raises(ValueError, match="not differentiable in A/B"):
        tube_params(tube, ab=0.61)


def test_an_axisymmetric_lumen_sees_only_the_grown_area():
    """In a rigid wall an incompressible tube's lumen follows from the grown area alone,
    π(Rc² − a²) = π g_i²(C² − A²) + π g_o²(B² − C²), whatever the moduli. So a contour of the
    unwrinkled tube (g_i 1.04, g_o 1.03, M 10, below wrinkling at 1.054) pins one direction
    of θ = ln(g_i, g_o, M), ∝ (g_i²(C² − A²), g_o²(B² − C²), 0), and none in M."""
    tube = _tube(10.0)
    f = gf.layered()
    th = f.from_natural([1.04, 1.03, 10.0])
    c = inverse.synthesize(tube, f, th, grow_steps=4)
    prob = inverse.InverseProblem(tube, f, inverse.Observation(contour=c))
    rep = gauss_newton_report(prob, th, prob.solve(th).y, None, 1e-6, 0.05)
    C = tube.layers.radii[0]
    v = np.array([1.04**2 * (C**2 - AB**2), 1.03**2 * (1.0 - C**2), 0.0])
    v /= np.linalg.norm(v)
    lam, V = rep["eigenvalues"], rep["eigenvectors"]
    assert abs(V[:, -1] @ v) > 1.0 - 1e-6  # measured 1 − 6.5e-8 on 32×8
    assert lam[1] / lam[-1] < 1e-4 and abs(lam[0]) / lam[-1] < 1e-12
    assert abs(V[2, 0]) > 0.999  # the flattest direction is ln M
    assert np.isinf(rep["sigma_theta"]).all()


@pytest.fixture(scope="module")
def wrinkled():
    """A/B 0.6, T 0.3, M 10 on 64×8 with a mode-4 imperfection of 0.01 h, grown to
    g = 1.065 (1D wrinkling onset 1.054, mode 4): its inner contour and state."""
    jax.config.update("jax_enable_x64", True)
    tube = _tube(10.0, 64, 8, 0.01, 4)
    path = tube.grow(1.065, dg=0.005)
    assert path.status == "converged"
    y = np.asarray(path.u[-1]).ravel()
    c = np.asarray(tube.params.X + y.reshape(-1, 2))[tube.inner_nodes]
    r = np.linalg.norm(c, axis=1)
    assert r.max() - r.min() > 0.05  # wrinkled: 0.085 B peak to peak
    return tube, c, y


@pytest.mark.slow
def test_gradient_in_the_modulus_ratio_matches_finite_differences(wrinkled):
    """∂r̃/∂ ln M of the wrinkled contour through the equilibrium (implicit function theorem,
    forward mode) against central differences of re-solved equilibria (h = 1e-4), at M = 9:
    off the data's own M, where the observed points are off the model curve (on it, the
    distance to a polygon has a kink at every vertex)."""
    tube, c, y = wrinkled
    f = gf.layered()
    prob = inverse.InverseProblem(tube, f, inverse.Observation(contour=c))
    th = np.asarray(f.from_natural([1.065, 1.065, 9.0]))
    y0 = prob.solve(th, y).y
    J = np.asarray(prob._jac(th, y0))[:, 2]
    h = 1e-4
    e = np.array([0.0, 0.0, h])
    fd = (np.asarray(prob.residuals(th + e, y0)) - np.asarray(prob.residuals(th - e, y0))) / (2 * h)
    assert np.linalg.norm(J) > 1.0  # M moves the wrinkled contour (not a vacuous check)
    np.testing.assert_allclose(J, fd, rtol=0, atol=2e-4 * np.abs(fd).max())


@pytest.mark.slow
def test_infer_fits_the_modulus_ratio_of_a_wrinkled_run(tmp_path, capsys):
    """``jaxgrow grow`` of the layered, imperfect tube to g = 1.065, then ``jaxgrow infer
    --params layered`` from M = 5 on the same mesh: it returns the growth and the M that made
    the contour (M = 10), and reports M as weakly determined at σ = 1e-3 B."""
    run = tmp_path / "run"
    assert main(["grow", "--ab", "0.6", "--inner-layer", "0.3", "--mu-ratio", "10",
                 "--g-max", "1.065", "--steps", "13", "--imperfection", "0.01", "--mode", "4",
                 "--n-theta", "64", "--n-r", "8", "--no-self-contact", "--out", str(run),
                 "--quiet"]) == 0
    out = tmp_path / "fit"
    assert main(["infer", "--observed", str(run / "summary.json"), "--params", "layered",
                 "--mu-ratio", "5", "--max-steps", "80", "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    est = json.loads((out / "estimate.json").read_text())
    v = est["value"]
    assert abs(v["mu_ratio"] / 10.0 - 1.0) < 1e-6
    assert abs(v["g_inner"] - 1.065) < 1e-8 and abs(v["g_outer"] - 1.065) < 1e-8
    assert est["imperfection"] == {"amplitude": 0.01, "mode": 4, "seed": None}
    assert est["layers"]["thickness_fraction"] == pytest.approx(T, abs=1e-12)
    flat = est["identifiability"]["non_identifiable"]
    assert len(flat) == 1 and abs(flat[0]["vector_theta"][2]) > 0.9
    assert 0.05 < flat[0]["sigma_along"] < 0.2  # measured 0.103 in ln M


@pytest.mark.parametrize("argv,msg", [
    (["--params", "layered"], "fits a two-layer tube"),
    (["--mu-ratio", "3"], "--mu-ratio describes an inner layer"),
    (["--inner-layer", "1.2"], "open interval"),
    (["--inner-layer", "0.3", "--mu-ratio", "0"], "must be > 0"),
    (["--mode", "4"], "give --imperfection > 0"),
    (["--imperfection", "0.01", "--mode", "4", "--seed", "1"], "give one"),
])
def test_infer_refuses_bad_layer_and_imperfection_options(tmp_path, capsys, argv, msg):
    obs = tmp_path / "obs.csv"
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    obs.write_text("x,y\n" + "\n".join(f"{0.45 * np.cos(a)},{0.45 * np.sin(a)}" for a in t))
    out = tmp_path / "out"
    rc = main(["infer", "--observed", str(obs), "--ab", "0.6", "--out", str(out), *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and msg in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_infer_refuses_a_run_in_an_elastic_confinement(tmp_path, capsys):
    """The fit's model is a tube in a rigid wall: a summary of a run in an elastic (or
    bonded) confinement is refused rather than fitted with the wrong model."""
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"status": "converged", "inner_radius": [0.6, 0.61],
                                   "parameters": {"ab": 0.6, "gap": 0.0, "confinement": {
                                       "kind": "elastic", "mu_relative": 1.0, "outer": 4.0}}}))
    out = tmp_path / "out"
    assert main(["infer", "--observed", str(summary), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "elastic confinement" in err and len(err.splitlines()) == 1
    assert not out.exists()
