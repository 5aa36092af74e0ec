"""The confined tube against the closed-form base state (MODEL.md), validity of every state,
convergence in mesh and κ/μ, the gap, and vmap over geometries."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrow as jg
from jaxgrow import theory
from jaxgrow.solvers.newton import NewtonStatus


def independent_validity(mesh, u, wall_radius):
    """Plain-NumPy check of a state: (min signed area ratio, max |x_outer| − Rc)."""
    x = mesh.nodes + np.asarray(u).reshape(-1, 2)
    t = mesh.triangles
    def signed(p):
        a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
        return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    ratio = signed(x) / signed(mesh.nodes)
    beyond = np.max(np.linalg.norm(x[mesh.outer_nodes], axis=1)) - wall_radius
    return ratio.min(), beyond


@pytest.fixture(scope="module")
def default_path():
    tube = jg.ConfinedTube(jg.annulus_mesh(0.6))  # the default mesh: 128 x 16, crossed, graded
    path = tube.grow(1.2, dg=0.01)
    assert path.status == "converged", path.message
    return tube, path


def test_inner_radius_matches_closed_form(default_path):
    tube, path = default_path
    g = np.asarray(path.g)
    err = np.abs(np.asarray(path.inner_radius) / theory.inner_radius(g, 0.6) - 1.0)
    assert np.isclose(g[-1], 1.2)
    assert err[g <= 1.15 + 1e-12].max() <= 3e-3
    assert err[-1] <= 1e-2
    # the outer surface is held on the wall (within the barrier's small gap)
    assert np.all(np.abs(np.asarray(path.outer_radius) - 1.0) < 5e-4)


def test_newton_convergence_and_validity(default_path):
    tube, path = default_path
    assert max(path.residual) <= 1e-9
    assert np.mean(path.newton_iterations[1:]) <= 10  # steps of 0.01 in g
    assert path.cutbacks == 0
    rc = float(tube.params.wall_radius)
    for u, g in zip(path.u, path.g):
        min_ratio, beyond = independent_validity(tube.mesh, u, rc)
        assert min_ratio > 0, f"inverted element at g={g}"
        assert beyond < 0, f"node at or beyond the wall at g={g}"
    # the residual reported is the full gradient (rigid-mode handling does not bias it)
    y, g = path.u[-1].ravel(), path.g[-1]
    grad = jax.grad(tube.energy)(jnp.asarray(y), tube.params, tube.growth(g))
    assert float(jnp.linalg.norm(grad) / tube.params.force_scale) <= 1e-9


def test_ring_stresses_match_closed_form(default_path):
    tube, path = default_path
    k = int(np.argmin(np.abs(np.asarray(path.g) - 1.1)))
    g = path.g[k]
    assert abs(g - 1.1) < 1e-12
    rings = tube.ring_averages(path.u[k], growth=tube.growth(g))
    r = rings["r"]
    for name, exact in (("sigma_rr", theory.sigma_rr(r, g, 0.6)), ("sigma_tt", theory.sigma_tt(r, g, 0.6))):
        rel = np.abs(rings[name] / exact - 1.0)[1:]  # inner-most ring excepted
        assert rel.max() <= 0.03, (name, rel)
    # shear stress vanishes in the axisymmetric state
    assert np.abs(rings["sigma_rt"]).max() < 1e-3


def _inner_radius_error(n_theta, n_r, kappa, g_max, dg):
    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, n_theta, n_r), kappa=kappa)
    path = tube.grow(g_max, dg=dg)
    assert path.status == "converged", path.message
    return abs(path.inner_radius[-1] / path.inner_radius_theory[-1] - 1.0)


def test_error_falls_with_kappa():
    errors = [_inner_radius_error(128, 16, k, 1.15, 0.05) for k in (1e3, 1e4, 1e5)]
    assert errors[0] > 3 * errors[1] > 3 * errors[2], errors


def test_error_falls_with_mesh_refinement():
    """Ring-averaged stresses vs the closed form at g = 1.15 on 48x6 and 96x12 cells.

    (The inner radius is no measure here: on the alternating mesh its error is below 3e-5 from
    32x4 cells up, set by compressibility and the barrier gap, not by the mesh.)"""
    errors = []
    for n, m in ((48, 6), (96, 12)):
        tube = jg.ConfinedTube(jg.annulus_mesh(0.6, n, m))
        path = tube.grow(1.15, dg=0.05)
        assert path.status == "converged", path.message
        g = path.g[-1]
        rings = tube.ring_averages(path.u[-1], growth=tube.growth(g))
        errors.append([np.max(np.abs(rings[k] / f(rings["r"], g, 0.6) - 1)[1:])
                       for k, f in (("sigma_tt", theory.sigma_tt), ("sigma_rr", theory.sigma_rr))])
    coarse, fine = errors
    assert fine[0] < 0.5 * coarse[0] and fine[1] < 0.6 * coarse[1], errors


def test_gap_free_growth_then_closed_form():
    gap, ab, dg = 0.5, 0.6, 0.01
    g0 = float(theory.g_contact(ab, gap))  # 1.2
    tube = jg.ConfinedTube(jg.annulus_mesh(ab, 96, 12), gap=gap)
    path = tube.grow(1.35, dg=dg)
    assert path.status == "converged", path.message
    g = np.asarray(path.g)
    a = np.asarray(path.inner_radius)
    dhat = float(tube.params.dhat)
    free = g < g0 - dg
    # stress-free growth r = gR before contact
    np.testing.assert_allclose(a[free], g[free] * ab, rtol=1e-7)
    np.testing.assert_allclose(np.asarray(path.outer_radius)[free], g[free], rtol=1e-7)
    # contact (barrier active) begins within one step of g0
    touching = np.asarray(path.min_wall_gap) < dhat
    g_touch = g[np.argmax(touching)]
    assert abs(g_touch - g0) <= dg + 1e-9
    # after contact the closed form with the gap (Rc = 1.2)
    after = g >= g0 + dg
    assert after.sum() >= 10
    err = np.abs(a[after] / theory.inner_radius(g[after], ab, gap) - 1.0)
    assert err.max() <= 3e-3, err


def test_vmap_over_geometries_equals_single_solves():
    abs_ = [0.55, 0.6, 0.65, 0.7]
    meshes = [jg.annulus_mesh(ab, 48, 6) for ab in abs_]
    tube = jg.ConfinedTube(meshes[0])
    params = [tube.make_params(m) for m in meshes]
    y0 = [tube.initial_displacement(p) for p in params]
    growth = tube.growth(1.05)
    batched = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *params)
    states = jax.vmap(tube.solve_fn, in_axes=(0, 0, None))(jnp.stack(y0), batched, growth)
    for i, (p, y) in enumerate(zip(params, y0)):
        single = tube.solve(y, p, growth)
        assert int(single.status) == NewtonStatus.CONVERGED
        assert int(states.status[i]) == NewtonStatus.CONVERGED
        np.testing.assert_allclose(states.y[i], single.y, rtol=0, atol=1e-12)
        # and each equals its own closed form
        a = float(jnp.mean(jnp.linalg.norm((p.X + states.y[i].reshape(-1, 2))[tube.inner_nodes], axis=1)))
        assert abs(a / theory.inner_radius(1.05, abs_[i]) - 1) < 2e-3


def test_infeasible_start_is_flagged_not_nan():
    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, 48, 6))
    y = (0.01 * tube.params.X).ravel()  # every outer node beyond the wall
    state = tube.solve(y, g=1.02)
    assert int(state.status) == NewtonStatus.NONFINITE
    assert "infeasible" in jg.solvers.status_message(state.status)


def test_make_params_rejects_other_topology():
    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, 48, 6))
    with pytest.raises(ValueError, match="topology"):
        tube.make_params(jg.annulus_mesh(0.6, 64, 6))


def test_requires_float64():
    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(RuntimeError, match="float64"):
            jg.ConfinedTube(jg.annulus_mesh(0.6, 48, 6))
    finally:
        jax.config.update("jax_enable_x64", True)


def test_one_way_split_locks_crossed_and_alternating_do_not():
    """Nearly incompressible P1 on a one-way diagonal split locks: its stresses are far from
    the closed form where the crossed and alternating patterns agree with it."""
    errors = {}
    for pattern in ("crossed", "alternating", "one-way"):
        tube = jg.ConfinedTube(jg.annulus_mesh(0.6, 64, 8, pattern=pattern), kappa=1e3)
        path = tube.grow(1.1, dg=0.05)
        assert path.status == "converged", path.message
        rings = tube.ring_averages(path.u[-1], growth=tube.growth(1.1))
        errors[pattern] = np.max(np.abs(rings["sigma_tt"] / theory.sigma_tt(rings["r"], 1.1, 0.6) - 1)[1:])
    assert errors["crossed"] < 0.01 and errors["alternating"] < 0.01, errors
    assert errors["one-way"] > 20 * max(errors["crossed"], errors["alternating"]), errors


def test_quad_mean_dilatation_unlocks_the_one_way_split():
    """The volumetric term on each quad's mean J (volumetric="quad") removes the one-way
    split's locking: its hoop stress agrees with the closed form as the alternating pattern's
    does; the crossed pattern, whose quads have four triangles, is refused."""
    errors = {}
    for pattern in ("alternating", "one-way"):
        tube = jg.ConfinedTube(jg.annulus_mesh(0.6, 64, 8, pattern=pattern), kappa=1e3,
                               volumetric="quad")
        path = tube.grow(1.1, dg=0.05)
        assert path.status == "converged", path.message
        rings = tube.ring_averages(path.u[-1], growth=tube.growth(1.1))
        errors[pattern] = np.max(np.abs(rings["sigma_tt"] / theory.sigma_tt(rings["r"], 1.1, 0.6) - 1)[1:])
    assert max(errors.values()) < 0.01, errors
    with pytest.raises(ValueError, match="crossed"):
        jg.ConfinedTube(jg.annulus_mesh(0.6, 32, 4, pattern="crossed"), volumetric="quad")


def test_tangent_matches_central_differences():
    """dy/dg from one sparse solve (model.tangent) against (y(g+h) − y(g−h)) / 2h of two full
    solves, on a small imperfect mesh (no symmetry to hide behind), in contact with the wall."""
    mesh = jg.annulus_mesh(0.6, 32, 4).with_imperfection(0.02, seed=1)
    tube = jg.ConfinedTube(mesh)
    path = tube.grow(1.05, dg=0.01)
    assert path.status == "converged", path.message
    y = jnp.asarray(path.u[-1].ravel())
    h = 1e-5
    yp = tube.solve(y, g=1.05 + h)
    ym = tube.solve(y, g=1.05 - h)
    assert int(yp.status) == int(ym.status) == NewtonStatus.CONVERGED
    fd = (np.asarray(yp.y) - np.asarray(ym.y)) / (2 * h)
    t = np.asarray(tube.tangent(y, 1.05))
    # both are defined up to a rigid rotation: compare after projecting it out of the FD
    from jaxgrow.tube.feasibility import project_out, rotation_generator
    fd = np.asarray(project_out(jnp.asarray(fd), rotation_generator(y, tube.params.X)))
    assert np.linalg.norm(t - fd) <= 1e-4 * np.linalg.norm(fd)


def test_predictor_clip_halves_at_most_the_wall_gap():
    """The clipped predictor moves no outer node closer to the wall than half its gap, and
    leaves every other node's prediction untouched."""
    mesh = jg.annulus_mesh(0.6, 32, 4)
    tube = jg.ConfinedTube(mesh)
    p = tube.params
    y = np.asarray(tube.initial_displacement()).ravel()
    rng = np.random.default_rng(0)
    dy = 1e-3 * rng.standard_normal(y.size)
    out = np.asarray(tube.clip_step(y, dy, p))
    x = mesh.nodes + y.reshape(-1, 2)
    rc = float(p.wall_radius)
    gap0 = rc - np.linalg.norm(x[mesh.outer_nodes], axis=1)
    gap1 = rc - np.linalg.norm((x + out.reshape(-1, 2))[mesh.outer_nodes], axis=1)
    assert np.all(gap1 >= 0.5 * gap0 * (1 - 1e-9))
    assert np.any(np.isclose(gap1, 0.5 * gap0, rtol=1e-9))  # some were clipped
    inner = np.setdiff1d(np.arange(mesh.n_nodes), mesh.outer_nodes)
    np.testing.assert_array_equal(out.reshape(-1, 2)[inner], dy.reshape(-1, 2)[inner])


def test_clipped_retraction_caps_the_wall_approach_and_is_the_polar_path_below_it():
    from jaxgrow.tube.feasibility import FeasibilityOptions

    WALL_CLOSE_FRACTION = FeasibilityOptions().wall_close_fraction

    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, 16, 2))
    p = tube.params
    y = tube.initial_displacement(p)
    rng = np.random.default_rng(3)
    d = jnp.asarray(rng.normal(0, 0.05, y.shape))
    on = tube.outer_nodes
    r0 = np.linalg.norm(np.asarray(p.X + y.reshape(-1, 2))[on], axis=1)
    rc = float(p.wall_radius)
    for a in (1e-6, 0.1, 1.0, 10.0):
        yc = tube.retract_clipped(y, d, a, p)
        r = np.linalg.norm(np.asarray(p.X + yc.reshape(-1, 2))[on], axis=1)
        assert np.all(r <= r0 + WALL_CLOSE_FRACTION * (rc - r0) * (1 + 1e-12))
        yp = np.asarray(tube.retract(y, d, a, p))
        unclipped = np.linalg.norm(np.asarray(p.X + yp.reshape(-1, 2))[on], axis=1) <= \
            r0 + WALL_CLOSE_FRACTION * (rc - r0)
        np.testing.assert_allclose(np.asarray(yc).reshape(-1, 2)[on][unclipped],
                                   yp.reshape(-1, 2)[on][unclipped], atol=1e-15)
        # a clipped node keeps its polar angle (held back radially only)
        ang = lambda v: np.arctan2(v[:, 1], v[:, 0])  # noqa: E731
        xc = np.asarray(p.X + yc.reshape(-1, 2))[on]
        xp = np.asarray(p.X + yp.reshape(-1, 2))[on]
        np.testing.assert_allclose(ang(xc), ang(xp), atol=1e-12)
    # interior nodes take the straight step
    inner = np.setdiff1d(np.arange(tube.mesh.n_nodes), on)
    np.testing.assert_allclose(np.asarray(tube.retract_clipped(y, d, 0.7, p)).reshape(-1, 2)[inner],
                               np.asarray(y + 0.7 * d).reshape(-1, 2)[inner], atol=1e-15)


def test_banded_mesh_follows_the_closed_form():
    """On a mesh refined toward the inner surface (banded_annulus_mesh: twice as many cells
    around the inner surface as around the outer) the mean inner radius follows the
    incompressible closed form within the Core issue's 3e-3 up to g = 1.1, with the error
    falling as the mesh is refined. The transition layers break the axisymmetry of the
    discrete state (the inner radius ripples with the outer count's period); the ripple is a
    discretisation error: it falls by more than 2× when n_theta doubles (2.4e-3 → 9.4e-4 B)."""
    import jaxgrow as jg
    from jaxgrow.mesh import banded_annulus_mesh

    errs, ripple = [], []
    for n in (64, 128):
        tube = jg.ConfinedTube(banded_annulus_mesh(0.6, n, 1, band_layers=2))
        path = tube.grow(1.1, dg=0.02)
        assert path.status == "converged"
        err = np.abs(np.asarray(path.inner_radius) / np.asarray(path.inner_radius_theory) - 1.0)
        errs.append(err.max())
        x = tube.mesh.nodes + np.asarray(path.u[-1]).reshape(-1, 2)
        r = np.linalg.norm(x[tube.mesh.inner_nodes], axis=1)
        ripple.append(r.max() - r.min())
    assert errs[0] < 3e-3 and errs[1] < errs[0] / 2
    assert ripple[1] < ripple[0] / 2
