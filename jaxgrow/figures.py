"""The paper's figures, from closed forms and real finite-element solves.

``base_figures`` writes Figs 2, 3, 4 and 6 of the reference paper (the axisymmetric state)
and ``figures_base.json`` with every number plotted and how it was made.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from . import theory
from .io import provenance, write_json, write_vtu
from .mesh import annulus_mesh
from .model import ConfinedTube
from .plotting import new_figure, save

__all__ = ["base_figures", "evolution_figures", "inner_hoop_stress", "phase_figure", "gap_figure"]


def inner_hoop_stress(rings, inner_radius):
    """σθθ at the inner surface, extrapolated from the three innermost ring averages.

    A quadratic in r through (r_j, σθθ_j), j = 0, 1, 2, evaluated at r = a (the FE mean inner
    radius). Returns a float (units of μ).
    """
    r, s = rings["r"][:3], rings["sigma_tt"][:3]
    return float(np.polyval(np.polyfit(r, s, 2), inner_radius))


def _path(ab, g_max, dg, n_theta, n_r, progress, label):
    tube = ConfinedTube(annulus_mesh(ab, n_theta, n_r))
    if progress:
        progress(f"[figures] {label}: A/B={ab}, g 1 → {g_max}, {tube.mesh.n_dofs} dofs")
    path = tube.grow(g_max, dg=dg)
    if path.status != "converged":
        raise RuntimeError(f"{label}: growth path failed: {path.message}")
    return tube, path


def base_figures(out_dir, quick=False, progress=None):
    """Write fig2/3/4/6 PNGs and figures_base.json into ``out_dir``; returns the file paths."""
    os.makedirs(out_dir, exist_ok=True)
    n_theta, n_r = (96, 12) if quick else (128, 16)
    data = {"mesh": {"n_theta": n_theta, "n_r": n_r, "pattern": "alternating", "grading": 1.5},
            "provenance": provenance()}
    files = []

    # ---- Fig 6 and Fig 2: A/B = 0.6 path to g = 1.2 (steps of 0.01, g = 1.15 on the path)
    tube, path = _path(0.6, 1.2, 0.01, n_theta, n_r, progress, "Fig 2/6")
    g = np.asarray(path.g)
    gg = np.linspace(1.0, 1.2, 201)
    fig, ax = new_figure()
    ax.plot(gg, theory.inner_radius(gg, 0.6), "k-", label="closed form (incompressible)")
    ax.plot(g, path.inner_radius, "o", ms=4, mfc="none", color="C0", label="FE (jaxgrow)")
    ax.set_xlabel("growth ratio g")
    ax.set_ylabel("inner radius a / B")
    ax.set_title("Fig 6: inner radius vs g, A/B = 0.6")
    ax.legend()
    err = np.abs(np.asarray(path.inner_radius) / np.asarray(path.inner_radius_theory) - 1)
    f6 = os.path.join(out_dir, "fig6_inner_radius.png")
    save(fig, f6, caption=f"FE mesh {n_theta}x{n_r} alternating; max |rel. error| {err[g <= 1.15 + 1e-9].max():.1e} "
         f"for g ≤ 1.15, {err[-1]:.1e} at g = 1.2")
    files.append(f6)
    data["fig6"] = {"g": g, "inner_radius_fe": path.inner_radius,
                    "inner_radius_theory": path.inner_radius_theory, "rel_error": err}

    k = int(np.argmin(np.abs(g - 1.15)))
    rings = tube.ring_averages(path.u[k], growth=tube.growth(g[k]))
    a = theory.inner_radius(1.15, 0.6)
    rr = np.linspace(a, 1.0, 200)
    fig, ax = new_figure()
    ax.plot(rr, theory.sigma_rr(rr, 1.15, 0.6), "k-", label="σrr/μ closed form")
    ax.plot(rr, theory.sigma_tt(rr, 1.15, 0.6), "k--", label="σθθ/μ closed form")
    ax.plot(rings["r"], rings["sigma_rr"], "o", ms=4, mfc="none", color="C0", label="σrr/μ FE ring average")
    ax.plot(rings["r"], rings["sigma_tt"], "s", ms=4, mfc="none", color="C3", label="σθθ/μ FE ring average")
    ax.set_xlabel("deformed radius r / B")
    ax.set_ylabel("stress / μ")
    ax.set_title("Fig 2: stresses through the wall, g = 1.15, A/B = 0.6")
    ax.legend(fontsize=8)
    f2 = os.path.join(out_dir, "fig2_stresses.png")
    save(fig, f2, caption=f"FE: area-weighted averages over each element layer, mesh {n_theta}x{n_r}")
    files.append(f2)
    data["fig2"] = {"g": float(g[k]), "r_fe": rings["r"], "sigma_rr_fe": rings["sigma_rr"],
                    "sigma_tt_fe": rings["sigma_tt"],
                    "sigma_rr_theory": theory.sigma_rr(rings["r"], g[k], 0.6),
                    "sigma_tt_theory": theory.sigma_tt(rings["r"], g[k], 0.6)}

    # ---- Fig 3: σθθ(a) vs g for three A/B
    fig, ax = new_figure()
    data["fig3"] = {}
    for i, ab in enumerate((0.6, 0.75, 0.9)):
        g_top = 1.2 if ab == 0.6 else min(1.3, 0.97 * float(theory.g_close(ab)))
        gg = np.linspace(1.0, g_top, 201)
        ax.plot(gg, theory.sigma_tt_inner(gg, ab), "-", color=f"C{i}", label=f"A/B = {ab} closed form")
        if ab == 0.6:
            t_ab, p_ab = tube, path
        else:
            t_ab, p_ab = _path(ab, g_top, 0.02, n_theta, n_r, progress, "Fig 3")
        gs, sfe = [], []
        for gk, uk, ak in zip(p_ab.g, p_ab.u, p_ab.inner_radius):
            if gk <= 1.0 + 1e-9:
                continue
            rk = t_ab.ring_averages(uk, growth=t_ab.growth(gk))
            gs.append(gk)
            sfe.append(inner_hoop_stress(rk, ak))
        ax.plot(gs, sfe, "o", ms=3.5, mfc="none", color=f"C{i}")
        data["fig3"][str(ab)] = {"g": gs, "sigma_tt_inner_fe": sfe,
                                 "sigma_tt_inner_theory": theory.sigma_tt_inner(np.asarray(gs), ab)}
    ax.plot([], [], "ko", mfc="none", ms=3.5, label="FE (extrapolated to r = a)")
    ax.set_xlabel("growth ratio g")
    ax.set_ylabel("σθθ(a) / μ")
    ax.set_title("Fig 3: hoop stress at the inner surface")
    ax.legend(fontsize=8)
    f3 = os.path.join(out_dir, "fig3_inner_hoop_stress.png")
    save(fig, f3, caption="FE: quadratic extrapolation of the three innermost ring averages to the FE inner radius")
    files.append(f3)

    # ---- Fig 4: crease onset vs A/B (closed form; FE creasing is the Contact stage)
    ab = np.linspace(0.3, 0.95, 200)
    fig, ax = new_figure()
    ax.plot(ab, theory.g_crease(ab), "k-", label="g_c: λr/λθ = 2.4 at R = A (Eq. 22)")
    ax.plot(ab, theory.g_close(ab), "k:", label="g_close: lumen closes (Eq. 15)")
    ax.set_xlabel("A / B")
    ax.set_ylabel("critical growth ratio")
    ax.set_ylim(1.0, 2.0)
    ax.set_title("Fig 4: crease onset (Hong criterion)")
    ax.legend(fontsize=8)
    f4 = os.path.join(out_dir, "fig4_crease_onset.png")
    save(fig, f4, caption="Closed forms of MODEL.md; δ = 0")
    files.append(f4)
    data["fig4"] = {"ab": ab, "g_crease": theory.g_crease(ab), "g_close": theory.g_close(ab)}

    fj = os.path.join(out_dir, "figures_base.json")
    write_json(fj, data)
    files.append(fj)
    return files


# ---------------------------------------------------------------------- sweeps (Figs 10, 12)
PHASE_COLOURS = {"crease": "#cfe3f5", "crease-then-detach": "#e2d4f0", "detach": "#f6d2cc",
                 "detach-then-crease": "#f5e6c8", "none": "#eeeeee", "undetermined": "#ffffff"}
PHASE_LETTERS = {"crease": "A", "crease-then-detach": "B", "detach": "C"}


def _load_rows(results_json):
    with open(results_json) as fh:
        return json.load(fh)


def _event_markers(ax, x, rows, scale=None):
    s = (lambda r: 1.0) if scale is None else scale
    for key, style, label in (("g_crease", dict(marker="o", color="C0"), "crease (observed)"),
                              ("g_detach", dict(marker="^", color="C3"), "detach (observed)")):
        pts = [(xi, r[key] / s(r)) for xi, r in zip(x, rows) if r[key] is not None]
        if pts:
            ax.plot(*zip(*pts), ls="none", ms=7, label=label, **style)
    ends = [(xi, r["g_end"] / s(r)) for xi, r in zip(x, rows)
            if not r["complete"] and r["g_end"] is not None]
    if ends:
        ax.plot(*zip(*ends), ls="none", marker="x", color="0.4", ms=8,
                label="run ended (incomplete)")


def phase_figure(results_json, out_png):
    """Phase diagram over A/B from a ``jaxgrow phase`` results table (the paper's Fig. 10):
    shaded bands A (crease only), B (crease then detach), C (detach), observed crease and
    detachment ratios, and the closed-form (Hong) crease curve with the lumen-closure ratio."""
    data = _load_rows(results_json)
    rows = sorted(data["cases"], key=lambda r: r["ab"])
    ab = np.array([r["ab"] for r in rows])
    gap = rows[0]["gap"]
    fig, ax = new_figure(6.4, 4.4)
    edges = np.concatenate([[ab[0] - 0.5 * (ab[1] - ab[0]) if len(ab) > 1 else ab[0] - 0.025],
                            0.5 * (ab[1:] + ab[:-1]),
                            [ab[-1] + 0.5 * (ab[-1] - ab[-2]) if len(ab) > 1 else ab[0] + 0.025]])
    for r, lo, hi in zip(rows, edges[:-1], edges[1:]):
        ax.axvspan(lo, hi, color=PHASE_COLOURS.get(r["phase"], "white"), lw=0,
                   hatch=None if r["complete"] else "//", alpha=1.0)
        letter = PHASE_LETTERS.get(r["phase"], "?" if not r["complete"] else "–")
        ax.text(0.5 * (lo + hi), 0.985, letter, transform=ax.get_xaxis_transform(), ha="center",
                va="top", fontsize=10, weight="bold")
    s = np.linspace(edges[0], edges[-1], 200)
    s = s[(s > 0) & (s < 1)]
    ax.plot(s, theory.g_crease(s, gap), "k-", label="crease, closed form (λr/λθ = 2.4)")
    ax.plot(s, theory.g_close(s, gap), "k:", label="lumen closure")
    _event_markers(ax, ab, rows)
    ax.set_xlim(edges[0], edges[-1])
    g_hi = max([r["g_end"] or 1.0 for r in rows] + [float(theory.g_crease(ab.max(), gap))])
    ax.set_ylim(0.98 * float(theory.g_contact(ab.min(), gap)), 1.05 * g_hi)
    ax.set_xlabel("A/B")
    ax.set_ylabel("growth ratio g")
    st = data["settings"]
    ax.set_title(f"δ/h = {gap:g}; mesh {st['n_theta']}×{st['n_r']}, imperfection "
                 f"{st['imperfection']:g} h   (A crease, B crease→detach, C detach)", fontsize=9)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.0, 0.93))
    save(fig, out_png)
    return out_png


def gap_figure(results_json, out_png):
    """Critical growth ratios against δ/h from a ``jaxgrow gap`` results table (the paper's
    Fig. 12), and the same divided by g₀ = 1 + δ/B: in the quasi-static model they should be
    flat (the problem after contact is the zero-gap one magnified by g₀)."""
    data = _load_rows(results_json)
    rows = sorted(data["cases"], key=lambda r: r["gap"])
    d = np.array([r["gap"] for r in rows])
    ab = rows[0]["ab"]
    fig, axes = new_figure(9.6, 4.0, ncols=2)
    ds = np.linspace(0.0, max(d.max(), 1e-3), 200)
    ax = axes[0]
    for r, lo, hi in zip(rows, np.r_[d[0], 0.5 * (d[1:] + d[:-1])], np.r_[0.5 * (d[1:] + d[:-1]), d[-1]]):
        ax.axvspan(lo, hi, color=PHASE_COLOURS.get(r["phase"], "white"), lw=0)
    ax.plot(ds, theory.g_crease(ab, ds), "k-", label="crease, closed form")
    ax.plot(ds, theory.g_contact(ab, ds), "k--", label="contact g₀ = 1 + δ/B")
    _event_markers(ax, d, rows)
    ax.set_xlabel("δ/h")
    ax.set_ylabel("growth ratio g")
    ax.set_title(f"A/B = {ab:g}", fontsize=9)
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.axhline(float(theory.g_crease(ab, 0.0)), color="k", label="crease, closed form, δ = 0")
    _event_markers(ax, d, rows, scale=lambda r: r["g_contact"])
    ax.set_xlabel("δ/h")
    ax.set_ylabel("g / g₀")
    lines = []
    for key, name in (("g_crease_scaled", "crease"), ("g_detach_scaled", "detach")):
        v = [r[key] for r in rows if r[key] is not None]
        if len(v) > 1:
            lines.append(f"{name}: max/min − 1 = {100 * (max(v) / min(v) - 1):.2f} %")
    if lines:
        ax.text(0.02, 0.02, "\n".join(lines), transform=ax.transAxes, fontsize=8, va="bottom")
    ax.set_title("scaled by the growth ratio at contact", fontsize=9)
    ax.legend(fontsize=8)
    save(fig, out_png)
    return out_png


# ---------------------------------------------------------------------- evolution (Figs 7-9)
#: the paper's three evolution figures: A/B, the g the run goes to, its figure number, δ/h
EVOLUTION_RUNS = ((0.6, 1.24, 7, 0.0), (0.75, 1.5, 9, 0.0), (0.9, 2.05, 8, 0.0))
#: Fig. 13: the evolution of A/B = 0.6 with a gap δ/h = 0.8 (contact at g₀ = 1.32)
GAP_EVOLUTION_RUN = ((0.6, 1.62, 13, 0.8),)


def _pick_snapshots(g, events, g_ref, n=5):
    """Indices of up to n states (sorted): the state nearest g_ref (e.g. the closed-form
    crease onset), the last state before and the first at each event, and the last state;
    filled up with evenly spaced states after g_ref."""
    g = np.asarray(g)
    last = len(g) - 1
    picks = {int(np.argmin(np.abs(g - g_ref))), last}
    for v in sorted(v for v in events.values() if v is not None):
        k = int(np.argmin(np.abs(g - v)))
        picks.update({max(k - 1, 0), k})
    picks = sorted(picks)
    if len(picks) > n:  # keep the first, the last, and the event states
        picks = picks[: n - 1] + [last]
    fill = [int(k) for k in np.linspace(picks[0], last, 2 * n) if int(k) not in picks]
    while len(picks) < n and fill:
        picks.append(fill.pop(len(fill) // 2))
        picks = sorted(set(picks))
    return picks


#: the evolution run that takes longest (A/B = 0.9, through its snap), run in a second
#: process when ``jobs`` = 2
PARALLEL_RUN = "fig8"


def evolution_job(out_dir, quick, runs, json_name, verbose):
    """One :func:`evolution_figures` call in a worker process (spawned: a fresh interpreter,
    so float64 is switched on here). Its progress lines go to stderr prefixed with
    "[worker]", without the per-step lines. Returns (files written, wall time in s)."""
    import sys

    import jax

    jax.config.update("jax_enable_x64", True)

    def say(msg):
        if verbose and not msg.startswith("g="):  # the per-step lines stay in the main process
            print(f"[worker] {msg}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    files = evolution_figures(out_dir, quick=quick, progress=say, runs=runs, json_name=json_name)
    return files, time.perf_counter() - t0


def start_parallel_run(out_dir, quick, verbose, runs=EVOLUTION_RUNS):
    """Start the PARALLEL_RUN of ``runs`` in a spawned process; returns (pool, future, the
    runs left for this process). Finish with :func:`merge_parallel_run`."""
    import concurrent.futures
    import multiprocessing

    par = tuple(r for r in runs if f"fig{r[2]}" == PARALLEL_RUN)
    rest = tuple(r for r in runs if f"fig{r[2]}" != PARALLEL_RUN)
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=1, mp_context=multiprocessing.get_context("spawn"))
    future = pool.submit(evolution_job, out_dir, quick, par,
                         f"figures_evolution_{PARALLEL_RUN}.json", verbose)
    return pool, future, rest


def merge_parallel_run(out_dir, pool, future, runs=EVOLUTION_RUNS,
                       json_name="figures_evolution.json", started=None):
    """Wait for the second process, merge its run into ``json_name`` (in the order of
    ``runs``) and return (its files, its wall time in s). ``started``: the
    ``time.perf_counter()`` at which the two-process call began; its wall time then goes to
    the JSON as ``wall_time_s``."""
    files, wall = future.result()
    pool.shutdown()
    part = os.path.join(out_dir, f"figures_evolution_{PARALLEL_RUN}.json")
    with open(os.path.join(out_dir, json_name)) as fh:
        merged = json.load(fh)
    with open(part) as fh:
        merged["runs"].update(json.load(fh)["runs"])
    order = [f"fig{r[2]}" for r in runs]
    merged["runs"] = {k: merged["runs"][k] for k in order if k in merged["runs"]}
    merged["second_process"] = PARALLEL_RUN
    merged["jobs"] = 2
    merged.pop("wall_time_s", None)  # the first process's share only
    if started is not None:
        merged["wall_time_s"] = time.perf_counter() - started
    write_json(os.path.join(out_dir, json_name), merged)
    os.remove(part)
    return [f for f in files if not f.endswith(".json")], wall


def evolution_figures(out_dir, quick=False, progress=None, runs=EVOLUTION_RUNS,
                      json_name="figures_evolution.json", jobs: int = 1):
    """The paper's Figs 7–9: a self-contact run per A/B (default mesh 128×16, or 64×8 with
    ``quick``; imperfection 0.01 h random, seed 0) and a strip of deformed states coloured by
    von Mises stress with the wall drawn, the g of each panel in its title and the events in
    the caption. Every accepted state is checked by :func:`jaxgrow.check.check_mesh_state`
    (no inverted triangle, no crossing boundary segments, no node outside the wall); the
    counts, the events and the run times go to ``figures_evolution.json``.

    ``jobs`` = 2: the longest run (PARALLEL_RUN, the thin tube's snap) goes to a second,
    spawned process while this one does the others; the runs are the same solves, so the
    results are too, and on a 2-core CPU the wall time falls from the sum of the runs to
    about the longer share. ``wall_time_s`` in the JSON is the whole call's."""
    if jobs not in (1, 2):
        raise ValueError(f"jobs must be 1 or 2; got {jobs}")
    if jobs == 2 and len(runs) > 1 and any(f"fig{r[2]}" == PARALLEL_RUN for r in runs):
        t0 = time.perf_counter()
        pool, future, rest = start_parallel_run(out_dir, quick, progress is not None, runs)
        if progress:
            progress(f"[figures] {PARALLEL_RUN} runs in a second process")
        try:
            files = evolution_figures(out_dir, quick=quick, progress=progress, runs=rest,
                                      json_name=json_name)
        except BaseException:
            pool.shutdown(cancel_futures=True)
            raise
        more, _ = merge_parallel_run(out_dir, pool, future, runs, json_name, started=t0)
        return more + files

    from .check import check_mesh_state
    from .contact_tube import ContactTube
    from .plotting import plot_mesh

    os.makedirs(out_dir, exist_ok=True)
    t_all = time.perf_counter()
    n_theta, n_r = (64, 8) if quick else (128, 16)
    data = {"mesh": {"n_theta": n_theta, "n_r": n_r, "pattern": "alternating", "grading": 1.5},
            "imperfection": {"amplitude": 0.01, "mode": None, "seed": 0},
            "provenance": provenance(), "runs": {}}
    files = []
    for ab, g_max, fig_no, gap in runs:
        mesh = annulus_mesh(ab, n_theta, n_r).with_imperfection(0.01, seed=0)
        tube = ContactTube(mesh, gap=gap)
        if progress:
            progress(f"[figures] Fig {fig_no}: A/B={ab}, δ/h={gap}, g 1 → {g_max}, "
                     f"{mesh.n_dofs} dofs, self-contact")
        t0 = time.perf_counter()
        path = tube.grow(g_max, dg=0.01, progress=progress)
        wall_s = time.perf_counter() - t0
        events, phase = tube.events(path)
        rc = float(tube.params.wall_radius)
        checks = [check_mesh_state(mesh, u, rc) for u in path.u]
        bad = [float(g) for g, c in zip(path.g, checks) if not c.valid]
        bad_why = [{"g": float(g), "message": c.message, "n_crossings": c.n_crossings,
                    "crossing_pairs": c.crossing_pairs[:8], "n_inverted": c.n_inverted,
                    "n_outside": c.n_outside}
                   for g, c in zip(path.g, checks) if not c.valid]
        if bad_why:  # keep the states that fail, to be looked at (ParaView: Warp By Vector)
            for item, k in zip(bad_why[:3], [i for i, c in enumerate(checks) if not c.valid]):
                vtu = os.path.join(out_dir, f"invalid_fig{fig_no}_g{path.g[k]:.5f}.vtu")
                write_vtu(vtu, mesh, path.u[k], {"layer": mesh.element_layer},
                          field_data={"wall_radius": rc, "g": float(path.g[k])})
                item["vtu"] = os.path.basename(vtu)
        picks = _pick_snapshots(path.g, {k: events[k] for k in ("crease", "detach")},
                                float(theory.g_crease(ab, gap)))
        fig, axes = new_figure(3.0 * len(picks), 3.8, ncols=len(picks))
        axes = np.atleast_1d(axes)
        for ax, k in zip(axes, picks):
            f = tube.element_fields(path.u[k], growth=tube.growth(path.g[k]))
            plot_mesh(ax, mesh.nodes, mesh.triangles, path.u[k], f["von_mises"], wall_radius=rc,
                      cmap="viridis")
            ax.set_title(f"g = {path.g[k]:.4f}", fontsize=9)
        ev = ", ".join(f"{k} at g = {v:.4f}" for k, v in events.items() if v is not None) or "none"
        caption = (f"Fig {fig_no}: A/B = {ab}, δ/h = {gap:g}, mesh {n_theta}×{n_r}, imperfection "
                   f"0.01 h; colour: "
                   f"von Mises stress / μ (per panel scale). Panels at g = "
                   + ", ".join(f"{path.g[k]:.4f}" for k in picks)
                   + f". Events: {ev}; phase {phase}; run {path.status} at g = {path.g[-1]:.4f}; "
                   f"{len(path.g)} accepted states, {len(bad)} invalid.")
        name = os.path.join(out_dir, f"fig{fig_no}_evolution_ab{ab:g}"
                            + (f"_gap{gap:g}" if gap else "") + ".png")
        save(fig, name, caption=caption)
        files.append(name)
        data["runs"][f"fig{fig_no}"] = {
            "ab": ab, "gap": gap, "g_contact": float(theory.g_contact(ab, gap)),
            "g_crease_theory": float(theory.g_crease(ab, gap)),
            "figure": os.path.basename(name), "g_max": g_max, "status": path.status,
            "message": path.message, "g_end": path.g[-1], "events": events, "phase": phase,
            "snapshot_g": [path.g[k] for k in picks], "accepted_states": len(path.g),
            "invalid_states_g": bad, "invalid_states": bad_why, "cutbacks": path.cutbacks,
            "wall_time_s": wall_s,
            "caption": caption,
            "path": {"g": path.g, "max_wall_gap": path.extra["max_wall_gap"],
                     "min_groove_angle_deg": path.extra["min_groove_angle_deg"],
                     "lumen_area": path.extra["lumen_area"],
                     "active_inner_contacts": path.extra["active_inner_contacts"],
                     "active_outer_contacts": path.extra["active_outer_contacts"]},
        }
    fj = os.path.join(out_dir, json_name)
    data["jobs"] = 1
    data["wall_time_s"] = time.perf_counter() - t_all
    write_json(fj, data)
    files.append(fj)
    return files
