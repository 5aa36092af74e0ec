"""``jaxgrow paper``: every figure of the reference paper from real solves, with a report.

Figs 2, 3, 4, 6 (the axisymmetric state, :func:`jaxgrow.runner.run_base`), 7, 8, 9
(self-contact evolutions, :func:`jaxgrow.runner.run_evolutions`), 10 and 12 (sweeps,
:mod:`jaxgrow.sweep`) and 13 (the evolution with a gap δ/h = 0.8). ``report.md`` and
``report.html`` put each figure next to the closed form or the paper's claim, with a sentence
on agreement or disagreement and the numbers; ``paper.json`` holds the numbers and the
provenance. ``quick`` uses coarse meshes and few cases (a smoke test of the whole pipeline,
minutes on a 2-core CPU); the full run uses the default meshes.
"""

from __future__ import annotations

import contextlib
import html
import json
import os
import time

import numpy as np

from . import theory
from .figures import base_plots, evolution_strip, gap_figure, phase_figure
from .io import atomic_write, provenance, write_json
from .runner import GAP_EVOLUTION_RUN, PARALLEL_RUN, SecondProcess, run_base, run_evolutions
from .sweep import Case, SweepSettings, phase_boundaries, run_sweep

__all__ = ["make_paper", "PAPER_PLAN"]

#: what each mode runs: mesh of the evolutions, the sweep mesh and cases
PAPER_PLAN = {
    # quick: Fig. 10 is drawn from the three 64×8 evolution runs (a 32×4 sweep is too coarse
    # to resolve the transition band, and a 64×8 one would double the run time)
    "quick": {"evolution_mesh": "64×8", "sweep_mesh": (32, 4), "phase_ab": None,
              "gap_values": [0.0, 0.8]},
    "full": {"evolution_mesh": "128×16", "sweep_mesh": (64, 8),
             "phase_ab": [round(a, 4) for a in np.linspace(0.5, 0.95, 10)],
             "gap_values": [0.0, 0.4, 0.8, 1.2]},
}


def _fmt(v, nd=4):
    return "none" if v is None else f"{v:.{nd}f}"


def _verdict(ok):
    return "**agrees**" if ok else "**disagrees**"


def make_paper(out_dir, quick=False, progress=None, jobs: int = 1) -> dict:
    """Run everything and write ``report.md``, ``report.html`` and ``paper.json`` under
    ``out_dir``; returns the report's data. Sweeps resume from ``out_dir`` if rerun.

    ``jobs``: 1 runs everything in this process; 2 runs the longest evolution (Fig. 8, the
    thin tube's snap) in a second, spawned process (:class:`jaxgrow.runner.SecondProcess`)
    while this one runs the rest (same solves, same results; on a 2-core CPU the wall time
    falls from about the sum of all runs to about the longer of the two shares)."""
    if jobs not in (1, 2):
        raise ValueError(f"jobs must be 1 or 2; got {jobs}")
    plan = PAPER_PLAN["quick" if quick else "full"]
    os.makedirs(out_dir, exist_ok=True)
    t_start = time.perf_counter()
    timings = {}
    timed = _timer(timings, progress)
    evo_dir = os.path.join(out_dir, "evolution")
    second = None
    if jobs == 2:  # start the longest evolution first, in its own process
        second = SecondProcess(evo_dir, evolution_strip, quick, progress is not None)
        if progress:
            progress(f"[paper] {PARALLEL_RUN} runs in a second process")
    with contextlib.nullcontext() if second is None else second:
        sections = _base_sections(os.path.join(out_dir, "base"), quick, progress, timed)
        evo, evo13 = _evolutions(evo_dir, quick, progress, timed, timings, second)
    sections += _evolution_sections(evo, evo13)
    n_t, n_r = plan["sweep_mesh"]
    settings = SweepSettings(n_theta=n_t, n_r=n_r)
    sections += _phase_section(out_dir, plan, settings, evo, progress, timed)
    sections += _gap_section(out_dir, plan, settings, progress, timed)

    total = time.perf_counter() - t_start
    data = {"quick": bool(quick), "plan": plan, "jobs": jobs, "timings_s": timings,
            "wall_time_s": total,
            "sections": [{"title": t, "figure": f, "text": s} for t, f, s in sections],
            "provenance": provenance()}
    write_json(os.path.join(out_dir, "paper.json"), data)
    _write_reports(out_dir, sections, quick, total)
    return data


def _timer(timings, progress):
    """``timed(name, fn, *a, **kw)``: ``fn(*a, **kw)``, its wall time kept in ``timings[name]``."""
    def timed(name, fn, *a, **kw):
        t0 = time.perf_counter()
        out = fn(*a, **kw)
        timings[name] = time.perf_counter() - t0
        if progress:
            progress(f"[paper] {name} done in {timings[name]:.0f} s")
        return out

    return timed


def _base_sections(base_dir, quick, progress, timed):
    """Figs 2, 3, 4, 6: run them, and a section on each."""
    timed("figs 2 3 4 6", run_base, base_dir, base_plots, quick=quick, progress=progress)
    with open(os.path.join(base_dir, "figures_base.json")) as fh:
        base = json.load(fh)
    sections = []
    err6 = np.asarray(base["fig6"]["rel_error"], float)
    g6 = np.asarray(base["fig6"]["g"], float)
    e6 = float(np.max(err6[g6 <= 1.15 + 1e-9]))
    f2 = base["fig2"]
    srr = np.abs(np.asarray(f2["sigma_rr_fe"]) / np.asarray(f2["sigma_rr_theory"]) - 1)
    stt = np.abs(np.asarray(f2["sigma_tt_fe"]) / np.asarray(f2["sigma_tt_theory"]) - 1)
    sections.append(("Fig. 6: inner radius against g (A/B = 0.6)", "base/fig6_inner_radius.png",
                     f"Closed form a(g) of the incompressible axisymmetric state against the FE: "
                     f"largest relative error {e6:.1e} for g ≤ 1.15 and {float(err6[-1]):.1e} at "
                     f"g = 1.2 (past the surface instability the smooth state is still followed on "
                     f"this perfect mesh). {_verdict(e6 < 1e-2)} with the closed form, as the paper's "
                     f"Fig. 6 does."))
    sections.append(("Fig. 2: stresses through the wall (g = 1.15, A/B = 0.6)",
                     "base/fig2_stresses.png",
                     f"FE ring averages against the closed forms (Eqs. 18–19): median relative "
                     f"difference {np.median(srr):.1%} in σrr and {np.median(stt):.1%} in σθθ "
                     f"(largest {srr.max():.1%} and {stt.max():.1%}, in the innermost rings where "
                     f"the stress gradient is steepest). {_verdict(np.median(stt) < 0.05)}."))
    sections.append(("Fig. 3: hoop stress at the inner surface", "base/fig3_inner_hoop_stress.png",
                     "σθθ(a) against g for A/B = 0.6, 0.75, 0.9, FE (quadratic extrapolation of "
                     "the innermost rings) on the closed form; the compression at the lumen "
                     "grows fastest for thick tubes, as in the paper."))
    sections.append(("Fig. 4: crease onset against A/B (closed form)", "base/fig4_crease_onset.png",
                     "g_c² = 2.4/(2.4 − 1.4(A/B)²) (Hong's λr/λθ = 2.4 at R = A; the paper's Eq. 22) "
                     f"and lumen closure: g_c(0.6) = {theory.g_crease(0.6):.5f}, "
                     f"g_c(0.9) = {theory.g_crease(0.9):.5f}. Closed form only: the observed "
                     "creases are in Figs 7 and 10."))
    return sections


def _evolutions(evo_dir, quick, progress, timed, timings, second):
    """Figs 7, 8, 9 and 13: run them (Fig 8 in ``second`` where given, merged here); their
    records in ``figures_evolution.json`` and Fig 13's."""
    if second is None:
        timed("figs 7 8 9", run_evolutions, evo_dir, evolution_strip, quick=quick,
              progress=progress)
    else:
        timed("figs 7 9", run_evolutions, evo_dir, evolution_strip, quick=quick,
              progress=progress, runs=second.rest)
    timed("fig 13", run_evolutions, evo_dir, evolution_strip, quick=quick, progress=progress,
          runs=GAP_EVOLUTION_RUN, json_name="figures_gap_evolution.json")
    if second is not None:  # wait for the second process and merge its run into the JSON
        t0 = time.perf_counter()
        _, timings[f"{PARALLEL_RUN} (second process)"] = second.merge()
        timings[f"waiting for {PARALLEL_RUN}"] = time.perf_counter() - t0
    with open(os.path.join(evo_dir, "figures_evolution.json")) as fh:
        evo = json.load(fh)["runs"]
    with open(os.path.join(evo_dir, "figures_gap_evolution.json")) as fh:
        evo13 = json.load(fh)["runs"]["fig13"]
    return evo, evo13


def _evolution_sections(evo, evo13):
    """A section on each of Figs 7, 8, 9 and 13, against the paper's claims."""
    sections = []
    claims = {"fig7": ("crease", "creases on the inner surface and stays on the wall"),
              "fig8": ("detach", "detaches and snaps inward before any crease"),
              "fig9": ("crease-then-detach", "creases first, then detaches")}
    for key, title_ab in (("fig7", 0.6), ("fig8", 0.9), ("fig9", 0.75)):
        r = evo[key]
        want, claim = claims[key]
        seen = r["phase"]
        ok = seen == want or (want == "detach" and seen == "detach-then-crease")
        ev = r["events"]
        extra = ""
        if key == "fig7" and ev["crease"] is not None:
            extra = (f" The crease lies {ev['crease'] / r['g_crease_theory'] - 1:+.1%} from the "
                     f"closed-form g_c = {r['g_crease_theory']:.4f}.")
        lift = max(r["path"]["max_wall_gap"]) / (1.0 - r["ab"])
        extra += (f" The outer surface's largest distance from the wall is {lift:.2%} of h "
                  f"(detach: more than 1 % of h).")
        if key == "fig9":
            extra += (" At this A/B the detach event is marginal: the creases, not a snap "
                      "inward, take up the growth, and the lift changes with the imperfection "
                      "and the mesh (docs/guide/self-contact.md, \"A/B = 0.75\"; "
                      "benchmarks/evolution_lift.py).")
        sections.append((f"Fig. {key[3:]}: evolution, A/B = {title_ab}", f"evolution/{r['figure']}",
                         f"The paper: the tube {claim}. Here: phase {seen}, crease at g = "
                         f"{_fmt(ev['crease'])}, detach at {_fmt(ev['detach'])}, the run "
                         f"{r['status']} at g = {r['g_end']:.4f} ({r['accepted_states']} states, "
                         f"{len(r['invalid_states_g'])} failing the geometric check).{extra} "
                         f"{_verdict(ok)} with the paper."))
    ev13 = evo13["events"]
    sections.append(("Fig. 13: evolution with a gap, A/B = 0.6, δ/h = 0.8",
                     f"evolution/{evo13['figure']}",
                     f"Stress-free growth to contact at g₀ = {evo13['g_contact']:.2f}, then creases: "
                     f"crease at g = {_fmt(ev13['crease'])} (g/g₀ = "
                     f"{_fmt(None if ev13['crease'] is None else ev13['crease'] / evo13['g_contact'])}"
                     f"), detach {_fmt(ev13['detach'])}; phase {evo13['phase']}. The paper shows "
                     f"creases and then detachment at this gap; see Fig. 12 for why the model "
                     f"predicts the zero-gap morphology instead."))
    return sections


def _phase_section(out_dir, plan, settings, evo, progress, timed):
    """Fig. 10: the sweep over A/B (in quick mode the three evolution runs), and its section."""
    ph_dir = os.path.join(out_dir, "phase")
    os.makedirs(ph_dir, exist_ok=True)
    if plan["phase_ab"] is None:  # quick: the evolution runs are the cases
        rows = [_row_from_evolution(evo[k]) for k in ("fig7", "fig9", "fig8")]
        write_json(os.path.join(ph_dir, "results.json"),
                   {"settings": {"n_theta": 64, "n_r": 8, "imperfection": 0.01,
                                 "source": "the three evolution runs of Figs 7-9 (quick mode)"},
                    "cases": rows, "phase_boundaries": phase_boundaries(rows)})
        mesh10 = "64×8 (the three evolution runs)"
    else:
        timed("fig 10", run_sweep, [Case(a) for a in plan["phase_ab"]], settings, ph_dir,
              progress=progress)
        mesh10 = f"{settings.n_theta}×{settings.n_r}"
    phase_figure(os.path.join(ph_dir, "results.json"), os.path.join(ph_dir, "phase.png"))
    with open(os.path.join(ph_dir, "results.json")) as fh:
        tab = json.load(fh)
    bounds, res10 = tab["phase_boundaries"], tab["cases"]
    table = ", ".join(f"{r['ab']:g}: {r['phase']}" for r in res10)
    thick = [r for r in res10 if r["ab"] <= 0.65]
    thin = [r for r in res10 if r["ab"] >= 0.85]
    ok10 = (all(r["phase"] == "crease" for r in thick)
            and all(r["phase"] in ("detach", "detach-then-crease") for r in thin))
    return [("Fig. 10: phase diagram over A/B", "phase/phase.png",
             f"Mesh {mesh10}, imperfection 0.01 h. Phases: {table}. Boundaries: "
             + ("; ".join(f"{b['from']} → {b['to']} between {b['between'][0]:g} and "
                          f"{b['between'][1]:g}" for b in bounds) or "none")
             + f". The paper: thick tubes crease only, thin ones detach, a transition band "
             f"creases then detaches: {_verdict(ok10)}.")]


def _gap_section(out_dir, plan, settings, progress, timed):
    """Fig. 12: the sweep over δ/h, and its section."""
    gap_dir = os.path.join(out_dir, "gap")
    res12 = timed("fig 12", run_sweep, [Case(0.6, d) for d in plan["gap_values"]], settings,
                  gap_dir, progress=progress)
    gap_figure(os.path.join(gap_dir, "results.json"), os.path.join(gap_dir, "gap.png"))
    sc = [r["events_scaled"]["crease"] for r in res12 if r["events_scaled"]["crease"]]
    spread = (max(sc) / min(sc) - 1) if len(sc) > 1 else float("nan")
    phases12 = ", ".join(f"δ/h = {r['case']['gap']:g}: {r['phase']}" for r in res12)
    return [("Fig. 12: critical g against the gap (A/B = 0.6)", "gap/gap.png",
             f"{phases12}. Crease g/g₀ (g₀ = 1 + δ/B, contact) = "
             + ", ".join(f"{v:.4f}" for v in sc)
             + f": spread {spread:.2%}. The quasi-static problem after contact is the "
             "zero-gap one magnified by g₀, so the model predicts the same morphology at "
             "every gap; the paper reports crease only → crease then detach → crease only "
             f"as δ/h grows: **disagrees** (docs/guide/sweeps.md, 'The gap question', says which "
             "effects, absent here, could produce the paper's trend).")]


def _row_from_evolution(r):
    """A results-table row (:data:`jaxgrow.sweep.RESULT_COLUMNS`) from an evolution run."""
    ev, g0 = r["events"], r["g_contact"]
    return {"key": f"ab{r['ab']:.4f}_gap{r['gap']:.4f}", "ab": r["ab"], "gap": r["gap"],
            "phase": r["phase"], "complete": r["status"] == "converged",
            "g_crease": ev["crease"], "g_detach": ev["detach"],
            "g_crease_contact": ev["crease_contact"], "g_lumen_closed": ev["lumen_closed"],
            "g_contact": g0, "g_crease_scaled": None if ev["crease"] is None else ev["crease"] / g0,
            "g_detach_scaled": None if ev["detach"] is None else ev["detach"] / g0,
            "g_crease_theory": r["g_crease_theory"], "g_end": r["g_end"], "status": r["status"],
            "message": r["message"]}


def _write_reports(out_dir, sections, quick, total):
    head = ("# jaxgrow: the paper's figures from real solves\n\n"
            f"Mode: {'quick (coarse meshes, few cases)' if quick else 'full'}; "
            f"wall time {total:.0f} s. Numbers and provenance: `paper.json`; each folder "
            "also holds the JSON of its figures.\n\n")
    md = [head]
    body = [f"<h1>jaxgrow: the paper's figures from real solves</h1><p>Mode: "
            f"{'quick' if quick else 'full'}; wall time {total:.0f} s.</p>"]
    for title, fig, text in sections:
        md.append(f"## {title}\n\n![{title}]({fig})\n\n{text}\n\n")
        body.append(f"<h2>{html.escape(title)}</h2><figure><img src=\"{html.escape(fig)}\" "
                    f"alt=\"{html.escape(title)}\" style=\"max-width:100%\"><figcaption>"
                    f"{html.escape(text).replace('**', '')}</figcaption></figure>")
    with atomic_write(os.path.join(out_dir, "report.md")) as fh:
        fh.write("".join(md))
    with atomic_write(os.path.join(out_dir, "report.html")) as fh:
        fh.write("<!doctype html><html><head><meta charset=\"utf-8\"><title>jaxgrow paper"
                 "</title></head><body>" + "".join(body) + "</body></html>\n")
