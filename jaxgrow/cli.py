"""The ``jaxgrow`` command line (also ``python -m jaxgrow``).

This is an entry point, so it is the one place that configures JAX: float64 on.
Bad input gives a one-line error naming the argument and its allowed range, exit code 2,
and nothing is written.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

__all__ = ["main", "build_parser"]

#: Coarsest mesh the CLI accepts: below it the base-state error exceeds a few per cent.
CLI_MIN_N_THETA, CLI_MAX_N_THETA = 32, 4096
CLI_MIN_N_R, CLI_MAX_N_R = 4, 256
KAPPA_RANGE = (10.0, 1e7)


class UsageError(Exception):
    """Bad command-line input (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage block
        self.exit(2, f"{self.prog}: error: {message}\n")


def _number(kind=float):
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a {'number' if kind is float else 'whole number'}: {text!r}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number; got {text!r}")
        return value

    parse.__name__ = kind.__name__
    return parse


def _out_quick_quiet(parser, out_help, quick_help):
    parser.add_argument("--out", required=True, help=out_help)
    parser.add_argument("--quick", action="store_true", help=quick_help)
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="jaxgrow", description="Growth of a neo-Hookean tube in a rigid circular "
                "confinement: closed forms and finite-element solves (lengths in units of the "
                "outer radius B, stresses in units of the shear modulus μ).")
    from . import __version__

    p.add_argument("--version", action="version", version=f"jaxgrow {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    t = sub.add_parser("theory", help="closed-form base state and critical growth ratios")
    t.add_argument("--ab", type=_number(), required=True, help="A/B, inner/outer radius, in (0, 1)")
    t.add_argument("--gap", type=_number(), default=0.0, help="initial gap δ/h ≥ 0 (default 0)")
    t.add_argument("--g", type=_number(), help="growth ratio at which to evaluate the base state")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.set_defaults(func=_cmd_theory)

    g = sub.add_parser("grow", help="finite-element growth path, writes summary.json and final.vtu")
    g.add_argument("--ab", type=_number(), required=True, help="A/B in (0, 1)")
    g.add_argument("--gap", type=_number(), default=0.0, help="initial gap δ/h ≥ 0 (default 0)")
    g.add_argument("--g-max", type=_number(), required=True, help="final growth ratio, in (1, g_close)")
    g.add_argument("--steps", type=_number(int), help="growth steps from g=1 (default: increments of 0.01)")
    g.add_argument("--n-theta", type=_number(int), default=128, help="cells around (default 128)")
    g.add_argument("--n-r", type=_number(int), default=16, help="cells through the wall (default 16)")
    g.add_argument("--grading", type=_number(), default=1.5, help="radial grading toward the inner surface, in [1, 4] (default 1.5)")
    g.add_argument("--pattern", choices=("alternating", "crossed", "one-way"), default="alternating",
                   help="triangulation of each quad (default alternating)")
    g.add_argument("--kappa", type=_number(), default=3e4, help="κ/μ, bulk-like modulus (default 3e4)")
    g.add_argument("--imperfection", type=_number(), default=0.0,
                   help="radial perturbation of the inner surface, amplitude relative to h, in [0, 0.2) (default 0)")
    g.add_argument("--mode", type=_number(int), help="single Fourier mode of the imperfection (default: random per node)")
    g.add_argument("--seed", type=_number(int), default=0, help="seed of the random imperfection (default 0)")
    g.add_argument("--self-contact", action="store_true",
                   help="IPC self-contact of the boundary (creases, folds); adds events and phase to the summary")
    g.add_argument("--snapshots", help="comma-separated g values at which to write a VTU and a PNG "
                   "(plus snapshots.pvd for ParaView)")
    g.add_argument("--arclength", action="store_true",
                   help="pseudo-arc-length continuation instead of steps in g: follows folds "
                   "(g may decrease) and records the arc length and the folds found")
    g.add_argument("--ds", type=_number(), default=0.01,
                   help="initial arc-length step with --arclength (default 0.01; grows up to 5×)")
    g.add_argument("--stability", type=_number(int), default=0,
                   help="with --arclength: record the K smallest-|λ| Hessian eigenvalues per point "
                   "and classify folds/bifurcations (default 0: off)")
    g.add_argument("--linear-solver", choices=("klu", "pardiso"), default="klu",
                   help="sparse direct solver: klu (default) or pardiso (Intel MKL's symmetric "
                   "LDLᵀ, faster on large meshes; needs the pardiso extra)")
    g.add_argument("--out", required=True, help="output folder (created)")
    g.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    g.set_defaults(func=_cmd_grow)

    f = sub.add_parser("figures", help="reproduce the paper's figures")
    f.add_argument("which", choices=("base", "evolution"), help="base: Figs 2, 3, 4 and 6 "
                   "(axisymmetric state); evolution: Figs 7, 8, 9 (self-contact runs at "
                   "A/B = 0.6, 0.9, 0.75, every accepted state checked)")
    _out_quick_quiet(f, "output folder (created)", "coarser meshes (for a smoke test)")
    f.add_argument("--jobs", type=_number(int), default=None,
                   help="evolution: 1 runs the three runs one after another; 2 runs the "
                   "longest (Fig 8, the thin tube's snap) in a second process (default: 2 when "
                   "the machine has at least 2 cores)")
    f.set_defaults(func=_cmd_figures)

    pp = sub.add_parser("paper", help="every figure of the paper (Figs 2-4, 6-10, 12, 13) from "
                        "real solves, with report.md/report.html comparing each to the closed "
                        "form or the paper's claim")
    _out_quick_quiet(pp, "output folder (created; sweeps resume)",
                     "coarse meshes and few cases (minutes)")
    pp.add_argument("--jobs", type=_number(int), default=None,
                    help="1: everything in one process; 2: the longest evolution (Fig 8) in a "
                    "second process (default: 2 when the machine has at least 2 cores)")
    pp.set_defaults(func=_cmd_paper)

    c = sub.add_parser("check", help="geometric validity of a VTU state: no inverted triangle, "
                       "no crossing boundary segments, no node at or outside the wall")
    c.add_argument("file", metavar="FILE.vtu", help="VTU with reference points and point field 'displacement'")
    c.add_argument("--wall-radius", type=_number(), help="wall radius Rc/B > 0 (default: the VTU's "
                   "field data 'wall_radius'; without either the wall is not checked)")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(func=_cmd_check)

    s = sub.add_parser("stability", help="linear wrinkling onset of the axisymmetric branch with "
                       "the outer surface held on the wall: FE eigenvalues and the 1D ODE side by side")
    s.add_argument("--ab", type=_number(), required=True, help="A/B in (0, 1)")
    s.add_argument("--gap", type=_number(), default=0.0, help="initial gap δ/h ≥ 0 (default 0)")
    s.add_argument("--n-theta", type=_number(int), default=128, help="FE cells around (default 128)")
    s.add_argument("--n-r", type=_number(int), default=16, help="FE cells through the wall (default 16)")
    s.add_argument("--n-max", type=_number(int), default=60, help="largest ODE mode number scanned (default 60)")
    s.add_argument("--ode-only", action="store_true", help="skip the FE part (seconds instead of minutes)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    s.set_defaults(func=_cmd_stability)

    o = sub.add_parser("onset", help="energy-based onset of creasing or detachment: the new "
                       "branch continued back to its fold, and the Maxwell g where its energy "
                       "equals the wall-supported branch's")
    o.add_argument("--ab", type=_number(), required=True, help="A/B in (0, 1)")
    o.add_argument("--gap", type=_number(), default=0.0, help="initial gap δ/h ≥ 0 (default 0)")
    o.add_argument("--kind", choices=("crease", "detach"), required=True,
                   help="which branch: creased inner surface, or detached from the wall")
    o.add_argument("--g-max", type=_number(), default=None,
                   help="the forward run's last g; the event must happen below it (default: "
                   "0.97 × the closure g)")
    o.add_argument("--n-theta", type=_number(int), default=128, help="cells around (default 128)")
    o.add_argument("--n-r", type=_number(int), default=16, help="cells through the wall (default 16)")
    o.add_argument("--levels", type=_number(int), default=0,
                   help="refine toward the inner surface: 0 (default) is the n-theta × n-r mesh; "
                   "L in [1, 4] is a banded mesh (jaxgrow.mesh.banded_annulus_mesh) with n-theta "
                   "cells at the outer surface and n-theta·2^L at the inner, its layers set by "
                   "--band-layers (--n-r is then not used)")
    o.add_argument("--band-layers", type=_number(int), default=4,
                   help="with --levels: quad layers per refined band (default 4)")
    o.add_argument("--aspect", type=_number(), default=None,
                   help="with --levels: radial / angular size of the refined bands' cells, in "
                   "[0.25, 4] (default 1, square; < 1 makes the cells at the inner surface thin)")
    o.add_argument("--outer-aspect", type=_number(), default=None,
                   help="with --levels: the same for the outer band (default: --aspect)")
    o.add_argument("--past-event", type=_number(int), default=2,
                   help="states the forward run accepts after the event before the new branch "
                   "is followed down (default 2; more starts from a larger crease, which a fine "
                   "mesh may need: a small crease can relax away once the imperfection is removed)")
    o.add_argument("--imperfection", type=_number(), default=0.01,
                   help="random inner-surface imperfection amplitude / h (default 0.01, seed 0)")
    o.add_argument("--from", dest="start", default=None, metavar="FILE",
                   help="start the new branch from this state (the branch_start.npz that "
                   "--out writes, e.g. of a coarser mesh) instead of a forward run: it is carried "
                   "to this mesh and re-solved at its g (then g_observed is null)")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--out", default=None, help="also write onset.json (with the branch's energies), "
                   "onset.png (ΔE against g) and branch_start.npz (the new branch's first "
                   "state, for --from) to this folder")
    o.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    o.set_defaults(func=_cmd_onset)

    from . import inverse_cli, sweep_cli

    inverse_cli.add_parser(sub)
    sweep_cli.add_parser(sub)
    return p


# ---------------------------------------------------------------------- validation
def _check_geometry(args):
    if not 0.0 < args.ab < 1.0:
        raise UsageError(f"--ab must lie in the open interval (0, 1); got {args.ab}")
    if args.gap < 0.0:
        raise UsageError(f"--gap (δ/h) must be ≥ 0; got {args.gap}")


def _check_out(path):
    if os.path.exists(path) and not os.path.isdir(path):
        raise UsageError(f"--out must be a folder; {path!r} is a file")


def _validate_grow(args):
    from . import theory

    _check_geometry(args)
    g_close = float(theory.g_close(args.ab, args.gap))
    if not 1.0 < args.g_max < g_close:
        raise UsageError(f"--g-max must lie in (1, g_close={g_close:.5f}) for --ab {args.ab} "
                         f"--gap {args.gap}; got {args.g_max}")
    if args.steps is None:
        args.steps = max(1, math.ceil(round((args.g_max - 1.0) / 0.01, 9)))
    if not 1 <= args.steps <= 100000:
        raise UsageError(f"--steps must lie in [1, 100000]; got {args.steps}")
    if not CLI_MIN_N_THETA <= args.n_theta <= CLI_MAX_N_THETA:
        raise UsageError(f"--n-theta must lie in [{CLI_MIN_N_THETA}, {CLI_MAX_N_THETA}] (a coarser "
                         f"mesh does not resolve the tube); got {args.n_theta}")
    if not CLI_MIN_N_R <= args.n_r <= CLI_MAX_N_R:
        raise UsageError(f"--n-r must lie in [{CLI_MIN_N_R}, {CLI_MAX_N_R}] (a coarser mesh does "
                         f"not resolve the wall); got {args.n_r}")
    if args.pattern == "alternating" and args.n_theta % 2:
        raise UsageError(f"--n-theta must be even with --pattern alternating; got {args.n_theta}")
    if not 1.0 <= args.grading <= 4.0:
        raise UsageError(f"--grading must lie in [1, 4]; got {args.grading}")
    if not KAPPA_RANGE[0] <= args.kappa <= KAPPA_RANGE[1]:
        raise UsageError(f"--kappa (κ/μ) must lie in [{KAPPA_RANGE[0]:g}, {KAPPA_RANGE[1]:g}]; "
                         f"got {args.kappa}")
    if not 0.0 <= args.imperfection < 0.2:
        raise UsageError(f"--imperfection must lie in [0, 0.2) (relative to h); got {args.imperfection}")
    if args.mode is not None and not 0 <= args.mode <= args.n_theta // 2:
        raise UsageError(f"--mode must lie in [0, n_theta/2 = {args.n_theta // 2}]; got {args.mode}")
    args.snapshot_g = []
    if args.snapshots:
        try:
            args.snapshot_g = sorted(float(v) for v in args.snapshots.split(","))
        except ValueError:
            raise UsageError(f"--snapshots must be comma-separated numbers; got {args.snapshots!r}") from None
        bad = [v for v in args.snapshot_g if not (math.isfinite(v) and 1.0 <= v <= args.g_max)]
        if bad:
            raise UsageError(f"--snapshots values must lie in [1, --g-max={args.g_max}]; got {bad}")
    if args.arclength:
        if args.snapshot_g:
            raise UsageError("--snapshots does not work with --arclength yet (continuation does "
                             "not land on given g values)")
        if not (0.0 < args.ds <= 0.1):
            raise UsageError(f"--ds must lie in (0, 0.1]; got {args.ds}")
    if not 0 <= args.stability <= 32:
        raise UsageError(f"--stability must lie in [0, 32]; got {args.stability}")
    if args.stability and not args.arclength:
        raise UsageError("--stability needs --arclength")
    if args.linear_solver == "pardiso":
        from .solvers.pardiso import pardiso_available

        if not pardiso_available():
            raise UsageError("--linear-solver pardiso needs Intel MKL: pip install "
                             "'jaxgrow[pardiso]' (x86-64), or use --linear-solver klu")
    _check_out(args.out)


# ---------------------------------------------------------------------- commands
def _cmd_theory(args) -> int:
    from . import theory

    _check_geometry(args)
    out = {
        "ab": args.ab,
        "gap": args.gap,
        "g_contact": float(theory.g_contact(args.ab, args.gap)),
        "g_crease": float(theory.g_crease(args.ab, args.gap)),
        "g_close": float(theory.g_close(args.ab, args.gap)),
    }
    if args.g is not None:
        if not 0.0 < args.g < out["g_close"]:
            raise UsageError(f"--g must lie in (0, g_close={out['g_close']:.5f}); got {args.g}")
        out.update(
            g=args.g,
            inner_radius=float(theory.inner_radius(args.g, args.ab, args.gap)),
            stretch_ratio_inner=float(theory.stretch_ratio_inner(args.g, args.ab, args.gap)),
            sigma_tt_inner=float(theory.sigma_tt_inner(args.g, args.ab, args.gap)),
            sigma_rr_outer=float(theory.sigma_rr_outer(args.g, args.ab, args.gap)),
        )
    if args.json:
        print(json.dumps(out))
    else:
        units = {"inner_radius": "B", "sigma_tt_inner": "μ", "sigma_rr_outer": "μ"}
        for k, v in out.items():
            print(f"{k:>20s} = {v:.6g} {units.get(k, '')}".rstrip())
    return 0


def _progress(quiet):
    if quiet:
        return None
    return lambda line: print(line, file=sys.stderr, flush=True)


def _cmd_grow(args) -> int:
    _validate_grow(args)
    from . import theory
    from .io import provenance, write_json, write_vtu
    from .mesh import annulus_mesh
    from .model import ConfinedTube

    mesh = annulus_mesh(args.ab, args.n_theta, args.n_r, pattern=args.pattern, grading=args.grading)
    if args.imperfection > 0:
        mesh = mesh.with_imperfection(args.imperfection, mode=args.mode, seed=args.seed)
    if args.self_contact:
        from .contact_tube import ContactTube

        tube = ContactTube(mesh, gap=args.gap, kappa=args.kappa, linear_solver=args.linear_solver)
    else:
        tube = ConfinedTube(mesh, gap=args.gap, kappa=args.kappa, linear_solver=args.linear_solver)
    dg = (args.g_max - 1.0) / args.steps
    progress = _progress(args.quiet)
    if args.self_contact:
        tube.relax_progress = progress  # snaps can take minutes: say what is happening
    if progress:
        progress(f"jaxgrow grow: A/B={args.ab} δ/h={args.gap} g 1 → {args.g_max} in {args.steps} "
                 f"steps, {mesh.n_dofs} dofs (first step includes compilation)")
    if args.arclength:
        path = tube.follow(args.g_max, ds=args.ds, ds_min=1e-7, ds_max=5 * args.ds,
                           stability=args.stability, progress=progress)
    else:
        path = tube.grow(args.g_max, dg=dg, progress=progress, g_stops=args.snapshot_g)
    os.makedirs(args.out, exist_ok=True)
    snapshot_files = _write_snapshots(args, tube, path) if args.snapshot_g else []
    g_last = path.g[-1] if path.g else 1.0
    y_last = path.u[-1] if path.u else tube.initial_displacement()
    growth = tube.growth(g_last)
    fields = tube.element_fields(y_last, growth=growth)
    write_vtu(os.path.join(args.out, "final.vtu"), mesh, y_last,
              {**{k: fields[k] for k in ("J", "Je", "von_mises", "sigma_tt", "sigma_rr", "sigma_rt",
                                         "sigma_zz")}, "layer": mesh.element_layer},
              field_data={"wall_radius": float(tube.params.wall_radius), "g": float(g_last)})
    p = tube.params
    summary = path.as_dict()
    if args.self_contact:
        events, phase = tube.events(path)
        summary.update(events=events, phase=phase)
    summary.update(
        imperfection={"amplitude": args.imperfection, "mode": args.mode, "seed": args.seed},
        self_contact=bool(args.self_contact),
        snapshots=snapshot_files,
    )
    summary.update(
        theory={k: float(getattr(theory, k)(args.ab, args.gap)) for k in ("g_contact", "g_crease", "g_close")},
        parameters={
            "ab": args.ab, "gap": args.gap, "g_max": args.g_max, "steps": args.steps, "dg": dg,
            "arclength": bool(args.arclength), "ds": args.ds if args.arclength else None,
            "stability": args.stability,
            "mesh": {"n_theta": mesh.n_theta, "n_r": mesh.n_r, "pattern": mesh.pattern,
                     "grading": mesh.grading, "n_nodes": mesh.n_nodes, "n_elements": mesh.n_elements,
                     "n_dofs": mesh.n_dofs},
            "kappa_over_mu": args.kappa, "mu": 1.0, "wall_radius": float(p.wall_radius),
            "barrier_dhat": float(p.dhat), "barrier_stiffness": float(p.wall_stiffness),
            "newton_rtol": tube.options.rtol, "linear_solver": tube.linear_solver,
        },
        definitions={
            "units": "lengths in units of B, stresses in units of μ",
            "g": "accepted growth ratios, g = 1 first",
            "inner_radius": "mean |x| of the inner-surface nodes",
            "outer_radius": "mean |x| of the outer-surface nodes",
            "inner_radius_theory": "closed form a(g) of MODEL.md (incompressible)",
            "min_J": "smallest det F over elements (validity: > 0)",
            "min_Je/max_Je": "extreme elastic volume ratios det Fe",
            "min_wall_gap": "smallest Rc - |x| over outer nodes (validity: > 0)",
            "residual": "‖∇E‖₂ / (μ sqrt(|Ω₀|)) at convergence",
            "backtracks": "line-search halvings in the step's Newton solve",
            "cutbacks": "failed steps retried with half the increment",
            "events": "g of first occurrence (null: none). crease: the lumen-side angle between the "
                      "two inner-surface edges at some inner node is below 90° (the surface has "
                      "folded); crease_contact: an inner-surface node within the contact barrier "
                      "distance of a non-adjacent inner-surface edge; detach: an outer node farther "
                      "than 0.01·g0·h from the wall after the tube has been on it (g0 = 1 + δ/B, "
                      "the growth at contact); lumen_closed: lumen area below 1% of π(g0·A)²",
            "arclength": "with --arclength: arc length s at each point, ds² = |Δu|²/N + Δg² "
                         "(N nodes)",
            "tangent_g": "with --arclength: dg/ds at each point (negative: g decreasing)",
            "step_jump": "with --arclength: metric distance from the previous point (≤ 3 ds)",
            "folds": "with --arclength: limit points of g (kind max/min, located by bisection to "
                     "|dg/ds| ≤ 1e-10) and, with --stability, bifurcations (a change in the "
                     "number of negative eigenvalues with no fold; g interpolated in s) with the "
                     "dominant circumferential mode number",
            "lowest_eigenvalues": "with --stability K: the K smallest-|λ| eigenvalues of the "
                                  "Hessian (units μ), rigid rotation excluded",
            "n_negative": "with --stability: how many of those are negative",
            "phase": "crease, crease-then-detach, detach, detach-then-crease or none (order of events)",
        },
        provenance=provenance(),
    )
    write_json(os.path.join(args.out, "summary.json"), summary)
    if path.status != "converged":
        print(f"jaxgrow grow: failed: {path.message} (summary written to {args.out})", file=sys.stderr)
        return 1
    if progress:
        progress(f"jaxgrow grow: done in {path.wall_time_s:.1f} s; wrote {args.out}/summary.json, final.vtu")
    return 0


def _write_snapshots(args, tube, path) -> list:
    """VTU + PNG per requested g, and snapshots.pvd listing the VTUs (ParaView time series)."""
    import numpy as np

    from .io import atomic_write, write_vtu
    from .plotting import new_figure, plot_mesh, save

    files, rows = [], []
    g_all = np.asarray(path.g)
    for gs in args.snapshot_g:
        if not len(g_all) or np.min(np.abs(g_all - gs)) > 1e-9:
            continue  # the path stopped before gs (it failed): nothing to write
        k = int(np.argmin(np.abs(g_all - gs)))
        u, growth = path.u[k], tube.growth(gs)
        f = tube.element_fields(u, growth=growth)
        name = f"snapshot_g{gs:.4f}"
        write_vtu(os.path.join(args.out, name + ".vtu"), tube.mesh, u,
                  {k2: f[k2] for k2 in ("J", "Je", "von_mises", "sigma_tt", "sigma_rr")},
                  field_data={"wall_radius": float(tube.params.wall_radius), "g": float(gs)})
        fig, ax = new_figure(4.6, 4.2)
        plot_mesh(ax, tube.mesh.nodes, tube.mesh.triangles, u, f["von_mises"],
                  wall_radius=float(tube.params.wall_radius), cmap="viridis", label="von Mises / μ")
        ax.set_title(f"A/B = {args.ab}, δ/h = {args.gap}, g = {gs:.4f}")
        save(fig, os.path.join(args.out, name + ".png"))
        files += [name + ".vtu", name + ".png"]
        rows.append(f'    <DataSet timestep="{gs:.6f}" group="" part="0" file="{name}.vtu"/>')
    if rows:
        with atomic_write(os.path.join(args.out, "snapshots.pvd"), "w") as fh:
            fh.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                     + "\n".join(rows) + "\n  </Collection>\n</VTKFile>\n")
        files.append("snapshots.pvd")
    return files


def _cmd_figures(args) -> int:
    jobs = args.jobs if args.jobs is not None else (2 if (os.cpu_count() or 1) >= 2 else 1)
    if jobs not in (1, 2):
        raise UsageError(f"--jobs must be 1 or 2; got {jobs}")
    _check_out(args.out)
    from .figures import base_figures, evolution_figures

    if args.which == "base":
        files = base_figures(args.out, quick=args.quick, progress=_progress(args.quiet))
    else:
        files = evolution_figures(args.out, quick=args.quick, progress=_progress(args.quiet),
                                  jobs=jobs)
    for f in files:
        print(f)
    return 0


def _cmd_paper(args) -> int:
    jobs = args.jobs if args.jobs is not None else (2 if (os.cpu_count() or 1) >= 2 else 1)
    if jobs not in (1, 2):
        raise UsageError(f"--jobs must be 1 or 2; got {jobs}")
    _check_out(args.out)
    from .paper import make_paper

    data = make_paper(args.out, quick=args.quick, progress=_progress(args.quiet), jobs=jobs)
    print(f"wrote {os.path.join(args.out, 'report.md')} and report.html "
          f"({data['wall_time_s']:.0f} s)")
    return 0


def _cmd_stability(args) -> int:
    _check_geometry(args)
    if args.n_theta < 16 or args.n_r < 2:
        raise UsageError(f"--n-theta must be ≥ 16 and --n-r ≥ 2; got {args.n_theta}, {args.n_r}")
    if args.n_max < 1:
        raise UsageError(f"--n-max must be ≥ 1; got {args.n_max}")
    from .io import _jsonable
    from .model import SolveFailed
    from .stability import stability_report
    from .wrinkling import wrinkling_onset

    if args.ode_only:
        g_ode, n_ode, table = wrinkling_onset(args.ab, args.gap, n_max=args.n_max)
        out = {"ab": args.ab, "gap": args.gap, "g_w": None, "mode": None, "g_w_ode": g_ode,
               "mode_ode": n_ode, "ode_g_by_mode": {str(k): v for k, v in table.items()}}
    else:
        try:
            out = stability_report(args.ab, args.gap, n_theta=args.n_theta, n_r=args.n_r,
                                   n_max=args.n_max, progress=_progress(args.quiet))
        except (RuntimeError, SolveFailed) as exc:  # a failed FE solve: say so, no traceback
            print(f"jaxgrow stability: the FE analysis failed: {exc} (try a finer mesh, or "
                  f"--ode-only)", file=sys.stderr)
            return 1
    if args.json:
        print(json.dumps(_jsonable(out), allow_nan=False))
    else:
        fe = "not computed" if out["g_w"] is None else f"{out['g_w']:.6f} (n = {out['mode']})"
        ode = "none before closure" if out["g_w_ode"] is None else \
            f"{out['g_w_ode']:.6f} (n = {out['mode_ode']})"
        print(f"A/B = {args.ab}, δ/h = {args.gap}: wrinkling onset g_w FE {fe}; ODE {ode}")
    return 0


def _cmd_onset(args) -> int:
    from . import theory

    _check_geometry(args)
    if not (CLI_MIN_N_THETA <= args.n_theta <= CLI_MAX_N_THETA and CLI_MIN_N_R <= args.n_r <= CLI_MAX_N_R):
        raise UsageError(f"--n-theta must lie in [{CLI_MIN_N_THETA}, {CLI_MAX_N_THETA}] and --n-r in "
                         f"[{CLI_MIN_N_R}, {CLI_MAX_N_R}]; got {args.n_theta}, {args.n_r}")
    if not 0.0 <= args.imperfection <= 0.2:
        raise UsageError(f"--imperfection must lie in [0, 0.2]; got {args.imperfection}")
    if not 1 <= args.past_event <= 50:
        raise UsageError(f"--past-event must lie in [1, 50]; got {args.past_event}")
    base_mesh = None
    if not args.levels and (args.aspect is not None or args.outer_aspect is not None):
        raise UsageError("--aspect and --outer-aspect shape a banded mesh: give --levels too")
    if args.levels:
        from .mesh import MAX_LEVELS, banded_annulus_mesh

        if not 1 <= args.levels <= MAX_LEVELS:
            raise UsageError(f"--levels must lie in [0, {MAX_LEVELS}]; got {args.levels}")
        if not 1 <= args.band_layers <= 16:
            raise UsageError(f"--band-layers must lie in [1, 16]; got {args.band_layers}")
        if args.n_theta % 2:
            raise UsageError(f"--n-theta must be even with --levels; got {args.n_theta}")
        try:
            base_mesh = banded_annulus_mesh(args.ab, args.n_theta, args.levels, args.band_layers,
                                            1.0 if args.aspect is None else args.aspect,
                                            args.outer_aspect)
        except ValueError as e:
            raise UsageError(f"--levels/--band-layers/--aspect: {e}") from None
    g_close = float(theory.g_close(args.ab, args.gap))
    g_max = 0.97 * g_close if args.g_max is None else args.g_max
    if not float(theory.g_contact(args.ab, args.gap)) < g_max < g_close:
        raise UsageError(f"--g-max must lie in (g_contact, g_close={g_close:.5f}) for --ab "
                         f"{args.ab} --gap {args.gap}; got {g_max}")
    start = None
    if args.start is not None:
        import numpy as np

        from .transfer import MeshState

        try:
            start = MeshState.load(args.start)
        except (OSError, ValueError) as e:
            raise UsageError(f"--from: cannot read a mesh state from {args.start!r} ({e})") from None
        r_in = float(np.mean(np.linalg.norm(start.nodes[start.inner_nodes], axis=1)))
        if abs(r_in - args.ab) > 1e-9:
            raise UsageError(f"--from: that state's mesh has A/B = {r_in:.6g}, not --ab {args.ab}")
    if args.out is not None:
        _check_out(args.out)
    from .io import _jsonable, provenance, write_json
    from .onset import energy_onset

    res = energy_onset(args.ab, args.kind, g_max, gap=args.gap, n_theta=args.n_theta,
                       n_r=args.n_r, imperfection=args.imperfection, base_mesh=base_mesh,
                       past_event=args.past_event, start=start,
                       progress=_progress(args.quiet))
    out = res.summary()
    out["imperfection"] = args.imperfection
    out["started_from"] = None if start is None else {
        "file": os.path.abspath(args.start), "g": start.g, "n_nodes": int(start.nodes.shape[0])}
    if args.out is not None:
        os.makedirs(args.out, exist_ok=True)
        full = dict(out, branch=res.branch, provenance=provenance())
        write_json(os.path.join(args.out, "onset.json"), full)
        if res.start_state is not None:
            res.start_state.save(os.path.join(args.out, "branch_start.npz"))
        from .plotting import onset_figure

        onset_figure(res, os.path.join(args.out, "onset.png"))
    if args.json:
        print(json.dumps(_jsonable(out), allow_nan=False))
    else:
        f = lambda v: "not found" if v is None else f"{v:.5f}"  # noqa: E731
        print(f"A/B = {args.ab}, δ/h = {args.gap}, {args.kind}: fold g {f(res.g_fold)}, Maxwell g "
              f"{f(res.g_maxwell)}, observed g {f(res.g_observed)}"
              + (f" ({res.message})" if res.message else ""))
    return 0 if res.status == "ok" else 1


def _cmd_check(args) -> int:
    from .check import check_vtu
    from .io import _jsonable

    if args.wall_radius is not None and not args.wall_radius > 0.0:
        raise UsageError(f"--wall-radius must be > 0; got {args.wall_radius}")
    try:
        result, source = check_vtu(args.file, args.wall_radius)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if source is None:
        print("jaxgrow check: notice: no --wall-radius and no field data 'wall_radius' in "
              f"{args.file!r}; the wall is not checked", file=sys.stderr)
    if args.json:
        print(json.dumps(_jsonable({"file": args.file, "wall_radius_source": source,
                                    **result.as_dict()}), allow_nan=False))
    else:
        print(result.message)
    return 0 if result.valid else 1


#: the compiled-program cache's size cap where the ``filelock`` package is installed (JAX then
#: evicts the least recently used entries past it; without it JAX cannot cap the folder)
XLA_CACHE_MAX_BYTES = 2 * 1024**3


def xla_cache_dir(environ=None) -> str | None:
    """Where the CLI keeps compiled XLA programs between runs, or None for no cache.

    ``JAXGROW_XLA_CACHE`` names the folder, or turns the cache off with ``off``/``0``/``none``;
    unset, it is ``$XDG_CACHE_HOME/jaxgrow/xla`` (``~/.cache/jaxgrow/xla``). When JAX's own
    ``JAX_COMPILATION_CACHE_DIR`` is set, that one is used as it is and this returns it.
    """
    env = os.environ if environ is None else environ
    if env.get("JAX_COMPILATION_CACHE_DIR"):
        return env["JAX_COMPILATION_CACHE_DIR"]
    choice = env.get("JAXGROW_XLA_CACHE", "").strip()
    if choice.lower() in ("off", "0", "none", "false", "no"):
        return None
    if choice:
        return os.path.expanduser(choice)
    base = env.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxgrow", "xla")


def _enable_xla_cache(jax, environ=None) -> str | None:
    """Compile each program once per machine, not once per run: a second ``jaxgrow grow
    --ab 0.6 --g-max 1.1`` takes ~8 s instead of ~16 s on 2 cores. The cache holds compiled
    executables keyed by the program, the compiler and its options, so results are the same
    with or without it. A folder that cannot be created means no cache (a notice, not an error).
    Entries are small (a few kB each; ~3 MB for a run's worth); delete the folder to clear it.
    Where ``JAX_COMPILATION_CACHE_DIR`` is set, JAX has configured its cache from its own
    environment variables (thresholds included) and nothing here changes that."""
    env = os.environ if environ is None else environ
    folder = xla_cache_dir(env)
    if folder is None or env.get("JAX_COMPILATION_CACHE_DIR"):
        return folder
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        print(f"jaxgrow: notice: no compilation cache ({folder}: {exc.strerror}); set "
              "JAXGROW_XLA_CACHE to a writable folder, or to off", file=sys.stderr)
        return None
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    try:
        import filelock  # noqa: F401, PLC0415  (JAX's size cap needs it; optional here)
    except ImportError:
        pass
    else:
        jax.config.update("jax_compilation_cache_max_size", XLA_CACHE_MAX_BYTES)
    return folder


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    _enable_xla_cache(jax)
    try:
        return args.func(args)
    except UsageError as exc:
        print(f"jaxgrow {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
