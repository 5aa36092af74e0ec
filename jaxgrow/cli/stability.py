"""``jaxgrow stability``: linear wrinkling onset of the axisymmetric branch, FE and ODE."""

from __future__ import annotations

import json
import sys

from ..io import _jsonable
from .common import (UsageError, add_confinement, add_geometry, add_layers, add_volumetric,
                     check_geometry, check_memory, check_mesh, confinement_from_args,
                     layers_from_args, number, progress_printer)

#: the largest ODE mode number a scan may reach (each mode is a boundary-value solve of a few
#: seconds; the lowest onset lies far below this for every A/B the closed forms cover)
MAX_N_MAX = 200


def add_parser(subparsers):
    s = subparsers.add_parser("stability", help="linear wrinkling onset of the axisymmetric "
                              "branch with the outer surface held on the wall (or bonded in an "
                              "elastic confinement): FE eigenvalues and the 1D ODE side by side")
    add_geometry(s)
    add_layers(s)
    add_confinement(s, "bonded to the tube (its outer surface R = D traction free; no gap)",
                    choices=("rigid", "bonded"))
    s.add_argument("--n-theta", type=number(int), help="FE cells around (default 128)")
    s.add_argument("--n-r", type=number(int), help="FE cells through the wall (default 16)")
    add_volumetric(s, " (the FE model)")
    s.add_argument("--n-max", type=number(int), default=60,
                   help=f"largest ODE mode number scanned, in [1, {MAX_N_MAX}] (default 60)")
    s.add_argument("--ode-only", action="store_true", help="skip the FE part (seconds instead of minutes)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    s.set_defaults(func=run)
    return s


def run(args) -> int:
    check_geometry(args.ab, args.gap)
    layers = layers_from_args(args)
    if args.confinement == "rigid" and (args.mu_confinement is not None
                                        or args.confinement_outer is not None):
        raise UsageError("--mu-confinement and --confinement-outer describe a bonded "
                         "confinement: give --confinement bonded too")
    mu_c, outer = confinement_from_args(args)
    confinement = None
    if mu_c is not None:
        if args.gap:
            raise UsageError("--confinement bonded has no gap to its tube: leave out --gap")
        from ..confinement import Confinement

        confinement = Confinement(mu_c, outer)
    if not 1 <= args.n_max <= MAX_N_MAX:
        raise UsageError(f"--n-max must lie in [1, {MAX_N_MAX}]; got {args.n_max}")
    if args.ode_only and (args.n_theta is not None or args.n_r is not None):
        raise UsageError("--n-theta/--n-r set the FE mesh, which --ode-only skips")
    if args.ode_only and args.volumetric != "element":
        raise UsageError("--volumetric sets the FE model, which --ode-only skips")
    if not args.ode_only:
        args.n_theta = 128 if args.n_theta is None else args.n_theta
        args.n_r = 16 if args.n_r is None else args.n_r
        check_memory(check_mesh(args.n_theta, args.n_r))
        if layers is not None:
            _check_layer_mesh(args, layers)
    from ..model import SolveFailed
    from ..stability import stability_report
    from ..wrinkling import wrinkling_onset

    if args.ode_only:
        g_ode, n_ode, table = wrinkling_onset(args.ab, args.gap, n_max=args.n_max, layers=layers,
                                              confinement=confinement)
        out = {"ab": args.ab, "gap": args.gap, "g_w": None, "mode": None, "g_w_ode": g_ode,
               "mode_ode": n_ode, "ode_g_by_mode": {str(k): v for k, v in table.items()}}
        if layers is not None:
            out["layers"] = layers.describe()
        if confinement is not None:
            out["confinement"] = {"kind": "bonded", "mu_relative": mu_c, "outer": outer}
    else:
        try:
            out = stability_report(args.ab, args.gap, n_theta=args.n_theta, n_r=args.n_r,
                                   n_max=args.n_max, progress=progress_printer(args.quiet),
                                   layers=layers, volumetric=args.volumetric,
                                   confinement=confinement)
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
        where = "" if confinement is None else f" bonded in μ_c/μ = {mu_c:g}, D = {outer:g}"
        print(f"A/B = {args.ab}, δ/h = {args.gap}{where}: wrinkling onset g_w FE {fe}; ODE {ode}")
    return 0


def _check_layer_mesh(args, layers):
    """UsageError unless the FE mesh can put a node ring on the layer interface."""
    from ..layers import fitted_radial_positions

    try:
        fitted_radial_positions(args.ab, args.n_r, 1.5, layers.radii)
    except ValueError as exc:
        raise UsageError(str(exc).replace("n_r", "--n-r")) from None
