"""``jaxgrow figures``: the paper's Figs 2, 3, 4, 6 (base) or 7, 8, 9 (evolution)."""

from __future__ import annotations

from .common import UsageError, add_run_options, check_run_options, progress_printer
from .outputs import prepare_out

#: the record each kind of figure run writes (an --out holding it needs --overwrite)
RESULT_FILES = {"base": ("figures_base.json",), "evolution": ("figures_evolution.json",)}


def add_parser(subparsers):
    f = subparsers.add_parser("figures", help="reproduce the paper's figures")
    f.set_defaults(func=run)
    f.add_argument("which", choices=("base", "evolution"), help="base: Figs 2, 3, 4 and 6 "
                   "(axisymmetric state); evolution: Figs 7, 8, 9 (self-contact runs at "
                   "A/B = 0.6, 0.9, 0.75, every accepted state checked)")
    add_run_options(f, "output folder (created)", "coarser meshes (for a smoke test)",
                    "evolution: 1 runs the three runs one after another; 2 runs the longest "
                    "(Fig 8, the thin tube's snap) in a second process (default: 2 when the "
                    "machine has at least 2 cores)")
    return f


def run(args) -> int:
    if args.which == "base" and args.jobs is not None:
        raise UsageError("--jobs splits the evolution runs over processes; figures base has "
                         "one process")
    jobs = check_run_options(args)
    args.out_prepared = prepare_out(args.out, overwrite=args.overwrite,
                                    results=RESULT_FILES[args.which], stale=("*.png", "*.vtu"))
    from ..figures import base_figures, evolution_figures

    if args.which == "base":
        files = base_figures(args.out, quick=args.quick, progress=progress_printer(args.quiet))
    else:
        files = evolution_figures(args.out, quick=args.quick,
                                  progress=progress_printer(args.quiet), jobs=jobs)
    for f in files:
        print(f)
    return 0
