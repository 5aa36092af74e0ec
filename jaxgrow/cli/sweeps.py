"""What ``jaxgrow phase`` and ``jaxgrow gap`` share: the options of a sweep of
:mod:`jaxgrow.sweep`, their checks, the dask client, the run with its results table and
figure. Resumable: rerun with the same ``--out``."""

from __future__ import annotations

import dataclasses
import math
import os
import sys

from .common import (KAPPA_RANGE, XLA_CACHE_THRESHOLDS, UsageError, add_overwrite, add_volumetric, check_memory, check_mesh, number,
                     progress_printer)
from .outputs import prepare_out

__all__ = ["add_sweep_options", "sweep_values", "run_sweep_command", "members", "MAX_CASES",
           "MAX_AMPLITUDES"]

#: the most cases one sweep command runs (split a larger study into several folders)
MAX_CASES = 256
#: the most imperfection amplitudes of one ensemble
MAX_AMPLITUDES = 16
#: the files of a sweep's results folder
RESULT_FILES = ("results.json", "results.csv", "sweep.json", "ensemble.json")


def add_sweep_options(p):
    """The options every sweep takes (mesh, material, imperfection, steps, batches, output)."""
    p.add_argument("--n-theta", type=number(int), default=None,
                   help="cells around (default 64: sweeps use a coarser mesh than `grow`; a "
                   "diagram over the material parameters chooses each case's mesh from its "
                   "1D modes)")
    p.add_argument("--n-r", type=number(int), default=None,
                   help="cells through the wall (default 8, or chosen as --n-theta)")
    p.add_argument("--grading", type=number(), default=1.5, help="radial grading, in [1, 4] (default 1.5)")
    p.add_argument("--kappa", type=number(), default=3e4, help="κ/μ (default 3e4)")
    add_volumetric(p)
    p.add_argument("--imperfection", type=number(), default=None,
                   help="inner-surface imperfection relative to h, in [0, 0.2) (default 0.01)")
    p.add_argument("--mode", type=number(int), help="single Fourier mode of the imperfection "
                   "(default: random per node)")
    p.add_argument("--seed", type=number(int), help="seed of the random imperfection (default 0)")
    p.add_argument("--seeds", type=number(int), help="an ensemble: run the sweep once per seed "
                   "0 … N−1 (N in [2, 64]), each in --out/seedK, and write ensemble.json/.csv "
                   "(per case the fraction of members in each phase and the spread of the "
                   "events) and ensemble.png")
    p.add_argument("--amplitudes", default=None, metavar="A,B,...",
                   help="an ensemble over imperfection amplitudes (relative to h, each in (0, "
                   "0.2), at most 16): one member per amplitude and seed (with --seeds N, "
                   "N seeds each; else seed 0), each in --out/ampA/seedK; instead of "
                   "--imperfection")
    p.add_argument("--refine", type=number(int), default=0,
                   help="rounds of bisection, 0 … 6 (default 0): each round adds the midpoint "
                   "of every interval where the phase (an ensemble's majority phase) changes "
                   "between neighbouring swept values, and runs it")
    p.add_argument("--dg", type=number(), default=0.01,
                   help="growth step in g/g₀, g₀ = 1 + δ/B the growth ratio at contact (default 0.01)")
    p.add_argument("--g-max-fraction", type=number(), default=0.98,
                   help="each case runs to this fraction of its lumen-closure g (default 0.98)")
    p.add_argument("--method", choices=("auto", "vmap", "sequential"), default="auto",
                   help="how the smooth stage of a batch runs (default auto: vmap)")
    p.add_argument("--batch-size", type=number(int),
                   help="cases per batch, ≥ 1 (default: all, or an equal share per dask worker)")
    p.add_argument("--workers", type=number(int),
                   help="run the batches on an embedded dask LocalCluster with N worker "
                   "processes (needs the 'cluster' extra)")
    p.add_argument("--scheduler", help="address of a running dask scheduler (e.g. "
                   "tcp://host:8786) to run the batches on")
    p.add_argument("--out", required=True, help="output folder (created; rerun with the same "
                   "settings to resume)")
    add_overwrite(p)
    p.add_argument("--verbose", action="store_true", help="also print every contact-stage step")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def _settings(args):
    """The SweepSettings of the options, every option checked."""
    from ..sweep import SweepSettings

    args.n_theta = 64 if args.n_theta is None else args.n_theta
    args.n_r = 8 if args.n_r is None else args.n_r
    n_dofs = check_mesh(args.n_theta, args.n_r)
    args.amplitude_values = _amplitudes(args)
    if args.imperfection is None:
        args.imperfection = 0.01
    if not 1.0 <= args.grading <= 4.0:
        raise UsageError(f"--grading must lie in [1, 4]; got {args.grading}")
    if not 0 <= args.refine <= 6:
        raise UsageError(f"--refine must lie in [0, 6]; got {args.refine}")
    if not KAPPA_RANGE[0] <= args.kappa <= KAPPA_RANGE[1]:
        raise UsageError(f"--kappa must lie in [{KAPPA_RANGE[0]:g}, {KAPPA_RANGE[1]:g}]; got {args.kappa}")
    if not 0.0 <= args.imperfection < 0.2:
        raise UsageError(f"--imperfection must lie in [0, 0.2); got {args.imperfection}")
    if args.mode is not None and not 0 <= args.mode <= args.n_theta // 2:
        raise UsageError(f"--mode must lie in [0, {args.n_theta // 2}]; got {args.mode}")
    if args.imperfection == 0 and (args.mode is not None or args.seed is not None):
        raise UsageError("--mode and --seed shape the imperfection: give --imperfection > 0 too")
    if args.mode is not None and args.seed is not None:
        raise UsageError("--seed draws a random imperfection, --mode sets a single mode: give one")
    if args.seeds is not None:
        if not 2 <= args.seeds <= 64:
            raise UsageError(f"--seeds must lie in [2, 64]; got {args.seeds}")
        if args.seed is not None or args.mode is not None or args.imperfection == 0:
            raise UsageError("--seeds draws a random imperfection per member: give "
                             "--imperfection > 0 and neither --seed nor --mode")
    if not 0.0 < args.dg <= 0.1:
        raise UsageError(f"--dg must lie in (0, 0.1]; got {args.dg}")
    if not 0.5 < args.g_max_fraction < 1.0:
        raise UsageError(f"--g-max-fraction must lie in (0.5, 1); got {args.g_max_fraction}")
    if args.batch_size is not None and not 1 <= args.batch_size <= MAX_CASES:
        raise UsageError(f"--batch-size must lie in [1, {MAX_CASES}]; got {args.batch_size}")
    if args.workers is not None and not 1 <= args.workers <= 64:
        raise UsageError(f"--workers must lie in [1, 64]; got {args.workers}")
    if args.workers and args.scheduler:
        raise UsageError("give --workers or --scheduler, not both")
    if args.workers or args.scheduler:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise UsageError("--workers/--scheduler need dask: pip install 'jaxgrow[cluster]'") from None
    if args.verbose and args.quiet:
        raise UsageError("--verbose adds progress lines that --quiet turns off: give one")
    check_memory(n_dofs, self_contact=True)
    return SweepSettings(n_theta=args.n_theta, n_r=args.n_r, grading=args.grading,
                         kappa=args.kappa, volumetric=args.volumetric,
                         imperfection=args.imperfection, mode=args.mode,
                         seed=0 if args.seed is None else args.seed, dg=args.dg,
                         g_max_fraction=args.g_max_fraction)


def _amplitudes(args):
    """The values of --amplitudes (None without it), checked; UsageError otherwise."""
    if args.amplitudes is None:
        return None
    if args.imperfection is not None:
        raise UsageError("--amplitudes gives each member's imperfection: give --amplitudes or "
                         "--imperfection, not both")
    if args.seed is not None or args.mode is not None:
        raise UsageError("--amplitudes draws a random imperfection per member: give neither "
                         "--seed nor --mode")
    values = sweep_values(args.amplitudes, "--amplitudes", 0.0, 0.2, lo_open=True,
                          hi_open=True)
    if len(values) > MAX_AMPLITUDES:
        raise UsageError(f"--amplitudes gives {len(values)} values; at most {MAX_AMPLITUDES}")
    if len(values) * (args.seeds or 1) < 2:
        raise UsageError("an ensemble needs two members at least: give two amplitudes, or "
                         "--seeds N too")
    return values


def members(args, settings):
    """The sweeps of a command, as (label, folder, settings): one (label None, --out) without
    --seeds or --amplitudes; with --seeds only, labels 0 … N−1 in --out/seedK; with
    --amplitudes, labels "ampA/seedK" in those folders of --out."""
    amps = getattr(args, "amplitude_values", None)
    if amps is None:
        if args.seeds is None:
            return [(None, args.out, settings)]
        return [(k, os.path.join(args.out, f"seed{k}"), dataclasses.replace(settings, seed=k))
                for k in range(args.seeds)]
    return [(f"amp{a:g}/seed{k}", os.path.join(args.out, f"amp{a:g}", f"seed{k}"),
             dataclasses.replace(settings, seed=k, imperfection=a))
            for a in amps for k in range(args.seeds or 1)]


def _prepare_folder(args, settings):
    """Create ``--out``; refuse a folder of a sweep with other settings (naming the fields
    that differ) unless ``--overwrite``, which removes that sweep's files first."""
    from ..sweep import settings_conflicts

    ensemble = members(args, settings)
    if os.path.isdir(args.out) and not args.overwrite and ensemble[0][0] is None:
        conflicts = settings_conflicts(args.out, settings)
        if conflicts:
            raise UsageError(f"--out {args.out!r} holds a sweep with other settings "
                             f"({'; '.join(conflicts)}); rerun with those settings to resume "
                             "it, give --overwrite to replace it, or use another folder")
    if ensemble[0][0] is not None and os.path.isdir(args.out) and not args.overwrite:
        if os.path.exists(os.path.join(args.out, "sweep.json")):
            raise UsageError(f"--out {args.out!r} holds a single sweep; an ensemble keeps its "
                             "members in seed0, seed1, … (or ampA/seedK): use another folder, "
                             "or --overwrite")
        for label, folder, member in ensemble:
            conflicts = settings_conflicts(folder, member)
            if conflicts:
                name = label if isinstance(label, str) else f"seed{label}"
                raise UsageError(f"--out {args.out!r}: {name} holds a sweep with other "
                                 f"settings ({'; '.join(conflicts)}); rerun with those settings "
                                 "to resume it, give --overwrite to replace it, or use another "
                                 "folder")
    stale = ("cases/*.json", "*.png", "ensemble.csv")
    stale += tuple(f"{top}{pat}" for top in ("", "amp*/") for pat in (
        "seed*/*.json", "seed*/*.csv", "seed*/*.png", "seed*/cases/*.json"))
    args.out_prepared = prepare_out(args.out, overwrite=args.overwrite, results=RESULT_FILES,
                                    resumable=True, stale=stale)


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
    if len(vals) > MAX_CASES:
        raise UsageError(f"{name} gives {len(vals)} cases; one sweep runs at most {MAX_CASES} "
                         "(split the range over several --out folders)")
    rounded = [round(v, 10) for v in vals]
    repeated = sorted({v for v in rounded if rounded.count(v) > 1})
    if repeated:
        raise UsageError(f"{name} repeats {', '.join(f'{v:g}' for v in repeated)}: each case "
                         "runs once, give each value once")
    return rounded


def _client(args):
    if not (args.workers or args.scheduler):
        return None, None
    from dask.distributed import Client, LocalCluster
    if args.scheduler:
        return Client(args.scheduler), None
    _share_xla_cache()
    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    return Client(cluster), cluster


def _share_xla_cache():
    """Let a LocalCluster's worker processes read and fill this process's compiled-program
    cache (:func:`jaxgrow.cli.common.enable_xla_cache`): they inherit the environment, and a
    case's contact-stage programs are then compiled once per mesh topology, not once per case
    in every worker."""
    import jax  # noqa: PLC0415

    folder = jax.config.jax_compilation_cache_dir
    if folder and not os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        os.environ.update(JAX_COMPILATION_CACHE_DIR=folder,
                          **{k.upper(): str(v) for k, v in XLA_CACHE_THRESHOLDS.items()})


def run_sweep_command(args, cases, kind) -> int:
    """Run ``cases``, write the tables and ``{kind}.png``, print the table; 1 where a case
    did not finish."""
    from ..figures import gap_figure, phase_figure
    from ..sweep import run_sweep
    from ..sweep_files import bisection_points

    settings = _settings(args)
    _prepare_folder(args, settings)
    progress = progress_printer(args.quiet)
    client, cluster = _client(args)
    if progress:
        where = (f"dask scheduler {args.scheduler}" if args.scheduler else
                 f"dask LocalCluster, {args.workers} workers" if args.workers else "this process")
        progress(f"jaxgrow {kind}: {len(cases)} cases on a {settings.n_theta}×{settings.n_r} mesh "
                 f"({where}); results in {args.out}")
    ensemble = members(args, settings)
    by_seed, axis = {}, "ab" if kind == "phase" else "gap"
    try:
        for round_ in range(args.refine + 1):
            if round_:
                new = [dataclasses.replace(cases[0], **{axis: v})
                       for v in bisection_points(_boundaries(by_seed), axis)]
                new = [c for c in new if c not in cases]
                if not new:
                    break
                cases = sorted(cases + new, key=lambda c: (c.ab, c.gap))
                if progress:
                    progress(f"jaxgrow {kind}: bisection round {round_} of {args.refine}: "
                             f"{axis} = " + ", ".join(f"{getattr(c, axis):g}" for c in new))
            for i, (label, folder, member) in enumerate(ensemble):
                if progress and label is not None:
                    progress(f"jaxgrow {kind}: ensemble member {i + 1} of {len(ensemble)} "
                             f"(seed {member.seed}, imperfection {member.imperfection:g} h)")
                by_seed[label] = run_sweep(cases, member, folder,
                                           method=args.method, batch_size=args.batch_size or 0,
                                           client=client, progress=progress,
                                           case_progress=progress if args.verbose else None,
                                           argv=sys.argv)
                fig = (phase_figure if kind == "phase" else gap_figure)(
                    os.path.join(folder, "results.json"), os.path.join(folder, f"{kind}.png"))
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    results = [r for label, _, _ in ensemble for r in by_seed[label]]
    if ensemble[0][0] is None:
        _print_table(results)
        print(f"wrote {args.out}/results.json, results.csv, {os.path.basename(fig)}, "
              "cases/*.json")
    else:
        _write_ensemble(args, settings, by_seed, energy=getattr(args, "energy", False),
                        progress=progress)
    if getattr(args, "energy", False) and ensemble[0][0] is None:
        _write_energy(args, [{"ab": r["case"]["ab"], "gap": r["case"]["gap"],
                              "phase": r["phase"] if r["complete"] else None}
                             for r in results], progress)
    bad = [r for r in results if not r["complete"]]
    if bad:
        print(f"jaxgrow {kind}: {len(bad)} of {len(results)} cases did not finish "
              f"(phase seen up to g_end only): " + "; ".join(f"{r['key']}: {r['message']}"
                                                            for r in bad), file=sys.stderr)
        return 1
    return 0


def _boundaries(by_seed):
    """:func:`jaxgrow.sweep_files.phase_boundaries` of a sweep's phases, or of an
    ensemble's majority phases (``by_seed``: {member label: run_sweep's results})."""
    from ..ensemble import summarize
    from ..sweep_files import phase_boundaries, result_row

    rows = {k: [result_row(r) for r in res] for k, res in by_seed.items()}
    if list(rows) == [None]:
        return phase_boundaries(sorted(rows[None], key=lambda r: (r["ab"], r["gap"])))
    return phase_boundaries([{"ab": r["ab"], "gap": r["gap"], "phase": r["majority_phase"],
                              "complete": r["majority_phase"] is not None}
                             for r in summarize(rows)])


def _write_ensemble(args, settings, by_seed, energy=False, progress=None):
    """ensemble.json/.csv and ensemble.png of the members' sweeps (with ``energy``, also the
    energy-based phase of the cases' A/B against their majority phases, drawn on the same
    figure); the table printed."""
    from ..ensemble import summarize, write_ensemble
    from ..figures import ensemble_figure
    from ..sweep_files import result_row

    rows = summarize({k: [result_row(r) for r in res] for k, res in by_seed.items()})
    amps = getattr(args, "amplitude_values", None)
    varied = ("seed",) if amps is None else ("seed", "imperfection")
    shared = {k: v for k, v in settings.as_dict().items() if k not in varied}
    seeds = sorted(by_seed) if amps is None else list(range(args.seeds or 1))
    write_ensemble(args.out, shared, seeds, rows, amplitudes=amps,
                   members=None if amps is None else list(by_seed))
    energy_json = _write_energy(args, [{"ab": r["ab"], "gap": r["gap"],
                                        "phase": r["majority_phase"]} for r in rows],
                                progress) if energy else None
    ensemble_figure(os.path.join(args.out, "ensemble.json"),
                    os.path.join(args.out, "ensemble.png"), energy_json)
    f = lambda v: "-" if v is None else f"{v:.4f}"  # noqa: E731
    print(f"{'A/B':>6} {'δ/h':>6} {'members':>7}  phases (fraction of complete members)"
          f"{'':>6} crease min–max     detach min–max")
    for r in rows:
        fr = ", ".join(f"{p} {v:.2f}" for p, v in r["phase_fractions"].items()) or "-"
        print(f"{r['ab']:6.3f} {r['gap']:6.3f} {r['complete']:>3}/{r['members']:<3}  {fr:<42} "
              f"{f(r['g_crease_min'])}–{f(r['g_crease_max'])}  "
              f"{f(r['g_detach_min'])}–{f(r['g_detach_max'])}")
    where = (f"{args.out}/seed0 … seed{max(by_seed)}" if amps is None else
             f"{args.out}/ampA/seedK ({len(by_seed)} members)")
    print(f"wrote {args.out}/ensemble.json, ensemble.csv, ensemble.png, and each member's "
          f"sweep in {where}")


def _write_energy(args, forward, progress):
    """energy.json/.csv: the energy-based phase of each A/B of ``forward`` (rows with ``ab``,
    ``gap`` and the forward ``phase``), its boundaries and those of the forward phases, as
    intervals; the table printed. Returns the path of energy.json."""
    from ..energy_phase import energy_document, energy_phase, write_energy

    abs_ = sorted({r["ab"] for r in forward})
    phases = []
    for k, ab in enumerate(abs_):
        if progress:
            progress(f"jaxgrow phase: energy-based phase of A/B = {ab:g} ({k + 1} of {len(abs_)})")
        phases.append(energy_phase(ab, fe_search=True, progress=progress))
    doc = energy_document(phases, forward)
    fj, _ = write_energy(args.out, doc)
    f = lambda v: "-" if v is None else f"{v:.4f}"  # noqa: E731
    print(f"{'A/B':>6} {'energy phase':>13} {'crease Hong':>11} {'detach ring':>11} {'±':>7} "
          f"{'detach FE':>9} {'±':>7}  why")
    for p in phases:
        print(f"{p.ab:6.3f} {p.phase:>13} {f(p.g_crease_hong):>11} {f(p.g_detach_ring):>11} "
              f"{f(p.g_detach_error):>7} {f(p.g_detach_fe):>9} {f(p.g_detach_fe_error):>7}  "
              f"{p.message}")
    for name, key in (("energy-based", "boundaries"), ("forward", "forward_boundaries")):
        for b in doc[key]:
            lo, hi = b["between"]
            print(f"{name} boundary: A/B in [{lo:g}, {hi:g}] ({b['from']} below, {b['to']} "
                  "above)")
    print(f"wrote {args.out}/energy.json, energy.csv")
    return fj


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
