"""Energy-based onsets of creasing and detachment: fold and Maxwell growth ratios.

Creasing and detachment are subcritical. An imperfection-driven forward run leaves the
axisymmetric branch somewhere above two growth ratios that do not depend on the
imperfection:

* the **fold** g_fold: the lowest g at which the new (creased or detached) branch exists;
* the **Maxwell** g_maxwell: the g at which the new branch and the axisymmetric
  (wall-supported) branch have equal total energy: elastic energy plus the wall and
  self-contact barriers, the functional every solve minimises, in μB² per unit depth.
  Above it the new branch is the lower of the two.

Procedure (:func:`energy_onset`):

1. forward run (:meth:`ContactTube.grow`) on the mesh with the imperfection until the event
   ``kind`` ("crease" or "detach", :func:`jaxgrow.contact_tube.path_events`) has happened
   and ``past_event`` more states are accepted; ``g_observed`` is the event's g. For a
   crease the run goes on until its flanks have closed onto each other (the event
   "crease_contact"): a groove that has folded but not closed lies on the branch of finite
   wrinkles, which ends at the wrinkling onset, not on the crease branch;
2. the comparison is made on the perfect mesh, so that both branches are states of one
   energy functional: its axisymmetric branch is a plain forward run (it stays symmetric);
   the last forward state is carried over (same deformed node positions) and re-solved;
3. the new branch is followed down in g, each step a Newton solve from the tangent
   predictor (the same minimiser as the forward run, so only the stable part, which ends at
   the fold). A step counts as lost when Newton fails or lands within ``separation`` (max
   nodal distance) of the axisymmetric state at that g; the step is then halved, and the
   fold is bracketed once the step is below ``fold_tol``. A detached branch must start off
   the wall (an outer node farther from it than the detach event's 0.01 g₀h: an attached
   state with a folded inner surface is distinct from the axisymmetric one but belongs to
   the crease branch); along the branch each point's largest wall gap is recorded
   (``branch["wall_lift"]``), and a branch that reattaches on its way down is followed on
   as before, down to where it meets the axisymmetric state;
4. at each accepted g_i the axisymmetric state is solved at exactly g_i, ΔE_i =
   E_new(g_i) − E_axi(g_i), and g_maxwell is the zero of ΔE(g), by linear interpolation
   between the bracketing points (``None`` with the reason when ΔE keeps one sign).

With ``start`` (a new-branch state of another mesh, :mod:`jaxgrow.transfer`), steps 1–2 are
replaced by carrying that state over and re-solving it (mesh sequencing).

Both onsets depend on the mesh the way the crease itself does (a crease has no length
scale in a half-space, and the mesh supplies one): refine near the inner surface and watch
them converge. The ``mesh`` entry of the result says which mesh.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import jax.numpy as jnp
import numpy as np

from .solvers.newton import NewtonStatus
from .tube.events import DETACH_THRESHOLD

KINDS = ("crease", "detach")
CREASE_ANGLE_DEG = 90.0  # a crease tip: lumen-side angle below this (contact_tube's crease event)


@dataclasses.dataclass
class OnsetResult:
    """Outcome of :func:`energy_onset` (all g are growth ratios; energies in μB² per depth).

    ``branch``: per continuation point on the stable part of the new branch, from its start
    down to the fold: ``g``, ``energy_new``, ``energy_old`` (the wall-supported branch at the
    same g), ``delta`` = new − old, ``max_distance`` (largest nodal distance between the
    two states, B), ``tries`` (every Newton solve of the continuation, kept or lost: its
    ``g``, ``newton_iterations`` and ``newton_status``), ``sharp_nodes`` (inner nodes whose
    lumen-side angle is below 90°, the crease event's test: one per closed crease tip, so a
    change along the branch means a crease opened or closed) and ``min_groove_angle_deg``. ``status``: "ok"; "incomplete"
    (a fold or a Maxwell g not found, see ``message``); or "failed" with ``message``.
    ``start_state``: the new branch's first state on this mesh (a
    :class:`jaxgrow.transfer.MeshState`), from which a finer mesh's onset can start.
    """

    kind: str
    ab: float
    gap: float
    g_observed: float | None
    g_fold: float | None
    g_maxwell: float | None
    mesh: dict
    branch: dict
    status: str = "ok"
    message: str = ""
    wall_time_s: float = 0.0
    forward_states: int = 0
    continuation_points: int = 0
    fold_state: np.ndarray | None = None  # (2N,) the new branch's state at g_fold
    fold_state_old: np.ndarray | None = None  # (2N,) the wall-supported state at g_fold
    start_state: object = None  # MeshState: the new branch's first state on the perfect mesh

    def summary(self) -> dict:
        """The CLI's JSON line: the three onsets and how they were computed."""
        return {"kind": self.kind, "ab": self.ab, "gap": self.gap,
                "g_fold": self.g_fold, "g_maxwell": self.g_maxwell,
                "g_observed": self.g_observed, "status": self.status, "message": self.message,
                "mesh": self.mesh, "wall_time_s": self.wall_time_s}


def total_energy(tube, y, g, params=None) -> float:
    """Total energy of state y at uniform growth g: elasticity + wall + self-contact barrier
    (the functional :meth:`ContactTube.solve_contact` minimises), μB² per unit depth."""
    params = tube.params if params is None else params
    y = jnp.asarray(y, jnp.float64).ravel()
    contact = tube.build_contact(y, params)
    return float(tube.contact_energy(y, params, tube.growth(g), contact))


def branch_distance(y_a, y_b, X=None, bodies=None) -> float:
    """Largest nodal distance between two states (units of B).

    With the reference nodes X (N, 2), both states are first turned rigidly about the origin
    into the frame of X (:func:`jaxgrow.equilibrium.gauge_fix`, equal nodal weights): rotation
    about the wall's centre is an exact symmetry, so a rotated copy of the axisymmetric state
    is the same state, not a new branch. With ``bodies`` (node-index arrays), each body is
    turned on its own: a tube turned inside a frictionless confinement is the same state."""
    if X is not None:
        from .equilibrium import gauge_fix

        X = jnp.asarray(X, jnp.float64).reshape(-1, 2)
        bodies = (np.arange(X.shape[0]),) if bodies is None else bodies

        def turned(y):
            y = np.asarray(y, float).reshape(-1, 2).copy()
            for b in bodies:
                y[b] = np.asarray(gauge_fix(jnp.asarray(y[b]).ravel(), X[b],
                                            jnp.ones(len(b)))).reshape(-1, 2)
            return y
        y_a, y_b = turned(y_a), turned(y_b)
    d = np.asarray(y_a).reshape(-1, 2) - np.asarray(y_b).reshape(-1, 2)
    return float(np.max(np.linalg.norm(d, axis=1)))


def maxwell_crossing(g, delta):
    """g at which ΔE changes sign, by linear interpolation between the bracketing points.

    g, delta: (n,) along the branch in continuation order (g decreasing). Returns
    (g_maxwell or None, reason). The crossing nearest the start of the branch is taken."""
    g, d = np.asarray(g, float), np.asarray(delta, float)
    ok = np.isfinite(d)
    g, d = g[ok], d[ok]
    if g.size < 2:
        return None, "fewer than two points with both energies"
    for i in range(g.size - 1):
        if d[i] == 0.0:
            return float(g[i]), ""
        if d[i] * d[i + 1] < 0:
            t = d[i] / (d[i] - d[i + 1])
            return float(g[i] + t * (g[i + 1] - g[i])), ""
    side = "below" if d[0] < 0 else "above"
    return None, (f"the new branch stays {side} the axisymmetric one over "
                  f"g ∈ [{g.min():.5f}, {g.max():.5f}] (ΔE from {d[0]:.3e} to {d[-1]:.3e})")


def energy_onset(ab: float, kind: str, g_max: float, gap: float = 0.0, n_theta: int = 128,
                 n_r: int = 16, imperfection: float = 0.01, seed: int = 0,
                 grading: float = 1.5, clustering: float = 0.0,
                 dimple_width: float | None = None, dg: float = 0.01,
                 dg_back: float = 0.005, fold_tol: float = 1e-4, separation: float = 1e-3,
                 past_event: int = 2, homotopy_steps: int = 4, g_min: float | None = None,
                 max_steps: int = 400, base_mesh=None, start=None, tube=None,
                 progress: Callable[[str], None] | None = None, **tube_kwargs) -> OnsetResult:
    """Fold and Maxwell g of the ``kind`` ("crease" or "detach") branch of a tube A/B = ab
    with initial gap δ/h = gap on an n_theta × n_r mesh; see the module docstring.

    The imperfection (amplitude / h, random with ``seed``, or a single dimple at Θ = 0 of
    angular half-width ``dimple_width`` radians) only nucleates the event in the forward
    run. ``grading`` and ``clustering`` shape the mesh (:func:`jaxgrow.mesh.annulus_mesh`):
    clustering c refines the cells at Θ = 0 by 1 − c, where a dimple seeds one crease. The
    comparison is made on the perfect mesh: the new-branch state is carried
    over there by removing the imperfection in ``homotopy_steps`` steps at fixed g, and the
    axisymmetric branch is that mesh's wall-supported path, so both energies belong to one
    functional on one mesh.

    g_max: the forward run's last g (the event must happen below it); dg: its step;
    dg_back: the first step down the new branch (lengthened up to 4 dg_back after easy
    steps, halved each time the branch is lost; once a try has fallen onto the axisymmetric
    branch, halved after every try: a bisection of the fold); fold_tol: the step below which
    the fold counts as bracketed (g_fold is then the lowest g solved on the branch, and the branch
    was lost at a try less than 2·fold_tol below it); separation: the smallest max nodal
    distance (units of B) from the axisymmetric state at the same g for a state to count as
    on the new branch, rigid rotations left out (:func:`branch_distance`); g_min: where the
    backward run gives up (default: the contact g, or 1); max_steps: its cap on Newton
    solves. base_mesh: a perfect mesh of A/B = ab to use instead of ``annulus_mesh(ab,
    n_theta, n_r, grading, clustering)``, e.g. :func:`jaxgrow.mesh.banded_annulus_mesh`,
    refined toward the inner surface in both directions. start: a
    :class:`jaxgrow.transfer.MeshState` on the new branch (e.g. a coarser mesh's
    ``result.start_state``) to begin from instead of steps 1–2: it is carried to this mesh by
    :func:`jaxgrow.transfer.transfer_state`, checked, and re-solved at its g on the perfect mesh
    (mesh sequencing); there is then no forward run and ``g_observed`` is None, and g_max is
    not used. ``tube_kwargs`` go to :class:`~jaxgrow.contact_tube.ContactTube`. tube: a
    model built on the perfect mesh to use instead of that ContactTube, e.g. a
    :class:`jaxgrow.confinement.ElasticContactTube` (its mesh is then the perfect mesh, and
    ``tube_kwargs``, ``base_mesh`` and ``gap`` must be left out); a detached state's lift is
    the largest gap of its outer surface to what confines it (``max_wall_gap`` of
    ``tube.contact_record``).
    """
    from . import theory
    from .contact_tube import ContactTube
    from .mesh import annulus_mesh

    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}; got {kind!r}")
    t0 = time.perf_counter()
    ab, gap = float(ab), float(gap)
    mesh = {"n_theta": int(n_theta), "n_r": int(n_r), "grading": float(grading),
            "clustering": float(clustering), "imperfection": float(imperfection),
            "seed": int(seed), "dimple_width": None if dimple_width is None else float(dimple_width)}
    g_contact = float(theory.g_contact(ab, gap))
    g_min = max(1.0, g_contact) if g_min is None else float(g_min)
    if tube is not None:
        if tube_kwargs or base_mesh is not None or gap:
            raise ValueError("with tube= the model and its mesh are given: leave out "
                             "base_mesh, gap and the ContactTube options")
        perfect_mesh = base_mesh = tube.mesh
    if base_mesh is None:
        perfect_mesh = annulus_mesh(ab, n_theta, n_r, grading=grading, clustering=clustering)
    else:
        perfect_mesh = base_mesh
        if abs(perfect_mesh.ab - ab) > 1e-12:
            raise ValueError(f"base_mesh has A/B = {perfect_mesh.ab}, not {ab}")
        mesh.update(n_theta=int(perfect_mesh.n_theta), n_r=int(perfect_mesh.n_r),
                    grading=float(perfect_mesh.grading), clustering=float(perfect_mesh.clustering))
        if perfect_mesh.is_banded:
            mesh["grading"] = None  # the ring radii are the band rule's, not a grading
            mesh["ring_counts"] = list(perfect_mesh.ring_counts)
            mesh["ring_radii"] = [float(r) for r in perfect_mesh.ring_radii]
            mesh["n_theta_inner"] = int(perfect_mesh.ring_counts[0])
    tube = ContactTube(perfect_mesh, gap=gap, **tube_kwargs) if tube is None else tube
    mesh["n_dofs"] = int(perfect_mesh.n_dofs)

    def params_at(amplitude):  # the same topology: one compiled tube serves every amplitude
        return tube.make_params(
            perfect_mesh.with_imperfection(amplitude, seed=seed, width=dimple_width)
            if amplitude else perfect_mesh)

    rough = params_at(imperfection)
    X_ref = np.asarray(tube.params.X)  # the perfect mesh, on which the branches are compared
    bodies = tube.turning_bodies()
    lift_min = DETACH_THRESHOLD * (1.0 - ab) * float(theory.g_contact(ab, gap))

    def wall_lift(y):
        """Largest distance (B) of an outer node from the wall (or the confinement) on the
        perfect mesh."""
        y = jnp.asarray(y, jnp.float64).ravel()
        return float(tube.contact_record(y, tube.build_contact(y))["max_wall_gap"])

    def off_branch(y):
        """Why the state y, distinct from the axisymmetric one, is not on the ``kind``
        branch ("" where it is): a detached state must have left the wall (the event's
        threshold); a state of a folded inner surface on the wall belongs to the crease
        branch."""
        if kind != "detach":
            return ""
        lift = wall_lift(y)
        return "" if lift > lift_min else (
            f"the outer surface is on the wall (largest gap {lift:.2e} B, the detach event "
            f"needs {lift_min:.2e}): an attached, folded state, not a detached one")

    def result(status="ok", message="", **kw):
        base = dict(kind=kind, ab=ab, gap=gap, g_observed=None, g_fold=None, g_maxwell=None,
                    mesh=mesh, branch={"g": [], "energy_new": [], "energy_old": [],
                                       "delta": [], "max_distance": [], "sharp_nodes": [],
                                       "min_groove_angle_deg": []})
        base.update(kw)
        return OnsetResult(status=status, message=message,
                           wall_time_s=time.perf_counter() - t0, **base)

    def say(msg):
        if progress is not None:
            progress(f"[onset] {msg}")

    # 1. forward run with the imperfection, to the event and a few states past it
    def start_event(path):  # the g after which the forward run has reached the new branch
        ev = tube.events(path)[0]
        if kind == "crease":  # a crease proper: the flanks have closed onto each other
            return None if ev["crease"] is None or ev["crease_contact"] is None else max(
                ev["crease"], ev["crease_contact"])
        return ev[kind]

    def stop(path):
        ev = start_event(path)
        if ev is not None and sum(g > ev + 1e-12 for g in path.g) >= past_event:
            return f"{kind} at g={ev:.5f}"
        return None

    if start is not None:
        g_b, g_obs, fwd, n_fwd = float(start.g), None, None, 0
        y_b, msg = _start_from(tube, perfect_mesh, start, say)
        if y_b is None:
            return result("failed", msg)
    else:
        say(f"forward run to the {kind} (imperfection {imperfection} h, g ≤ {g_max}, dg {dg})")
        fwd = tube.grow(g_max, dg=dg, stop=stop, progress=progress, params=rough)
        g_obs = tube.events(fwd)[0][kind]
        n_fwd = len(fwd.g)
        if g_obs is None or start_event(fwd) is None:
            return result("failed", f"no {kind} in the forward run up to g={fwd.g[-1]:.5f} "
                          f"({fwd.status}: {fwd.message})", forward_states=n_fwd)
        g_b = float(fwd.g[-1])

    # the axisymmetric branch on the perfect mesh, up to the new branch's start
    say(("" if g_obs is None else f"{kind} observed at g={g_obs:.5f}; ")
        + f"axisymmetric branch on the perfect mesh to g={g_b:.5f}")
    axi = tube.grow(g_b, dg=dg, g_stops=(g_b,))
    if axi.status != "converged":
        return result("failed", f"axisymmetric branch: {axi.message}", g_observed=g_obs,
                      forward_states=n_fwd)
    axi_g = np.asarray(axi.g)

    def old_branch(g_i):
        k = int(np.argmin(np.abs(axi_g - g_i)))
        if abs(axi_g[k] - g_i) < 1e-12:
            return jnp.asarray(np.asarray(axi.u[k]).ravel())
        st, _, _ = tube.solve_contact(np.asarray(axi.u[k]).ravel(), g=g_i)
        return st.y if int(st.status) == NewtonStatus.CONVERGED else None

    # 2. the new-branch state carried over to the perfect mesh: the imperfection is removed
    # in ``homotopy_steps`` steps at fixed g, keeping the deformed node positions and
    # re-solving after each (Newton, or the proximal relaxation where Newton fails)
    x = None if fwd is None else np.asarray(rough.X) + np.asarray(fwd.u[-1])
    for a in ([] if fwd is None else np.linspace(imperfection, 0.0, homotopy_steps + 1)[1:]):
        p_a = params_at(float(a))
        y_a = jnp.asarray((x - np.asarray(p_a.X)).ravel())
        st, _, _ = tube.solve_contact(y_a, params=p_a, g=g_b)
        if int(st.status) != NewtonStatus.CONVERGED:
            st, _, _, _ = tube.relax(y_a, params=p_a, g=g_b)
        if int(st.status) != NewtonStatus.CONVERGED:
            return result("failed", f"carrying the {kind} state to the perfect mesh at "
                          f"g={g_b:.5f}: the solve at imperfection {a:.4f} h did not converge",
                          g_observed=g_obs, forward_states=n_fwd)
        x = np.asarray(p_a.X) + np.asarray(st.y).reshape(-1, 2)
        say(f"imperfection {a:.4f} h: re-solved ({int(st.iteration)} Newton iterations)")
        y_b = st.y
    y_o = old_branch(g_b)
    if y_o is None:
        return result("failed", f"axisymmetric branch not re-solved at g={g_b:.5f}",
                      g_observed=g_obs, forward_states=n_fwd)
    from .transfer import MeshState

    start_state = MeshState.from_mesh(perfect_mesh, np.asarray(y_b), g_b)
    g_list, e_new, e_old, dist = [g_b], [total_energy(tube, y_b, g_b)], \
        [total_energy(tube, y_o, g_b)], [branch_distance(y_b, y_o, X_ref, bodies)]
    lifts = [wall_lift(y_b)]
    angles = [tube.groove_angles(y_b)]
    if dist[0] < separation:
        return result("failed", f"the {kind} state carried to the perfect mesh at g={g_b:.5f} "
                      f"relaxed back onto the axisymmetric branch (max nodal distance "
                      f"{dist[0]:.2e} B): no distinct {kind} branch there",
                      g_observed=g_obs, forward_states=n_fwd)
    why_not = off_branch(y_b)
    if why_not:
        return result("failed", f"the {kind} state carried to the perfect mesh at "
                      f"g={g_b:.5f}: {why_not}", g_observed=g_obs, forward_states=n_fwd)
    say(f"new branch at g={g_b:.6f}: ΔE={e_new[0] - e_old[0]:+.4e}, max distance "
        f"{dist[0]:.3e} B")

    # 3. the new branch followed down in g (Newton, tangent predictor as in the forward run),
    # the axisymmetric branch re-solved at each g; the step halves whenever the branch is lost
    step, y_prev, g_prev, lost, y_b_old = dg_back, None, None, "", y_o
    n_solves, bracketed = 0, False
    tries = []  # (g, Newton iterations, NewtonStatus) of every solve, kept or lost
    while step >= fold_tol and n_solves < max_steps:
        g_try = g_list[-1] - step
        if g_try < g_min:
            lost = f"reached g_min={g_min} without losing the branch"
            break
        y_pred = tube.predict(y_b, g_list[-1], g_try, y_prev, g_prev)
        st, _, _ = tube.solve_contact(y_pred, g=g_try)
        n_solves += 1
        tries.append((g_try, int(st.iteration), int(st.status)))
        ok = int(st.status) == NewtonStatus.CONVERGED
        y_o = old_branch(g_try) if ok else None
        d = branch_distance(st.y, y_o, X_ref, bodies) if y_o is not None else math.nan
        if ok and y_o is not None and d >= separation:
            y_prev, g_prev = y_b, g_list[-1]
            y_b, y_b_old = st.y, y_o
            g_list.append(g_try), dist.append(d), angles.append(tube.groove_angles(y_b))
            lifts.append(wall_lift(y_b))
            e_new.append(total_energy(tube, y_b, g_try))
            e_old.append(total_energy(tube, y_o, g_try))
            say(f"new branch at g={g_try:.6f}: ΔE={e_new[-1] - e_old[-1]:+.4e}, max distance "
                f"{d:.3e} B")
            if bracketed:  # the next try is the midpoint of the last kept and lost g
                step *= 0.5
            elif int(st.iteration) <= 10:  # an easy step: lengthen (up to 4 dg_back)
                step = min(4.0 * dg_back, 1.5 * step)
        else:
            why = ("Newton failed" if not ok else "axisymmetric branch not re-solved"
                   if y_o is None else f"fell onto the axisymmetric branch (distance {d:.1e})")
            say(f"lost the branch at g={g_try:.6f} ({why}); step {step:.2e} -> {step / 2:.2e}")
            # a try that falls onto the axisymmetric branch brackets the fold, from then on
            # bisected; a Newton failure may be the solver's, not the branch's: halve only
            step, bracketed = 0.5 * step, bracketed or (ok and y_o is not None)
    g_fold = g_list[-1] if step < fold_tol else None
    msg = "" if g_fold is not None else (lost or f"stopped after {n_solves} solves")
    delta = [a - b for a, b in zip(e_new, e_old)]
    branch = {"g": g_list, "energy_new": e_new, "energy_old": e_old, "delta": delta,
              "max_distance": dist, "wall_lift": lifts,
              "sharp_nodes": [int(np.sum(a < CREASE_ANGLE_DEG)) for a in angles],
              "min_groove_angle_deg": [float(np.min(a)) for a in angles],
              "tries": {"g": [t[0] for t in tries], "newton_iterations": [t[1] for t in tries],
                        "newton_status": [NewtonStatus(t[2]).name.lower() for t in tries]}}

    # 4. Maxwell
    g_mx, why = maxwell_crossing(g_list, delta)
    messages = [m for m in (why, msg) if m]
    say(f"g_fold={g_fold}, g_maxwell={g_mx}, g_observed={g_obs}")
    return result("ok" if g_fold is not None and g_mx is not None else "incomplete",
                  "; ".join(messages), g_observed=None if g_obs is None else float(g_obs),
                  g_fold=g_fold, g_maxwell=g_mx, branch=branch, forward_states=n_fwd,
                  continuation_points=len(g_list), start_state=start_state,
                  fold_state=np.asarray(y_b) if g_fold is not None else None,
                  fold_state_old=np.asarray(y_b_old) if g_fold is not None else None)


def _start_from(tube, mesh, start, say):
    """energy_onset's steps 1–2 replaced by a given new-branch state: (y or None, message)."""
    from .check import check_mesh_state
    from .transfer import transfer_state

    same = np.shape(start.nodes) == np.shape(mesh.nodes) and np.array_equal(start.nodes,
                                                                             mesh.nodes)
    y = np.asarray(start.y) if same else transfer_state(start, mesh.nodes, mesh.inner_nodes,
                                                        mesh.outer_nodes)
    chk = check_mesh_state(mesh, y, float(tube.params.wall_radius))
    say(f"state of a {start.nodes.shape[0]}-node mesh at g={start.g:.6f} carried over "
        f"({'valid' if chk.valid else 'INVALID'}: min area ratio {chk.min_area_ratio:.3f})")
    if not chk.valid:
        return None, (f"the start state carried to this mesh is not admissible "
                      f"({chk.n_inverted} inverted triangles, {chk.n_crossings} boundary "
                      f"crossings, {chk.n_outside} nodes outside the wall)")
    st, _, _ = tube.solve_contact(jnp.asarray(y), g=start.g)
    if int(st.status) != NewtonStatus.CONVERGED:
        say(f"Newton from the carried state: {NewtonStatus(int(st.status)).name}; relaxing")
        st, _, _, _ = tube.relax(jnp.asarray(y), g=start.g, progress=say)
    if int(st.status) != NewtonStatus.CONVERGED:
        return None, f"the start state carried to this mesh did not converge at g={start.g:.5f}"
    say(f"re-solved on this mesh at g={start.g:.6f} ({int(st.iteration)} Newton iterations)")
    return st.y, ""
