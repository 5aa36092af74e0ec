"""``jaxgrow paper``: every figure of the paper from real solves, with a report."""

from __future__ import annotations

import os

from .common import UsageError, add_run_options, check_run_options, progress_printer
from .outputs import prepare_out

#: a finished report (an --out holding one needs --overwrite; an unfinished run resumes)
RESULT_FILES = ("report.md", "report.html", "paper.json")


def add_parser(subparsers):
    pp = subparsers.add_parser("paper", help="every figure of the paper (Figs 2-4, 6-10, 12, 13) "
                               "from real solves, with report.md/report.html comparing each to "
                               "the closed form or the paper's claim")
    add_run_options(pp, "output folder (created; sweeps resume)",
                    "coarse meshes and few cases (minutes)",
                    "1: everything in one process; 2: the longest evolution (Fig 8) in a "
                    "second process (default: 2 when the machine has at least 2 cores)")
    pp.set_defaults(func=run)
    return pp


def run(args) -> int:
    jobs = check_run_options(args)
    if not args.overwrite:
        _check_resumable(args)
    args.out_prepared = prepare_out(args.out, overwrite=args.overwrite, results=RESULT_FILES,
                                    stale=[f"{d}/{f}" for d in ("phase", "gap")
                                           for f in ("*.json", "*.csv", "*.png", "cases/*.json")])
    from ..paper import make_paper

    data = make_paper(args.out, quick=args.quick, progress=progress_printer(args.quiet),
                      jobs=jobs)
    print(f"wrote {os.path.join(args.out, 'report.md')} and report.html "
          f"({data['wall_time_s']:.0f} s)")
    return 0


def _check_resumable(args):
    """Refuse an --out whose unfinished sweeps used other settings (a --quick run's folder
    for a full run, or the reverse)."""
    from ..paper import PAPER_PLAN
    from ..sweep import SweepSettings, settings_conflicts

    n_theta, n_r = PAPER_PLAN["quick" if args.quick else "full"]["sweep_mesh"]
    settings = SweepSettings(n_theta=n_theta, n_r=n_r)
    for sub in ("phase", "gap"):
        conflicts = settings_conflicts(os.path.join(args.out, sub), settings)
        if conflicts:
            raise UsageError(f"--out {args.out!r} holds a paper run with other sweep settings "
                             f"({'; '.join(conflicts)}; a --quick run and a full one differ "
                             "so); give --overwrite to replace it, or use another folder")
