"""``jaxgrow theory``: the closed-form base state and critical growth ratios."""

from __future__ import annotations

import json

from .. import theory
from .common import (UsageError, add_confinement, add_geometry, add_layers, check_geometry,
                     confinement_from_args, layers_from_args, number)


def add_parser(subparsers):
    t = subparsers.add_parser("theory", help="closed-form base state and critical growth ratios")
    add_geometry(t, "A/B, inner/outer radius, in (0, 1)")
    add_layers(t)
    add_confinement(t, "(frictionless or bonded: the same axisymmetric state)")
    t.add_argument("--g", type=number(), help="growth ratio at which to evaluate the base state")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.set_defaults(func=run)
    return t


def run(args) -> int:
    check_geometry(args.ab, args.gap)
    layers = layers_from_args(args)
    mu_c, outer = confinement_from_args(args)
    if layers is None and mu_c is None:
        return _print(args, _single(args))
    crit = theory.layered_critical_g(args.ab, layers, args.gap)
    if mu_c is None:
        out = {"ab": args.ab, "gap": args.gap, **crit}
    else:  # the confinement yields: the rigid wall's crease and closure g do not apply
        out = {"ab": args.ab, "gap": args.gap, "g_contact": crit["g_contact"],
               "confinement": {"kind": args.confinement, "mu_over_mu": mu_c,
                               "outer_radius": outer}}
    if layers is not None:
        out["layers"] = layers.describe()
    if args.g is not None:
        if not (0.0 < args.g and (mu_c is not None or args.g < crit["g_close"])):
            raise UsageError(f"--g must lie in (0, g_close={crit['g_close']:.5f}); got {args.g}")
        st = theory.layered_state(args.g, args.ab, layers, args.gap, mu_c, outer)
        lam_r, lam_t = st.stretches(args.ab)
        out.update(g=args.g, inner_radius=st.a, outer_radius=st.b,
                   stretch_ratio_inner=float(lam_r / lam_t),
                   sigma_tt_inner=float(st.sigma_tt(args.ab)),
                   sigma_rr_outer=float(st.sigma_bounds[-1]),
                   in_contact=st.in_contact)
        if layers is not None:
            out.update(interface_radius=float(st.r_bounds[1]),
                       sigma_rr_interface=float(st.sigma_bounds[1]))
    return _print(args, out)


def _print(args, out) -> int:
    if args.json:
        print(json.dumps(out))
    else:
        units = {"inner_radius": "B", "outer_radius": "B", "interface_radius": "B",
                 "sigma_tt_inner": "μ", "sigma_rr_outer": "μ", "sigma_rr_interface": "μ"}
        for k, v in out.items():
            text = f"{v:.6g}" if isinstance(v, float) else str(v)
            print(f"{k:>20s} = {text} {units.get(k, '')}".rstrip())
    return 0


def _single(args) -> dict:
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
    return out
