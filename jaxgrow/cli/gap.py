"""``jaxgrow gap``: critical growth ratios against the gap δ/h (the paper's Fig. 12)."""

from __future__ import annotations

from .common import check_geometry, number
from .sweeps import add_sweep_options, run_sweep_command, sweep_values


def add_parser(subparsers):
    gp = subparsers.add_parser("gap", help="critical growth ratios against the gap δ/h (Fig. 12), "
                               "and their scaling with g₀ = 1 + δ/B; writes results.json/.csv, "
                               "gap.png")
    gp.add_argument("--ab", type=number(), default=0.6, help="A/B in (0, 1) (default 0.6)")
    gp.add_argument("--gap", required=True, help="δ/h values: start:stop:count or a,b,c, each ≥ 0")
    add_sweep_options(gp)
    gp.set_defaults(func=run)
    return gp


def run(args) -> int:
    from ..sweep import Case

    check_geometry(args.ab, 0.0)
    gaps = sweep_values(args.gap, "--gap", 0.0, 100.0, lo_open=False, hi_open=False)
    return run_sweep_command(args, [Case(args.ab, round(d, 10)) for d in gaps], "gap")
