"""``jaxgrow phase`` over the material parameters at one A/B (:mod:`jaxgrow.parameter_phase`):
the inner layer's thickness and modulus ratio, or the confinement's stiffness."""

from __future__ import annotations

import math
import os
import sys

from .common import UsageError, check_kappa, check_mesh, number, progress_printer
from .outputs import prepare_out

__all__ = ["add_parameter_options", "is_parameter_diagram", "run_parameter_command"]

RESULT_FILES = ("results.json", "results.csv", "phase.png")
#: the sweep options a parameter diagram does not take (each case is one forward run)
NOT_HERE = (("seeds", "--seeds"), ("amplitudes", "--amplitudes"), ("batch_size", "--batch-size"),
            ("workers", "--workers"), ("scheduler", "--scheduler"), ("energy", "--energy"))


def add_parameter_options(p):
    """The options of a diagram over the inner layer or the confinement."""
    g = p.add_argument_group("over the material parameters (one --ab; jaxgrow.parameter_phase)")
    g.add_argument("--inner-layer", metavar="T,...", help="inner layer thickness fractions "
                   "T = (C − A)/(B − A), each in (0, 1) (start:stop:count or a,b,c); with "
                   "--mu-ratio: one case per (T, M)")
    g.add_argument("--mu-ratio", metavar="M,...", help="modulus ratios μ_inner/μ_outer, each "
                   "> 0 (a,b,c, or start:stop:count)")
    g.add_argument("--grow", choices=("both", "inner"), default=None,
                   help="which layers grow with g (default both)")
    g.add_argument("--confinement", choices=("rigid", "elastic", "bonded"), default="rigid",
                   help="rigid wall (default), or an elastic annulus around the tube in "
                   "frictionless contact (elastic) or bonded to it")
    g.add_argument("--mu-confinement", metavar="M,...", help="the confinement's μ_c/μ, each "
                   "> 0: one case per value")
    g.add_argument("--confinement-outer", type=number(), default=4.0, metavar="D",
                   help="the confinement's outer radius D/B > 1 (default 4)")
    g.add_argument("--past-event", type=number(), default=0.05,
                   help="how far in g each run goes on past its first event, > 0 (default 0.05)")
    g.add_argument("--levels", type=number(int), default=1, choices=(1, 2),
                   help="2: each case also on the mesh refined by two both ways, and whether "
                   "the two agree on the first event (default 1)")


def is_parameter_diagram(args) -> bool:
    return any(getattr(args, k) is not None for k in ("inner_layer", "mu_ratio", "mu_confinement",
                                                       "grow")) or args.confinement != "rigid"


def _values(text, name, lo, hi, hi_open=True):
    from .sweeps import sweep_values

    return sweep_values(text, name, lo, hi, lo_open=True, hi_open=hi_open)


def _cases(args, ab):
    from ..parameter_phase import ParameterCase

    if (args.inner_layer is None) != (args.mu_ratio is None):
        raise UsageError("a diagram over the inner layer needs --inner-layer and --mu-ratio "
                         "(give one value of the other to vary one)")
    if args.grow is not None and args.inner_layer is None:
        raise UsageError("--grow describes an inner layer: give --inner-layer and --mu-ratio too")
    if (args.mu_confinement is None) != (args.confinement == "rigid"):
        raise UsageError("--mu-confinement describes an elastic confinement: give it with "
                         "--confinement elastic or bonded, and those with it")
    ts = [None] if args.inner_layer is None else _values(args.inner_layer, "--inner-layer", 0.0, 1.0)
    ms = [None] if args.mu_ratio is None else _values(args.mu_ratio, "--mu-ratio", 0.0, math.inf)
    cs = [None] if args.mu_confinement is None else \
        _values(args.mu_confinement, "--mu-confinement", 0.0, math.inf)
    if len(ts) * len(ms) > 1 and len(cs) > 1:
        raise UsageError("one diagram at a time: vary the inner layer (--inner-layer, "
                         "--mu-ratio) or the confinement (--mu-confinement), not both")
    if len(ts) * len(ms) * len(cs) < 2:
        raise UsageError("a diagram needs two cases at least; for one case use jaxgrow grow")
    return [ParameterCase(t, m, c) for t in ts for m in ms for c in cs]


def _settings(args, ab):
    from ..parameter_phase import ParameterSettings

    for attr, name in NOT_HERE:
        if getattr(args, attr) not in (None, False):
            raise UsageError(f"{name} belongs to a sweep over A/B; a diagram over the material "
                             "parameters runs each case once")
    if args.method != "auto":
        raise UsageError("--method belongs to a sweep over A/B; a diagram over the material "
                         "parameters runs its cases one after another")
    if args.n_theta is not None or args.n_r is not None:
        if args.n_theta is None or args.n_r is None:
            raise UsageError("give --n-theta and --n-r together (or neither: each case's mesh "
                             "is chosen from the modes it must carry)")
        check_mesh(args.n_theta, args.n_r)
    check_kappa(args.kappa)
    imp = 0.01 if args.imperfection is None else args.imperfection
    if not 0.0 <= imp < 0.2:
        raise UsageError(f"--imperfection must lie in [0, 0.2); got {imp}")
    if imp == 0 and (args.mode is not None or args.seed is not None):
        raise UsageError("--mode and --seed shape the imperfection: give --imperfection > 0 too")
    if args.mode is not None and not 0 <= args.mode <= (args.n_theta or 4096) // 2:
        raise UsageError(f"--mode must lie in [0, n_theta/2]; got {args.mode}")
    if args.mode is not None and args.seed is not None:
        raise UsageError("--seed draws a random imperfection, --mode sets a single mode: give one")
    if not 0.0 < args.dg <= 0.1:
        raise UsageError(f"--dg must lie in (0, 0.1]; got {args.dg}")
    if not 0.5 < args.g_max_fraction < 1.0:
        raise UsageError(f"--g-max-fraction must lie in (0.5, 1); got {args.g_max_fraction}")
    if not (math.isfinite(args.past_event) and args.past_event > 0):
        raise UsageError(f"--past-event must be > 0; got {args.past_event}")
    if args.confinement == "bonded" and args.gap > 0:
        raise UsageError("a bonded confinement has no gap: give --gap 0")
    rc = 1.0 + args.gap * (1.0 - ab)
    if args.confinement != "rigid" and not args.confinement_outer > rc:
        raise UsageError(f"--confinement-outer (D/B) must exceed the confinement's inner "
                         f"radius {rc:g}; got {args.confinement_outer}")
    if args.verbose and args.quiet:
        raise UsageError("--verbose adds progress lines that --quiet turns off: give one")
    return ParameterSettings(
        ab=ab, gap=args.gap, grow=args.grow or "both", confinement=args.confinement,
        outer=args.confinement_outer, n_theta=args.n_theta, n_r=args.n_r,
        grading=args.grading, kappa=args.kappa, volumetric=args.volumetric, imperfection=imp,
        mode=args.mode, seed=0 if args.seed is None else args.seed, dg=args.dg,
        g_max_fraction=args.g_max_fraction, past_event=args.past_event, levels=args.levels)


def run_parameter_command(args, abs_) -> int:
    """Check, run, print the table; 1 where a case did not finish."""
    from ..parameter_phase import run_parameter_diagram
    from ..sweep_files import settings_conflicts

    if len(abs_) != 1:
        raise UsageError("a diagram over the inner layer or the confinement is at one A/B: "
                         f"give one --ab value; got {len(abs_)}")
    if not 1.0 <= args.grading <= 4.0:
        raise UsageError(f"--grading must lie in [1, 4]; got {args.grading}")
    cases = _cases(args, abs_[0])
    settings = _settings(args, abs_[0])
    if os.path.isdir(args.out) and not args.overwrite:
        conflicts = settings_conflicts(args.out, settings)
        if conflicts:
            raise UsageError(f"--out {args.out!r} holds a diagram with other settings "
                             f"({'; '.join(conflicts)}); rerun with those settings to resume "
                             "it, give --overwrite to replace it, or use another folder")
    prepare_out(args.out, overwrite=args.overwrite, results=RESULT_FILES, resumable=True,
                stale=("cases/*.json",))
    progress = progress_printer(args.quiet)
    if progress:
        progress(f"jaxgrow phase: {len(cases)} cases at A/B = {settings.ab:g} "
                 f"({settings.confinement} confinement); results in {args.out}")
    rows = run_parameter_diagram(settings, cases, args.out, progress=progress,
                                 case_progress=progress if args.verbose else None, argv=sys.argv)
    f = lambda v: "-" if v is None else f"{v:.4f}"  # noqa: E731
    print(f"{'T':>6} {'M':>8} {'μc/μ':>9} {'mesh':>8} {'phase':>24} {'wrinkle':>8} {'crease':>8} "
          f"{'detach':>8} {'1D g_w':>8} {'1D n':>5} folds, mode (1D flat minimum)")
    g = lambda v: "-" if v is None else f"{v:g}"  # noqa: E731
    for r in rows:
        c, ev, top, lin = r["case"], r["events"], r["levels"][-1], r["linear"]
        flat = f"{min(lin['flat_minimum'])}–{max(lin['flat_minimum'])}" if lin["flat_minimum"] \
            else "-"
        print(f"{g(c['thickness']):>6} {g(c['mu_ratio']):>8} {g(c['mu_confinement']):>9} "
              f"{top['n_theta']}×{top['n_r']:<4} {r['phase'] or 'unresolved':>24} "
              f"{f(ev['wrinkle']):>8} {f(ev['crease']):>8} {f(ev['detach']):>8} "
              f"{f(lin['g_w_1d']):>8} {g(lin['mode_1d']):>5} {g(r['folds'])}, {g(r['fold_mode'])} ({flat})")
    print(f"wrote {args.out}/results.json, results.csv, phase.png, cases/*.json")
    bad = [r for r in rows if r["status"] != "complete"]
    if bad:
        print(f"jaxgrow phase: {len(bad)} of {len(rows)} cases did not finish (events seen up "
              "to their last state only): " + "; ".join(
                  f"{r['key']}: {r['levels'][-1]['message']}" for r in bad), file=sys.stderr)
        return 1
    return 0
