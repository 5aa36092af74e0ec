"""``jaxgrow theory``: the closed-form base state and critical growth ratios."""

from __future__ import annotations

import json

from .. import theory
from .common import UsageError, add_geometry, check_geometry, number


def add_parser(subparsers):
    t = subparsers.add_parser("theory", help="closed-form base state and critical growth ratios")
    add_geometry(t, "A/B, inner/outer radius, in (0, 1)")
    t.add_argument("--g", type=number(), help="growth ratio at which to evaluate the base state")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.set_defaults(func=run)
    return t


def run(args) -> int:
    check_geometry(args.ab, args.gap)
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
