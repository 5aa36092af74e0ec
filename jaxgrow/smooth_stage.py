"""Stage 1 of a sweep: the smooth part of every case's growth path, batched.

The wall-only tube grows on the grid g = g₀·s (g₀ = 1 + δ/B), every case of a batch through
one jit-compiled, ``jax.vmap``-ed load step (tangent predictor of
:func:`jaxgrow.drivers.predictor.predict` and Newton), until its first Newton failure, the
first sign of a fold of its inner surface or a lift of its outer surface. See
:mod:`jaxgrow.sweep` for the two stages together.
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .drivers.predictor import clip_outer_step, predict
from .model import ConfinedTube
from .solvers.newton import NewtonStatus, newton_solve, status_message
from .tube.events import lumen_angles_deg, lumen_area

__all__ = ["SmoothStepper", "smooth_stage"]


class SmoothStepper:
    """The smooth stage's step for one mesh topology: predictor + Newton, jit-compiled once
    for single cases and once vmapped over a batch.

    With several local CPU devices (``jax.local_devices(backend="cpu")``, made with
    ``XLA_FLAGS=--xla_force_host_platform_device_count=N``; CPU because the KLU and PARDISO
    solves are CPU-only custom calls) the vmapped step runs under ``jax.shard_map``: the batch axis is
    split over a one-axis device mesh, each device runs the vmapped step on its share, and a batch
    whose size is not a multiple of the device count is padded with copies of its last case,
    whose results are dropped. ``n_devices`` says how many devices a batch is sharded over."""

    def __init__(self, tube: ConfinedTube, devices=None):
        self.tube = tube
        self.loop = jnp.asarray(tube.mesh.inner_loop(), jnp.int32)
        self.single = jax.jit(self._step)
        devices = list(jax.local_devices(backend="cpu") if devices is None else devices)
        self.n_devices = len(devices)
        vstep = jax.vmap(self._step)
        if self.n_devices > 1:
            from jax.sharding import Mesh, PartitionSpec

            mesh = Mesh(np.asarray(devices), ("batch",))
            spec = PartitionSpec("batch")
            vstep = jax.shard_map(vstep, mesh=mesh, in_specs=spec, out_specs=spec,
                                  check_vma=False)
        self._batched = jax.jit(vstep)

    def batched(self, *args):
        """The vmapped step over a batch (leading axis of every argument), sharded over the
        local devices when there are several."""
        n = self.n_devices
        B = int(jax.tree_util.tree_leaves(args)[0].shape[0])
        pad = (-B) % n
        if pad:
            args = jax.tree_util.tree_map(
                lambda a: jnp.concatenate([a, jnp.repeat(a[-1:], pad, axis=0)]), args)
        out = self._batched(*args)
        return jax.tree_util.tree_map(lambda a: a[:B], out) if pad else out

    def _step(self, y_cur, y_prev, has_prev, g_prev, g, g_try, params):
        t = self.tube
        on = t.outer_nodes
        y_pred = predict(
            y_cur, t.path_tangent(y_cur, params, g), g, g_try, y_prev, g_prev, has_prev,
            clip=lambda y, dy: clip_outer_step(on, y, dy, params.X, params.wall_radius),
            max_step=lambda y, dy: t.max_step(y, dy, params))
        state = newton_solve(t.problem, y_pred, (params, t.growth(g_try)), t.options)
        xs = params.X + state.y.reshape(-1, 2)
        gap = jnp.max(params.wall_radius - jnp.linalg.norm(xs[on], axis=1))
        return state, gap, jnp.min(lumen_angles_deg(xs, self.loop)), lumen_area(xs, self.loop)


def _stack(trees):
    return jax.tree_util.tree_map(lambda *v: jnp.stack(v), *trees)


def smooth_stage(cases: Sequence, settings, method: str = "vmap",
                 stepper: SmoothStepper | None = None) -> list[dict]:
    """Stage 1 for cases sharing one topology. Returns per case a dict with ``g``
    (accepted growth ratios), ``y`` (last accepted state, (2N,)), ``max_wall_gap``,
    ``min_groove_angle_deg`` (per accepted state), ``reason`` (why it ended),
    ``newton_iterations`` (per step) and ``failed_at`` (g of the failed step or None).

    ``method``: "vmap" advances the whole batch per call of one vmapped step (a batch of one
    too, so a case gets bitwise the same states alone or in a batch); "sequential" runs each
    case through the same step compiled without vmap (states equal to round-off)."""
    if method not in ("vmap", "sequential"):
        raise ValueError(f"method must be 'vmap' or 'sequential'; got {method!r}")
    meshes = [settings.mesh(c) for c in cases]
    if stepper is None:
        stepper = SmoothStepper(ConfinedTube(meshes[0], gap=cases[0].gap, kappa=settings.kappa,
                                                 volumetric=settings.volumetric))
    tube = stepper.tube
    params = [tube.make_params(m, c.gap) for m, c in zip(meshes, cases)]
    if method == "sequential" and len(cases) > 1:
        return [smooth_stage([c], settings, "sequential", stepper)[0] for c in cases]
    B = len(cases)
    g0 = np.array([c.g_contact for c in cases])
    dgs = settings.dg * g0
    g_max = np.array([settings.g_max(c) for c in cases])
    h = np.array([(1.0 - c.ab) * c.g_contact for c in cases])
    gap_stop = 0.1 * settings.detach_threshold * h
    # start: the stress-free state at g₀ shrunk uniformly to d̂/2 inside the wall (for δ = 0
    # this is ConfinedTube.initial_displacement), solved by Newton at g₀ in the first call
    g = g0.copy()
    X = [np.asarray(p.X) for p in params]
    on = np.asarray(tube.mesh.outer_nodes)
    y_cur = np.empty((B, X[0].size))
    for i in range(B):
        r_out = np.max(np.linalg.norm(g0[i] * X[i][on], axis=1))
        target = float(params[i].wall_radius) - 0.5 * float(params[i].dhat)
        y_cur[i] = ((g0[i] * min(1.0, target / r_out) - 1.0) * X[i]).ravel()
    y_prev, g_prev = y_cur.copy(), g.copy()
    has_prev = np.zeros(B, bool)
    k = np.full(B, -1)  # grid index: g = g0 (1 + k dg); k = -1 → the first call solves at g0
    active = np.ones(B, bool)
    out = [dict(g=[], max_wall_gap=[], min_groove_angle_deg=[], lumen_area=[],
                newton_iterations=[], reason="", failed_at=None) for _ in range(B)]
    batched = method == "vmap"  # (a batch of one too: the same vmapped program)
    p_batch = _stack(params) if batched else None
    while active.any():
        g_try = np.where(active, np.minimum(g0 * (1.0 + (k + 1) * settings.dg), g_max), g)
        args = (y_cur, y_prev, has_prev, g_prev, g, g_try)
        if batched:
            state, gap, ang, area = stepper.batched(*(jnp.asarray(a) for a in args), p_batch)
        else:
            res = stepper.single(*(jnp.asarray(a[0]) for a in args), params[0])
            state, gap, ang, area = jax.tree_util.tree_map(lambda v: jnp.asarray(v)[None], res)
        status = np.asarray(state.status)
        ys = np.asarray(state.y)
        gap, ang, its = np.asarray(gap), np.asarray(ang), np.asarray(state.iteration)
        area = np.asarray(area)
        for i in np.flatnonzero(active):
            if status[i] != NewtonStatus.CONVERGED:
                if k[i] < 0:
                    raise RuntimeError(f"case {cases[i].key}: the initial solve at g₀ = "
                                       f"{g0[i]:.6f} failed: {status_message(int(status[i]))}")
                active[i] = False
                out[i]["failed_at"] = float(g_try[i])
                out[i]["reason"] = (f"Newton failed at g={g_try[i]:.6f}: "
                                    f"{status_message(int(status[i]))}")
                continue
            y_prev[i], g_prev[i], has_prev[i] = y_cur[i], g[i], k[i] >= 0
            y_cur[i], g[i], k[i] = ys[i], g_try[i], k[i] + 1
            o = out[i]
            o["g"].append(float(g[i]))
            o["max_wall_gap"].append(float(gap[i]))
            o["min_groove_angle_deg"].append(float(ang[i]))
            o["lumen_area"].append(float(area[i]))
            o["newton_iterations"].append(int(its[i]))
            if g[i] >= g_max[i] - 1e-12:
                active[i], o["reason"] = False, "reached g_max"
            elif ang[i] < settings.smooth_angle_deg:
                active[i], o["reason"] = False, (f"lumen angle {ang[i]:.1f}° < "
                                                 f"{settings.smooth_angle_deg}°")
            elif gap[i] > gap_stop[i]:
                active[i], o["reason"] = False, f"wall gap {gap[i]:.2e} > {gap_stop[i]:.2e}"
    for i in range(B):
        out[i]["y"] = y_cur[i]
        out[i]["dg"] = float(dgs[i])
    return out
