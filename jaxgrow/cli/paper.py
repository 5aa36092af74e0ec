"""``jaxgrow paper``: every figure of the paper from real solves, with a report."""

from __future__ import annotations

import os

from .common import add_run_options, check_run_options, progress_printer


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
    from ..paper import make_paper

    data = make_paper(args.out, quick=args.quick, progress=progress_printer(args.quiet),
                      jobs=jobs)
    print(f"wrote {os.path.join(args.out, 'report.md')} and report.html "
          f"({data['wall_time_s']:.0f} s)")
    return 0
