"""The self-contact tube: padded sparse pattern, agreement with the wall-only tube when no
contact is active, and that its Hessian is the Hessian of its energy."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrow as jg
from jaxgrow.contact_tube import ContactTube
from jaxgrow.solvers.newton import NewtonStatus


def test_no_active_contact_equals_wall_only_tube():
    mesh = jg.annulus_mesh(0.6, 48, 6)
    plain, tube = jg.ConfinedTube(mesh), ContactTube(mesh)
    p1, p2 = plain.grow(1.08, dg=0.02), tube.grow(1.08, dg=0.02)
    assert p1.status == p2.status == "converged"
    np.testing.assert_allclose(p2.g, p1.g)
    for u1, u2 in zip(p1.u, p2.u):
        np.testing.assert_allclose(u2, u1, atol=1e-9)
    assert max(p2.extra["active_inner_contacts"]) == 0
    events, phase = tube.events(p2)
    assert phase == "none"
    assert events == {"crease": None, "crease_contact": None, "detach": None, "lumen_closed": None}


@pytest.mark.slow  # ~40 s: the default suite's 10-minute budget
def test_padded_hessian_is_the_hessian_of_the_contact_energy():
    """With d̂ larger than an edge every next-but-one pair is active; the sparse, padded,
    deduplicated Hessian must equal the dense autodiff Hessian of the same energy, and the
    dummy block must be the identity."""
    mesh = jg.annulus_mesh(0.6, 32, 4).with_imperfection(0.05, mode=3)
    tube = ContactTube(mesh, contact_stiffness_rel=1e-3)
    tube.contact_dhat = 1.5 * tube.edge_length  # beyond the public range, to activate pairs
    y = 0.02 * jnp.asarray(np.random.default_rng(1).standard_normal(mesh.n_dofs)) * 0.05
    y = y - 0.002 * tube.params.X.ravel()
    growth = tube.growth(1.03)
    contact = tube.build_contact(y)
    assert int(contact.mask.sum()) > 0
    d = tube.pair_distances(y, contact)
    assert np.nanmin(d) < tube.contact_dhat  # pairs really are active
    H = tube.contact_hessian(y, tube.params, growth, contact)
    n, m = mesh.n_dofs, tube.n_dummy
    import scipy.sparse as sp

    A = sp.coo_matrix((np.asarray(H.values), (np.asarray(H.rows), np.asarray(H.cols))),
                      shape=(n + m, n + m)).toarray()
    dense = jax.hessian(tube.contact_energy)(y, tube.params, growth, contact)
    dense = np.asarray(dense) + 1e-10 * float(tube.params.kappa) * np.eye(n)
    np.testing.assert_allclose(A[:n, :n], dense, rtol=0, atol=1e-9 * np.abs(dense).max())
    np.testing.assert_allclose(A[n:, n:], np.eye(m))
    assert np.all(A[:n, n:] == 0) and np.all(A[n:, :n] == 0)
    # the padding's zeros stay inside disjoint DUMMY_BLOCK-sized diagonal blocks (which KLU's
    # block triangular form factorises separately), never coupling two of them
    from jaxgrow.contact_tube import DUMMY_BLOCK
    r, c = np.asarray(H.rows), np.asarray(H.cols)
    dum = (r >= n) | (c >= n)
    assert np.all((r[dum] >= n) & (c[dum] >= n))
    assert np.all((r[dum] - n) // DUMMY_BLOCK == (c[dum] - n) // DUMMY_BLOCK)
    assert np.count_nonzero(dum) > m  # padding beyond the diagonal really is there
    # coordinates are unique and sorted row-major, as KLU needs
    keys = np.asarray(H.rows).astype(np.int64) * (n + m) + np.asarray(H.cols)
    assert np.all(np.diff(keys) > 0)
    # the PSD variant is positive semi-definite up to round-off
    Hp = tube.contact_hessian_psd(y, tube.params, growth, contact)
    Ap = sp.coo_matrix((np.asarray(Hp.values), (np.asarray(Hp.rows), np.asarray(Hp.cols))),
                       shape=(n + m, n + m)).toarray()
    assert np.linalg.eigvalsh(Ap[:n, :n]).min() > -1e-8 * np.abs(Ap).max()


def test_groove_angles_closed_form():
    """On the reference circle every lumen angle is the regular polygon's 180° − 360°/n; a node
    pushed radially into the solid by s opens a groove whose angle follows from the triangle
    (neighbours at radius A, 2π/n away): 2·atan(A sin(2π/n) / (A + s − A cos(2π/n)))."""
    n, ab = 48, 0.6
    mesh = jg.annulus_mesh(ab, n, 4)
    tube = ContactTube(mesh)
    y = np.zeros(mesh.n_dofs)
    np.testing.assert_allclose(tube.groove_angles(y), 180.0 - 360.0 / n, atol=1e-9)
    node = int(mesh.inner_nodes[5])
    s = 0.1
    X = mesh.nodes[node]
    y.reshape(-1, 2)[node] = s * X / np.linalg.norm(X)
    ang = tube.groove_angles(y)
    k = int(np.flatnonzero(tube.boundary.inner_loop[:, 0] == node)[0])
    t = 2 * np.pi / n
    expected = np.degrees(2 * np.arctan(ab * np.sin(t) / (ab + s - ab * np.cos(t))))
    assert abs(ang[k] - expected) < 1e-9
    assert ang[k] < 90.0 and np.argmin(ang) == k


def _kicked_equilibrium():
    """A 32×4 A/B = 0.6 tube, its equilibrium at g = 1.05, and a small random kick (2e-4 B) of
    every node off the outer surface (the kicked state stays inside the wall)."""
    mesh = jg.annulus_mesh(0.6, 32, 4)
    tube = ContactTube(mesh)
    path = tube.grow(1.05, dg=0.025)
    assert path.status == "converged", path.message
    kick = 2e-4 * np.random.default_rng(3).standard_normal((mesh.n_nodes, 2))
    kick[mesh.outer_nodes] = 0.0
    return mesh, tube, jnp.asarray(path.u[-1].ravel()), jnp.asarray(kick.ravel())


def test_relax_returns_to_the_equilibrium_and_lowers_the_energy():
    """Proximal-point relaxation from a perturbed equilibrium (a second method) reaches the same
    state as Newton (up to the free rigid rotation), and the energy falls at every outer step."""
    mesh, tube, y_eq, kick = _kicked_equilibrium()
    y0 = y_eq + kick
    lines = []
    state, _, n_outer, total = tube.relax(y0, g=1.05, progress=lines.append)
    assert int(state.status) == 0 and n_outer >= 1 and total > 0
    energies = [float(l.split("energy=")[1].split()[0]) for l in lines]
    assert all(b <= a + 1e-12 for a, b in zip(energies, energies[1:]))
    from jaxgrow.tube.feasibility import project_out, rotation_generator
    d = np.asarray(project_out(state.y - y_eq, rotation_generator(y_eq, tube.params.X)))
    assert np.linalg.norm(d) <= 1e-6 * np.linalg.norm(np.asarray(y_eq))


class _RecordingSystem:
    """The tube's contact system seen through the relaxation's seam (build, newton, diagonal),
    recording each Newton call: a probe or rebuild-loop solve has c = 0, a proximal one c > 0.
    ``edit(kind, n_prox, state)`` may change what a call returns."""

    def __init__(self, inner, edit=None):
        self.inner, self.options, self.edit, self.calls = inner, inner.options, edit, []
        self.prox_starts = []  # distance of each proximal start from its list's build state

    def build(self, y):
        return self.inner.build(y)

    def diagonal(self, y, contact):
        return self.inner.diagonal(y, contact)

    def newton(self, y0, contact, c, y_ref, options):
        kind = "prox" if float(c) > 0 else "probe"
        if kind == "prox":
            xb = np.asarray((self.inner.params.X + y0.reshape(-1, 2))[self.inner.tube.boundary.bn])
            self.prox_starts.append(
                float(np.max(np.linalg.norm(xb - np.asarray(contact.x_build), axis=1))))
        st = self.inner.newton(y0, contact, c, y_ref, options)
        n_prox = sum(k.startswith("prox") for k in self.calls)
        if self.edit is not None:
            st = self.edit(kind, n_prox, st)
        self.calls.append(f"prox:{NewtonStatus(int(st.status)).name}" if kind == "prox"
                          else "probe")
        return st


def test_relax_does_not_probe_while_the_iterates_travel():
    # a subproblem that stopped at NEEDS_REFRESH moved a boundary node by 0.4 skin: the next
    # outer iteration must not spend a probe (plain Newton from y_k) on it, even where the
    # every-fourth-iteration rule asks for one; later probes still find the equilibrium
    from jaxgrow.drivers.relax import RelaxOptions, relax

    mesh, tube, y_eq, kick = _kicked_equilibrium()

    def edit(kind, n_prox, st):
        if kind == "prox" and n_prox == 2:  # the third subproblem (k = 2)
            return st._replace(status=jnp.asarray(NewtonStatus.NEEDS_REFRESH, jnp.int32))
        return st

    system = _RecordingSystem(tube.contact_system(g=1.05), edit)
    state, _, n_outer, _ = relax(system, y_eq + kick, 1.05, RelaxOptions(max_outer=12))
    calls = system.calls
    assert calls[:4] == ["prox:CONVERGED", "prox:CONVERGED", "prox:NEEDS_REFRESH",
                         "prox:CONVERGED"]  # outer iteration 3 did not probe
    assert "probe" in calls[4:]  # ... a later one did
    assert int(state.status) == NewtonStatus.CONVERGED and 3 < n_outer < 12
    grad = jax.grad(tube.contact_energy)(state.y, tube.params, tube.growth(1.05),
                                         tube.build_contact(state.y))
    assert float(jnp.linalg.norm(grad)) <= 1e-6 * float(tube.params.force_scale)


@pytest.mark.slow  # ~60 s
def test_relax_never_starts_a_proximal_solve_with_the_probes_candidate_list():
    # The probe (plain Newton from y_k, every fourth outer iteration) refreshes its candidate
    # list around its own iterates; the proximal solve that follows starts from y_k again and
    # must use a list built at y_k (a list built elsewhere misses the pairs near y_k and its
    # skin bound bounds nothing: the source of the post-snap interpenetrations at A/B 0.9)
    from jaxgrow.drivers.relax import RelaxOptions, relax

    mesh, tube, y_eq, kick = _kicked_equilibrium()
    # a state far (> skin) from the relaxation's iterates: the equilibrium rotated by 0.5 rad
    x = np.asarray(tube.params.X + y_eq.reshape(-1, 2))
    c, s = np.cos(0.5), np.sin(0.5)
    far = jnp.asarray((x @ np.array([[c, s], [-s, c]]) - np.asarray(tube.params.X)).ravel())

    probes = []

    def edit(kind, n_prox, st):
        # a probe stops for a rebuild at the far state, then gives up there: the list it
        # returns is built around ``far``
        if kind != "probe":
            return st
        probes.append(1)
        status = NewtonStatus.NEEDS_REFRESH if len(probes) % 2 else NewtonStatus.MAX_ITERATIONS
        return st._replace(y=far, status=jnp.asarray(status, jnp.int32))

    system = _RecordingSystem(tube.contact_system(g=1.05), edit)
    relax(system, y_eq + kick, 1.05, RelaxOptions(max_outer=6))
    assert "probe" in system.calls
    assert len(system.prox_starts) >= 4  # the fourth follows the (failed) probe of iteration 3
    assert max(system.prox_starts) == 0.0  # every proximal solve starts at its list's build
    bn = tube.boundary.bn
    assert float(np.max(np.linalg.norm(np.asarray(far - y_eq).reshape(-1, 2)[bn], axis=1))) \
        > tube.skin  # the probe's list would have been stale by more than the skin


def test_path_events_count_detachment_only_after_contact():
    from jaxgrow.contact_tube import path_events

    g = [1.0, 1.1, 1.2, 1.3, 1.4, 1.5]
    rec = {"max_wall_gap": [0.3, 0.1, 1e-6, 2e-6, 0.02, 0.05],     # a gap closes at 1.2
           "min_groove_angle_deg": [179, 179, 170, 80, 60, 50],
           "active_inner_contacts": [0, 0, 0, 0, 2, 3],
           "lumen_area": [0.5, 0.4, 0.3, 0.2, 0.1, 0.001]}
    ev, phase = path_events(g, rec, ab=0.6)   # h = 0.4: detach threshold 0.004
    assert ev == {"crease": 1.3, "crease_contact": 1.4, "detach": 1.4, "lumen_closed": 1.5}
    assert phase == "crease-then-detach"
    rec["max_wall_gap"] = [0.3, 0.1, 0.05, 0.02, 0.01, 0.005]     # never reaches the wall
    assert path_events(g, rec, ab=0.6)[0]["detach"] is None
    # a path that failed before its first state (no records): no events, phase "none"
    ev, phase = path_events([], {}, ab=0.6)
    assert set(ev) == {"crease", "crease_contact", "detach", "lumen_closed"}
    assert all(v is None for v in ev.values()) and phase == "none"


def test_predictor_walks_past_the_first_candidate_lists_skin():
    """A predictor that moves the inner surface by three times the skin's half-width: bounded
    by the first candidate list alone it would be shrunk to about a third; the chunked bound
    (a new list wherever a node leaves the skin) lets it through, and the whole straight path
    is indeed free of contact: the CCD over every non-adjacent boundary (node, edge) pair, a
    brute-force list independent of the candidate search, and the wall/inversion bound all
    exceed 1."""
    from jaxgrow import self_contact as sc

    mesh = jg.annulus_mesh(0.6, 96, 4)
    tube = ContactTube(mesh)
    params = tube.params
    y = jnp.asarray(tube.initial_displacement())
    X = mesh.nodes
    R = np.linalg.norm(X, axis=1)
    shift = 1.5 * tube.skin  # the skin bound allows 0.5·skin per list
    dy = jnp.asarray((-shift * np.clip((1.0 - R) / 0.4, 0, 1)[:, None] * X / R[:, None]).ravel())
    # (jitted: run eagerly, each operation would compile on its own, ~10 s in all)
    first = float(jax.jit(tube.contact_max_step)(y, dy, params, tube.build_contact(y, params)))
    assert 0.25 < first < 0.4
    assert tube.predictor_max_step(y, dy, params) == np.inf
    # independent: all pairs, no broad phase
    bn, be = tube.boundary_nodes, tube.boundary_edges
    allpairs = np.array([(p, a, b) for p in bn for a, b in be if p != a and p != b])
    x = jnp.asarray(X) + y.reshape(-1, 2)
    a_all = float(jax.jit(sc.max_step_pairs)(x, dy.reshape(-1, 2), jnp.asarray(allpairs),
                                             jnp.ones(len(allpairs), bool)))
    assert a_all > 1.0
    assert float(jax.jit(tube.max_step)(y, dy, params)) > 1.0


def test_predictor_bound_stops_at_a_wall_beyond_the_first_list():
    """The chunked bound keeps the wall bound of the straight path: with a gap of three skin
    half-widths to the wall, a uniform radial expansion reaches the wall in the third
    candidate-list chunk, at a = gap / rate exactly; the bound lies just below it (the
    wall bound's own margin), not at the first list's skin (a third of it)."""
    mesh = jg.annulus_mesh(0.6, 96, 4)
    tube = ContactTube(mesh, gap=0.15)
    params = tube.params
    y = jnp.zeros(mesh.n_dofs)
    X = mesh.nodes
    R = np.linalg.norm(X, axis=1)
    gap = float(params.wall_radius) - 1.0
    assert 2.5 < gap / (0.5 * tube.skin) < 3.5
    rate = gap / 0.8
    dy = jnp.asarray((rate * X / R[:, None]).ravel())
    a_wall = gap / rate  # 0.8: every node moves radially at `rate`
    bound = tube.predictor_max_step(y, dy, params)
    assert bound <= a_wall
    assert bound > 0.99 * a_wall


def test_solve_contact_budget_covers_the_candidate_rebuilds():
    # options.max_iterations bounds the whole solve: each solve resumed after a candidate
    # rebuild gets what is left of the budget, not a fresh one (a fresh one let a capped load
    # step run up to twice its cap). A tiny skin forces a rebuild every few iterations.
    from jaxgrow.solvers.newton import NewtonOptions

    mesh = jg.annulus_mesh(0.6, 32, 4)
    free = ContactTube(mesh, skin_rel=0.02)
    path = free.grow(1.05, dg=0.025)
    y = jnp.asarray(path.u[-1].ravel())
    state, _, rebuilds = free.solve_contact(y, g=1.1)
    assert int(state.status) == NewtonStatus.CONVERGED and rebuilds >= 2
    needed = int(state.iteration)
    cap = needed - 1
    capped = ContactTube(mesh, skin_rel=0.02, options=NewtonOptions(max_iterations=cap))
    state, _, rebuilds = capped.solve_contact(y, g=1.1)
    assert int(state.status) == NewtonStatus.MAX_ITERATIONS and rebuilds >= 1
    assert int(state.iteration) == cap


def test_retries_of_a_step_that_ran_out_get_the_retry_budget(monkeypatch):
    # A load step that used its whole budget is halved and retried with RETRY_ITERATIONS (at a
    # snap every retry fails too); the next step after an accepted state has the full budget.
    from jaxgrow.drivers.strategy import SnapOptions

    RETRY_ITERATIONS = SnapOptions().retry_iterations

    tube = ContactTube(jg.annulus_mesh(0.6, 32, 4), relax_on_budget=False)
    real = tube.solve_contact
    calls = []

    def solve(y0, params=None, growth=None, g=None, max_iterations=None, **kw):
        calls.append((g, max_iterations))
        st, contact, n = real(y0, params, growth, g=g, max_iterations=max_iterations, **kw)
        if len(calls) == 2:  # the first load step (after the solve at g = 1) runs out
            st = st._replace(status=jnp.asarray(NewtonStatus.MAX_ITERATIONS, jnp.int32))
        return st, contact, n

    monkeypatch.setattr(tube, "solve_contact", solve)
    path = tube.grow(1.04, dg=0.02)
    assert path.status == "converged" and path.cutbacks == 1
    assert [c[1] for c in calls] == [None, None, RETRY_ITERATIONS, None, None], calls
    np.testing.assert_allclose([c[0] for c in calls], [1.0, 1.02, 1.01, 1.03, 1.04])


def test_a_step_that_runs_out_of_budget_is_relaxed_at_once(monkeypatch):
    # The first attempt of a load step stops after one Newton iteration with MAX_ITERATIONS
    # (a genuine run-out: its budget is 1). With relax_on_budget the step is not cut: the
    # relaxation starts from the attempt's start point, at the same g, and the state it
    # returns is accepted. Reference: a fresh autodiff gradient of the energy there (an
    # equilibrium to the tube's rtol), and the same scenario without the rule, which halves.
    mesh = jg.annulus_mesh(0.6, 32, 4)
    for rule in (True, False):
        tube = ContactTube(mesh, relax_on_budget=rule)
        real_solve, real_relax = tube.solve_contact, tube.relax
        calls, start_points, starts = [], [], []

        def solve(y0, params=None, growth=None, g=None, max_iterations=None, **kw):
            calls.append(g)
            if len(calls) == 2:  # the first load step (after the solve at g = 1)
                max_iterations = 1
            st, contact, n = real_solve(y0, params, growth, g=g, max_iterations=max_iterations,
                                        **kw)
            if len(calls) == 2:
                assert int(st.status) == NewtonStatus.MAX_ITERATIONS
                start_points.append(np.asarray(y0))
            return st, contact, n

        def relax(y0, params=None, g=None, **kw):
            starts.append((g, np.asarray(y0)))
            return real_relax(y0, params, g=g, **kw)

        monkeypatch.setattr(tube, "solve_contact", solve)
        monkeypatch.setattr(tube, "relax", relax)
        path = tube.grow(1.04, dg=0.02)
        assert path.status == "converged", path.message
        if rule:
            assert path.cutbacks == 0 and len(starts) == 1
            assert starts[0][0] == pytest.approx(1.02)
            np.testing.assert_array_equal(starts[0][1], start_points[0])
            assert path.extra["relaxation_steps"][1] >= 1
            assert path.g[1] == pytest.approx(1.02)
            u = jnp.asarray(path.u[1].ravel())
            contact = tube.build_contact(u)
            r = jax.grad(tube.contact_energy)(u, tube.params, tube.growth(1.02), contact)
            assert float(jnp.linalg.norm(r) / tube.params.force_scale) <= 1e-8
        else:
            assert path.cutbacks == 1 and starts == []
            assert path.g[1] == pytest.approx(1.01)


def test_tubes_of_one_topology_share_their_compiled_solve():
    """The pair barrier's parameters travel in ``params``: two tubes with the same topology but
    other geometry (A/B, imperfection) lower the contact Newton solve to the same program, so a
    sweep compiles it once; and the energy a tube computes with another tube's parameters is
    that tube's, term by term against the point–edge barrier written out here."""
    from jaxgrow import self_contact as sc

    tubes = [ContactTube(jg.annulus_mesh(ab, 24, 3).with_imperfection(0.01, seed=s))
             for ab, s in ((0.6, 0), (0.8, 3))]
    g = 1.1
    texts = []
    for tube in tubes:
        y = jnp.asarray(tube.initial_displacement(tube.params))
        contact = tube.build_contact(y)
        prox = (jnp.zeros(()), jnp.zeros_like(y))
        rate = (jnp.zeros(()), jnp.zeros_like(y), jnp.zeros_like(y))
        texts.append(tube._solve_prox.lower(y, tube.params, tube.growth(g), contact, prox, rate,
                                            tube.options).as_text())
    assert texts[0] == texts[1]
    a, b = tubes
    jiggle = np.zeros((b.mesh.n_nodes, 2))  # the inner surface jiggled, clear of the wall
    jiggle[b.mesh.inner_nodes] = np.random.default_rng(0).normal(0.0, 0.005, (b.mesh.n_theta, 2))
    y = jnp.asarray(b.initial_displacement(b.params)) + jnp.asarray(jiggle.ravel())
    x = np.asarray(b.params.X) + np.asarray(y).reshape(-1, 2)
    contact = b.build_contact(y)
    # b's parameters with a barrier reaching past the nearest listed pair, so that pairs are
    # active; both tubes must take the barrier from these parameters (the sum is over the
    # listed pairs, here and in the tube)
    dhat = 1.2 * float(np.nanmin(np.asarray(b.pair_distances(y, contact))))
    params = dataclasses.replace(b.params, pairs=dataclasses.replace(
        b.params.pairs, dhat=jnp.asarray(dhat)))
    by_hand = sum(float(b.boundary.node_weight[p]) * float(sc.pair_barrier(
        x[p], x[e0], x[e1], dhat, b.contact_stiffness))
        for (p, e0, e1), m in zip(np.asarray(contact.pairs), np.asarray(contact.mask)) if m)
    assert by_hand > 0
    growth = b.growth(g)
    energies = [float(tube.contact_energy(y, params, growth, contact)
                      - tube.energy(y, params, growth)) for tube in (a, b)]
    assert energies[0] == energies[1]
    assert energies[0] == pytest.approx(by_hand, rel=1e-9)
