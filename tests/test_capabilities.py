"""Each capability at small size, each against a reference that shares no code with what it
checks: a self-contact tube through a crease (the plain-NumPy geometric checker on every state,
the contact from a brute-force distance), the padded contact Hessian (a dense autodiff Hessian),
and a gradient through the equilibrium (central differences of the full solve). These run in
the default tier; the larger versions of the same checks are in the slow tier. The default
tier's growth fit is ``jaxgrow infer`` from a VTU (tests/test_cli_paths.py); the fit to the
closed-form lumen is there too, in the slow tier (each distinct observation is a fit compiled
anew, ~40 s)."""

import pathlib

import jax
import jax.numpy as jnp
import numpy as np

import jaxgrow as jg
from jaxgrow import theory
from jaxgrow.check import check_mesh_state
from jaxgrow.contact_tube import ContactTube


DATA = pathlib.Path(__file__).parent / "data"


def _lumen_polygon(x, edges):
    """The inner loop's nodes in counter-clockwise order (the lumen on their left), from the
    loop's edges (each edge's first node, in edge order)."""
    loop = np.asarray(edges)[:, 0]
    p = x[loop]
    area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    return loop if area > 0 else loop[::-1]


def _lumen_angles_deg(x, loop):
    """Interior angle of the lumen polygon at each node (degrees): 180° minus the turn from
    the incoming to the outgoing edge. A crease's tip is a narrow spike of the lumen: an
    angle well below 180°."""
    p = x[loop]
    e1, e2 = p - np.roll(p, 1, axis=0), np.roll(p, -1, axis=0) - p
    turn = np.arctan2(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0], np.sum(e1 * e2, axis=1))
    return 180.0 - np.degrees(turn)


def _inner_self_distance(x, edges):
    """Smallest distance from an inner-surface node to an inner-surface edge it is not an end
    of (all pairs)."""
    edges = np.asarray(edges)
    a, b = x[edges[:, 0]], x[edges[:, 1]]
    ab = b - a
    best = np.inf
    for p in np.unique(edges):
        ok = (edges[:, 0] != p) & (edges[:, 1] != p)
        t = np.clip(np.einsum("ij,ij->i", x[p] - a[ok], ab[ok])
                    / np.einsum("ij,ij->i", ab[ok], ab[ok]), 0, 1)
        best = min(best, float(np.min(np.linalg.norm(a[ok] + t[:, None] * ab[ok] - x[p], axis=1))))
    return best


def test_the_self_contact_path_through_a_crease_is_valid_and_folds_shut():
    """The 32×4 self-contact path through a crease (A/B = 0.6, random imperfection 0.01 h,
    growth until the crease's flanks touch) that tests/test_behaviour_pins.py runs and holds to
    its recorded states to 1e-12; here those states are judged by references that share no
    code with the tube: every accepted state passes the plain-NumPy checker (no inverted
    triangle, no crossing boundary segments, inside the wall); the lumen's smallest interior
    angle (plain NumPy) falls below 90° (the crease) above Hong's energetic threshold g_c and
    before the last state; at the last state, and only there, an inner node lies within the
    barrier distance d̂ of an inner edge it is not an end of (an all-pairs search): the
    active contact the path stopped at."""
    pin = np.load(DATA / "behaviour_crease_ab0.6_32x4.npz")
    assert str(pin["status"]) == "stopped" and str(pin["message"]) == "lumen contact"
    mesh = jg.annulus_mesh(0.6, 32, 4).with_imperfection(0.01, seed=0)
    tube = ContactTube(mesh)  # its wall radius and d̂ only
    wall, dhat = float(tube.params.wall_radius), tube.contact_dhat
    g, states = pin["g"], pin["u"]
    assert len(g) > 20 and g[0] == 1.0
    loop = _lumen_polygon(mesh.nodes, mesh.inner_edges)
    perfect = jg.annulus_mesh(0.6, 32, 4)  # the angle function on the regular 32-gon
    np.testing.assert_allclose(_lumen_angles_deg(perfect.nodes, loop), 180 - 360 / 32, atol=1e-9)
    min_angle, distance = [], []
    for gk, u in zip(g, states):
        res = check_mesh_state(mesh, u, wall)
        assert res.valid, (gk, res.message)
        x = mesh.nodes + u.reshape(-1, 2)
        min_angle.append(_lumen_angles_deg(x, loop).min())
        distance.append(_inner_self_distance(x, mesh.inner_edges))
    creased = np.flatnonzero(np.asarray(min_angle) < 90.0)
    assert len(creased) and theory.g_crease(0.6) < g[creased[0]] < g[-1] < theory.g_close(0.6)
    assert distance[-1] < dhat and min(distance[:-1]) >= dhat


def test_padded_contact_hessian_equals_the_dense_autodiff_hessian():
    """A 16×2 tube with d̂ beyond an edge length, so that every next-but-one boundary pair is
    active: the sparse, padded, deduplicated contact Hessian equals jax.hessian of the same
    energy; the dummy block is the identity and couples to nothing; the coordinates are
    unique and row-major sorted (KLU's input); the PSD variant has no negative eigenvalue
    beyond round-off (measured: equal to 1.3e-16 of the largest entry). (The 32×4 version is
    in the slow tier.)"""
    import scipy.sparse as sp

    from jaxgrow.contact_tube import DUMMY_BLOCK

    mesh = jg.annulus_mesh(0.6, 16, 2).with_imperfection(0.05, mode=3)
    tube = ContactTube(mesh, contact_stiffness_rel=1e-3)
    tube.contact_dhat = 1.5 * tube.edge_length  # beyond the public range, to activate pairs
    y = 1e-3 * jnp.asarray(np.random.default_rng(1).standard_normal(mesh.n_dofs))
    y = y - 0.002 * tube.params.X.ravel()
    growth = tube.growth(1.03)
    contact = tube.build_contact(y)
    d = tube.pair_distances(y, contact)
    assert np.sum(np.nan_to_num(d, nan=np.inf) < tube.contact_dhat) > 0  # pairs are active
    # (jitted: run eagerly, the assembly compiles op by op, ~4× the time)
    H = jax.jit(tube.contact_hessian)(y, tube.params, growth, contact)
    n, m = mesh.n_dofs, tube.n_dummy
    r, c = np.asarray(H.rows), np.asarray(H.cols)
    A = sp.coo_matrix((np.asarray(H.values), (r, c)), shape=(n + m, n + m)).toarray()
    dense = np.asarray(jax.jit(jax.hessian(tube.contact_energy))(y, tube.params, growth, contact))
    dense = dense + 1e-10 * float(tube.params.kappa) * np.eye(n)  # the assembly's shift
    np.testing.assert_allclose(A[:n, :n], dense, rtol=0, atol=1e-12 * np.abs(dense).max())
    np.testing.assert_allclose(A[n:, n:], np.eye(m))
    assert np.all(A[:n, n:] == 0) and np.all(A[n:, :n] == 0)
    dum = (r >= n) | (c >= n)
    assert np.all((r[dum] >= n) & (c[dum] >= n))
    assert np.all((r[dum] - n) // DUMMY_BLOCK == (c[dum] - n) // DUMMY_BLOCK)
    keys = r.astype(np.int64) * (n + m) + c
    assert np.all(np.diff(keys) > 0)
    Hp = jax.jit(tube.contact_hessian_psd)(y, tube.params, growth, contact)
    Ap = sp.coo_matrix((np.asarray(Hp.values), (np.asarray(Hp.rows), np.asarray(Hp.cols))),
                       shape=(n + m, n + m)).toarray()
    assert np.linalg.eigvalsh(Ap[:n, :n]).min() > -1e-8 * np.abs(Ap).max()


def test_gradient_through_the_equilibrium_matches_central_differences():
    """d/dg of (mean inner radius, lumen area) of the equilibrium at uniform g = 1.1 on a 32×4
    tube: reverse mode through make_equilibrium (implicit function theorem) against central
    differences of two full Newton solves, in float64."""
    from jaxgrow.equilibrium import make_equilibrium
    from jaxgrow.inverse import polygon_area

    assert jnp.zeros(()).dtype == jnp.float64
    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, 32, 4))
    eq, p = make_equilibrium(tube), tube.params
    y0 = tube.initial_displacement(p)

    @jax.jit
    def f(g):
        c = (p.X + eq(p, tube.growth(g), y0).y.reshape(-1, 2))[tube.inner_nodes]
        return jnp.stack([jnp.mean(jnp.linalg.norm(c, axis=1)), polygon_area(c)])

    h = 1e-5
    fd = (f(1.1 + h) - f(1.1 - h)) / (2 * h)
    rev = jax.jit(jax.jacrev(f))(1.1)
    np.testing.assert_allclose(rev, fd, rtol=1e-8)  # measured 6e-10
    assert np.all(fd < -0.1)  # a real sensitivity: the lumen shrinks as the tube grows
