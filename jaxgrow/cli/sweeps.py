"""What ``jaxgrow phase`` and ``jaxgrow gap`` share: the options of a sweep of
:mod:`jaxgrow.sweep`, their checks, the dask client, the run with its results table and
figure. Resumable: rerun with the same ``--out``."""

from __future__ import annotations

import math
import os
import sys

from .common import (CLI_MAX_N_R, CLI_MAX_N_THETA, CLI_MIN_N_R, CLI_MIN_N_THETA, KAPPA_RANGE,
                     UsageError, check_out, number, progress_printer)

__all__ = ["add_sweep_options", "sweep_values", "run_sweep_command"]


def add_sweep_options(p):
    """The options every sweep takes (mesh, material, imperfection, steps, batches, output)."""
    p.add_argument("--n-theta", type=number(int), default=64,
                   help="cells around (default 64: sweeps use a coarser mesh than `grow`)")
    p.add_argument("--n-r", type=number(int), default=8, help="cells through the wall (default 8)")
    p.add_argument("--grading", type=number(), default=1.5, help="radial grading, in [1, 4] (default 1.5)")
    p.add_argument("--kappa", type=number(), default=3e4, help="κ/μ (default 3e4)")
    p.add_argument("--imperfection", type=number(), default=0.01,
                   help="inner-surface imperfection relative to h, in [0, 0.2) (default 0.01)")
    p.add_argument("--mode", type=number(int), help="single Fourier mode of the imperfection "
                   "(default: random per node)")
    p.add_argument("--seed", type=number(int), default=0, help="seed of the random imperfection")
    p.add_argument("--dg", type=number(), default=0.01,
                   help="growth step in g/g₀, g₀ = 1 + δ/B the growth ratio at contact (default 0.01)")
    p.add_argument("--g-max-fraction", type=number(), default=0.98,
                   help="each case runs to this fraction of its lumen-closure g (default 0.98)")
    p.add_argument("--method", choices=("auto", "vmap", "sequential"), default="auto",
                   help="how the smooth stage of a batch runs (default auto: vmap)")
    p.add_argument("--batch-size", type=number(int), default=0,
                   help="cases per batch (default: all, or an equal share per dask worker)")
    p.add_argument("--workers", type=number(int), default=0,
                   help="run the batches on an embedded dask LocalCluster with N worker "
                   "processes (needs the 'cluster' extra)")
    p.add_argument("--scheduler", help="address of a running dask scheduler (e.g. "
                   "tcp://host:8786) to run the batches on")
    p.add_argument("--out", required=True, help="output folder (created; rerun to resume)")
    p.add_argument("--verbose", action="store_true", help="also print every contact-stage step")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def _settings(args):
    from ..sweep import SweepSettings

    if not CLI_MIN_N_THETA <= args.n_theta <= CLI_MAX_N_THETA or args.n_theta % 2:
        raise UsageError(f"--n-theta must be even and lie in [{CLI_MIN_N_THETA}, "
                         f"{CLI_MAX_N_THETA}]; got {args.n_theta}")
    if not CLI_MIN_N_R <= args.n_r <= CLI_MAX_N_R:
        raise UsageError(f"--n-r must lie in [{CLI_MIN_N_R}, {CLI_MAX_N_R}]; got {args.n_r}")
    if not 1.0 <= args.grading <= 4.0:
        raise UsageError(f"--grading must lie in [1, 4]; got {args.grading}")
    if not KAPPA_RANGE[0] <= args.kappa <= KAPPA_RANGE[1]:
        raise UsageError(f"--kappa must lie in [{KAPPA_RANGE[0]:g}, {KAPPA_RANGE[1]:g}]; got {args.kappa}")
    if not 0.0 <= args.imperfection < 0.2:
        raise UsageError(f"--imperfection must lie in [0, 0.2); got {args.imperfection}")
    if args.mode is not None and not 0 <= args.mode <= args.n_theta // 2:
        raise UsageError(f"--mode must lie in [0, {args.n_theta // 2}]; got {args.mode}")
    if not 0.0 < args.dg <= 0.1:
        raise UsageError(f"--dg must lie in (0, 0.1]; got {args.dg}")
    if not 0.5 < args.g_max_fraction < 1.0:
        raise UsageError(f"--g-max-fraction must lie in (0.5, 1); got {args.g_max_fraction}")
    if args.batch_size < 0 or args.workers < 0:
        raise UsageError("--batch-size and --workers must be ≥ 0")
    if args.workers and args.scheduler:
        raise UsageError("give --workers or --scheduler, not both")
    check_out(args.out)
    return SweepSettings(n_theta=args.n_theta, n_r=args.n_r, grading=args.grading,
                         kappa=args.kappa, imperfection=args.imperfection, mode=args.mode,
                         seed=args.seed, dg=args.dg, g_max_fraction=args.g_max_fraction)


def sweep_values(text, name, lo, hi, lo_open, hi_open):
    """The values of a ``start:stop:count`` or ``a,b,c`` option, each checked to lie in the
    interval from lo to hi (open at an end where ``lo_open``/``hi_open``)."""
    from ..sweep import parse_range

    try:
        vals = parse_range(text, name)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    bad = [v for v in vals if not (math.isfinite(v) and (lo < v if lo_open else lo <= v)
                                   and (v < hi if hi_open else v <= hi))]
    if not vals or bad:
        raise UsageError(f"{name} values must lie in {'(' if lo_open else '['}{lo}, {hi}"
                         f"{')' if hi_open else ']'}; got {bad or text!r}")
    return vals


def _client(args):
    if not (args.workers or args.scheduler):
        return None, None
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise UsageError("--workers/--scheduler need dask: pip install 'jaxgrow[cluster]'") from None
    if args.scheduler:
        return Client(args.scheduler), None
    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    return Client(cluster), cluster


def run_sweep_command(args, cases, kind) -> int:
    """Run ``cases``, write the tables and ``{kind}.png``, print the table; 1 where a case
    did not finish."""
    from ..figures import gap_figure, phase_figure
    from ..sweep import run_sweep

    settings = _settings(args)
    progress = progress_printer(args.quiet)
    client, cluster = _client(args)
    if progress:
        where = (f"dask scheduler {args.scheduler}" if args.scheduler else
                 f"dask LocalCluster, {args.workers} workers" if args.workers else "this process")
        progress(f"jaxgrow {kind}: {len(cases)} cases on a {settings.n_theta}×{settings.n_r} mesh "
                 f"({where}); results in {args.out}")
    try:
        results = run_sweep(cases, settings, args.out, method=args.method,
                            batch_size=args.batch_size, client=client, progress=progress,
                            case_progress=progress if args.verbose else None, argv=sys.argv)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    fig = (phase_figure if kind == "phase" else gap_figure)(
        os.path.join(args.out, "results.json"), os.path.join(args.out, f"{kind}.png"))
    _print_table(results)
    print(f"wrote {args.out}/results.json, results.csv, {os.path.basename(fig)}, cases/*.json")
    bad = [r for r in results if not r["complete"]]
    if bad:
        print(f"jaxgrow {kind}: {len(bad)} of {len(results)} cases did not finish "
              f"(phase seen up to g_end only): " + "; ".join(f"{r['key']}: {r['message']}"
                                                            for r in bad), file=sys.stderr)
        return 1
    return 0


def _print_table(results):
    f = lambda v: "-" if v is None else f"{v:.4f}"  # noqa: E731
    print(f"{'A/B':>6} {'δ/h':>6} {'phase':>20} {'crease':>8} {'detach':>8} {'g_c Hong':>8} "
          f"{'crease/g0':>9} {'end g':>8}  status")
    for r in results:
        ev = r["events"]
        print(f"{r['case']['ab']:6.3f} {r['case']['gap']:6.3f} {r['phase']:>20} {f(ev['crease']):>8} "
              f"{f(ev['detach']):>8} {f(r['g_crease_theory']):>8} "
              f"{f(r['events_scaled']['crease']):>9} {f(r['g_end']):>8}  "
              f"{'complete' if r['complete'] else 'incomplete: ' + r['message']}")
