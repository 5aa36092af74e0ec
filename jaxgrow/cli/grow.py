"""``jaxgrow grow``: one finite-element growth path; writes summary.json and final.vtu."""

from __future__ import annotations

import math
import os
import sys
import tempfile

from .. import theory
from ..io import atomic_write, provenance, write_json, write_vtu
from ..mesh import annulus_mesh
from ..model import ConfinedTube
from ..resources import format_bytes
from ..solvers.backends import LINEAR_SOLVERS
from ..solvers.linear import DENSE_MAX_UNKNOWNS
from .common import (UsageError, add_confinement, add_geometry, add_layers, add_overwrite,
                     add_volumetric, check_geometry, check_kappa, check_memory, check_mesh,
                     confinement_from_args, layers_from_args, number, progress_printer)
from .outputs import prepare_out

#: the files of a finished run (an --out holding one is refused without --overwrite)
RESULT_FILES = ("summary.json", "final.vtu")


#: the meaning of each entry of summary.json (written there as "definitions")
DEFINITIONS = {
    "units": "lengths in units of B, stresses in units of μ",
    "g": "accepted growth ratios, g = 1 first",
    "inner_radius": "mean |x| of the inner-surface nodes",
    "outer_radius": "mean |x| of the outer-surface nodes",
    "inner_radius_theory": "closed form a(g) of MODEL.md (incompressible; a layered tube: "
                           "jaxgrow.theory.layered_state)",
    "min_J": "smallest det F over elements (validity: > 0)",
    "min_Je/max_Je": "extreme elastic volume ratios det Fe",
    "min_wall_gap": "smallest Rc - |x| over outer nodes (validity: > 0)",
    "residual": "‖∇E‖₂ / (μ sqrt(|Ω₀|)) at convergence",
    "backtracks": "line-search halvings in the step's Newton solve",
    "cutbacks": "failed steps retried with half the increment",
    "events": "g of first occurrence (null: none). crease: the lumen-side angle between the "
              "two inner-surface edges at some inner node is below 90° (the surface has "
              "folded); crease_contact: an inner-surface node within the contact barrier "
              "distance of a non-adjacent inner-surface edge; detach: an outer node farther "
              "than 0.01·g0·h from the wall after the tube has been on it (g0 = 1 + δ/B, "
              "the growth at contact); lumen_closed: lumen area below 1% of π(g0·A)²",
    "arclength": "with --arclength: arc length s at each point, ds² = |Δu|²/N + Δg² "
                 "(N nodes)",
    "tangent_g": "with --arclength: dg/ds at each point (negative: g decreasing)",
    "step_jump": "with --arclength: metric distance from the previous point (≤ 3 ds)",
    "folds": "with --arclength: limit points of g (kind max/min, located by bisection to "
             "|dg/ds| ≤ 1e-10) and, with --stability, bifurcations (a change in the "
             "number of negative eigenvalues with no fold; g interpolated in s) with the "
             "dominant circumferential mode number",
    "lowest_eigenvalues": "with --stability K: the K smallest-|λ| eigenvalues of the "
                          "Hessian (units μ), rigid rotation excluded",
    "n_negative": "with --stability: how many of those are negative",
    "time": "with --rate R: the time t/τ of each state, (g − 1)/R (τ: the material time)",
    "rate/inertia": "parameters: the rate number R = τ·dg/dt (0: quasi-static) and whether the "
                    "inertial term was on",
    "hessian_negative": "where the linear solver's factorization reveals it (pardiso, dense): "
                        "the number of negative eigenvalues of the exact Hessian at each "
                        "accepted state (its inertia; > 0: an unstable equilibrium)",
    "inertia_changes": "each change of hessian_negative between consecutive states: g (and "
                       "with --arclength s, dg/ds) before and after, the counts, and kind: "
                       "fold (dg/ds changed sign over the step), bifurcation (it did not), or "
                       "count change (a run without --arclength)",
    "linear_solver": "the sparse direct solver used; linear_solver_reason: why it was chosen",
    "phase": "crease, crease-then-detach, detach, detach-then-crease or none (order of events)",
}


def add_parser(subparsers):
    g = subparsers.add_parser("grow", help="finite-element growth path, writes summary.json and final.vtu")
    add_geometry(g)
    add_layers(g)
    add_confinement(g, "(elastic: in frictionless contact with the tube, which can slide on "
                    "and leave it; bonded: glued to the tube at R = B; either way its outer "
                    "surface is free)")
    g.add_argument("--g-max", type=number(), required=True, help="final growth ratio, in (1, g_close)")
    g.add_argument("--steps", type=number(int), help="growth steps from g=1 (default: increments of 0.01)")
    g.add_argument("--n-theta", type=number(int), default=None,
                   help="cells around (default 128)")
    g.add_argument("--n-r", type=number(int), default=None,
                   help="cells through the wall (default 16)")
    g.add_argument("--resolve", type=number(), default=None, metavar="CELLS",
                   help="choose --n-theta and --n-r from the inner surface's critical modes "
                   "(the 1D wrinkling calculation's flat minimum): CELLS cells per wavelength "
                   "of its largest mode (8 is a good choice; jaxgrow.resolution.resolved_mesh)")
    g.add_argument("--grading", type=number(), default=1.5, help="radial grading toward the inner surface, in [1, 4] (default 1.5)")
    g.add_argument("--pattern", choices=("alternating", "crossed", "one-way"), default="alternating",
                   help="triangulation of each quad (default alternating)")
    g.add_argument("--kappa", type=number(), default=3e4, help="κ/μ, bulk-like modulus (default 3e4)")
    add_volumetric(g, "; not with --pattern crossed")
    g.add_argument("--imperfection", type=number(), default=0.0,
                   help="radial perturbation of the inner surface, amplitude relative to h, in [0, 0.2) (default 0)")
    g.add_argument("--mode", type=number(int), help="single Fourier mode of the imperfection (default: random per node)")
    g.add_argument("--seed", type=number(int), help="seed of the random imperfection (default 0)")
    g.add_argument("--self-contact", dest="self_contact", action="store_true", default=None,
                   help="IPC self-contact of the boundary (creases, folds); adds events and phase "
                   "to the summary (default: on with --imperfection, else off)")
    g.add_argument("--no-self-contact", dest="self_contact", action="store_false",
                   help="no self-contact even with --imperfection (the run cannot pass a crease)")
    g.add_argument("--rate", type=number(), default=0.0,
                   help="growth in time at rate number R = τ·dg/dt > 0 (τ the material's viscous "
                   "time): each step minimises E + (η/2Δt)‖u − u_prev‖²_M, so a snap is resolved "
                   "in time; summary.json gets each state's time t/τ (default 0: quasi-static; "
                   "needs self-contact)")
    g.add_argument("--inertia", action="store_true",
                   help="with --rate: add the inertial term (ρ/2Δt²)‖u − u_prev − Δt·v_prev‖²_M "
                   "with the same time τ")
    g.add_argument("--snapshots", help="comma-separated g values at which to write a VTU and a PNG "
                   "(plus snapshots.pvd for ParaView)")
    g.add_argument("--arclength", action="store_true",
                   help="pseudo-arc-length continuation instead of steps in g: follows folds "
                   "(g may decrease) and records the arc length and the folds found")
    g.add_argument("--ds", type=number(),
                   help="initial arc-length step with --arclength (default 0.01; grows up to 5×)")
    g.add_argument("--stability", type=number(int), default=0,
                   help="with --arclength: record the K smallest-|λ| Hessian eigenvalues per point "
                   "and classify folds/bifurcations (default 0: off)")
    g.add_argument("--linear-solver", choices=LINEAR_SOLVERS, default=None,
                   help="sparse direct solver (default: pardiso, oneMKL's symmetric LDLᵀ with "
                   "inertia, on x86-64 where it is installed, else klu; dense for tiny meshes; "
                   "spsolve for a GPU). summary.json records the choice and why")
    g.add_argument("--out", required=True, help="output folder (created)")
    add_overwrite(g)
    g.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    g.set_defaults(func=run)
    return g


def _resolve_mesh(args):
    """Sets --n-theta/--n-r: the defaults, or with --resolve from the critical modes."""
    if args.resolve is None:
        args.resolution = None
        args.n_theta = 128 if args.n_theta is None else args.n_theta
        args.n_r = 16 if args.n_r is None else args.n_r
        return
    if args.n_theta is not None or args.n_r is not None:
        raise UsageError("--resolve chooses --n-theta and --n-r: give one or the other")
    if not (math.isfinite(args.resolve) and 1 <= args.resolve <= 64):
        raise UsageError(f"--resolve (cells per wavelength) must lie in [1, 64]; got "
                         f"{args.resolve}")
    from ..resolution import resolved_mesh

    try:
        choice = resolved_mesh(args.ab, args.gap, args.layers, cells=args.resolve,
                               grading=args.grading)
    except ValueError as exc:
        raise UsageError(f"--resolve: {exc}") from None
    args.n_theta, args.n_r = choice.n_theta, choice.n_r
    args.resolution = choice.describe()


#: what changes in a bonded run's summary.json
BONDED_DEFINITIONS = {
    "outer_radius": "mean |x| of the confinement's outer surface (R = D): the mesh's outer "
                    "surface in a bonded run",
    "min_wall_gap": "smallest distance of the confinement's outer surface to the model's far "
                    "wall (10³ D, never acting): no contact quantity in a bonded run",
    "inner_radius_theory": "closed form a(g) of the tube in its elastic confinement "
                           "(jaxgrow.theory.layered_state with mu_confinement)",
}

#: what changes in the summary.json of a run in a frictionless elastic confinement
ELASTIC_DEFINITIONS = {
    **BONDED_DEFINITIONS,
    "min_wall_gap": "smallest distance of the confinement's outer surface to the model's far "
                    "wall (10³ D, never acting); the tube's distance from its confinement is "
                    "max_wall_gap in the self-contact records",
    "events": "as for a rigid wall, with detach measured from the confinement's deformed "
              "inner surface",
    "confinement": "kind, mu_relative (mu_c/mu), outer (D/B), cells (radial) and cells_around "
                   "(twice the tube's, so that the two faceted surfaces do not interlock: "
                   "jaxgrow.confinement.sliding_mesh)",
}


def _validate_mesh(args):
    args.n_dofs = check_mesh(args.n_theta, args.n_r, even=args.pattern == "alternating")
    if args.compliant is not None:  # a sliding confinement's inner surface is a ring of its own
        rings = args.n_r + 1 + args.compliant.radial_cells(args.n_theta) + (args.confinement == "elastic")
        args.n_dofs = 2 * args.n_theta * rings
    if not 1.0 <= args.grading <= 4.0:
        raise UsageError(f"--grading must lie in [1, 4]; got {args.grading}")
    if args.layers is not None:
        from ..layers import fitted_radial_positions

        try:
            fitted_radial_positions(args.ab, args.n_r, args.grading, args.layers.radii)
        except ValueError as exc:
            raise UsageError(str(exc).replace("n_r", "--n-r")) from None


def _snapshot_values(args) -> list:
    if not args.snapshots:
        return []
    try:
        values = sorted(float(v) for v in args.snapshots.split(","))
    except ValueError:
        raise UsageError(f"--snapshots must be comma-separated numbers; got {args.snapshots!r}") from None
    bad = [v for v in values if not (math.isfinite(v) and 1.0 <= v <= args.g_max)]
    if bad:
        raise UsageError(f"--snapshots values must lie in [1, --g-max={args.g_max}]; got {bad}")
    return values


def _compliant_confinement(args):
    """The :class:`jaxgrow.confinement.Confinement` of ``--confinement bonded|elastic``, or
    None for the rigid wall."""
    mu_c, outer = confinement_from_args(args)
    if mu_c is None:
        return None
    if args.confinement == "bonded" and args.gap != 0:
        raise UsageError("--confinement bonded glues the tube to the confinement: --gap must be 0")
    if args.confinement == "elastic" and args.pattern == "crossed":
        raise UsageError("--confinement elastic needs --pattern alternating or one-way (a crossed "
                         "mesh's quad centres would be left without elements between the bodies)")
    from ..confinement import Confinement

    return Confinement(mu_c, outer)


#: the largest --g-max of a run in a compliant confinement whose lumen stays open
BONDED_G_MAX = 4.0


def _compliant_g_close(args):
    """g at which the lumen of the tube in its compliant confinement closes (closed form),
    or None where it stays open up to BONDED_G_MAX."""
    return theory.compliant_g_close(args.ab, args.layers, args.gap, args.compliant.mu,
                                    args.compliant.outer, BONDED_G_MAX)


def _validate(args):
    """Check the arguments; sets ``args.steps`` (when not given) and ``args.snapshot_g``."""
    check_geometry(args.ab, args.gap)
    args.layers = layers_from_args(args)
    args.compliant = _compliant_confinement(args)
    args.critical_g = theory.layered_critical_g(args.ab, args.layers, args.gap)
    g_close = args.critical_g["g_close"]
    if args.compliant is not None:  # the rigid wall's contact and crease g do not apply
        args.critical_g = {"g_close": _compliant_g_close(args)}
        g_close = args.critical_g["g_close"] or BONDED_G_MAX
    if not 1.0 < args.g_max < g_close:
        raise UsageError(f"--g-max must lie in (1, g_close={g_close:.5f}) for --ab {args.ab} "
                         f"--gap {args.gap}; got {args.g_max}")
    steps_given = args.steps is not None
    if args.steps is None:
        args.steps = max(1, math.ceil(round((args.g_max - 1.0) / 0.01, 9)))
    if not 1 <= args.steps <= 100000:
        raise UsageError(f"--steps must lie in [1, 100000]; got {args.steps}")
    _resolve_mesh(args)
    _validate_mesh(args)
    check_kappa(args.kappa)
    if args.volumetric == "quad" and args.pattern == "crossed":
        raise UsageError("--volumetric quad pairs two triangles per quad; --pattern crossed has "
                         "four (and does not lock): use --volumetric element")
    if not 0.0 <= args.imperfection < 0.2:
        raise UsageError(f"--imperfection must lie in [0, 0.2) (relative to h); got {args.imperfection}")
    if args.mode is not None and not 0 <= args.mode <= args.n_theta // 2:
        raise UsageError(f"--mode must lie in [0, n_theta/2 = {args.n_theta // 2}]; got {args.mode}")
    if args.confinement == "elastic":  # the tube meets its confinement through the barrier
        if args.self_contact is False:
            raise UsageError("--confinement elastic: the tube touches its confinement through "
                             "the contact barrier, which --no-self-contact would remove")
        args.self_contact = True
    if args.self_contact is None:
        args.self_contact = args.imperfection > 0
    if not (math.isfinite(args.rate) and 0.0 <= args.rate <= 100.0):
        raise UsageError(f"--rate must lie in [0, 100]; got {args.rate}")
    if args.inertia and args.rate == 0:
        raise UsageError("--inertia adds the inertial term of growth in time: give --rate > 0 too")
    if args.rate > 0 and not args.self_contact:
        raise UsageError("--rate needs self-contact (give --imperfection, or --self-contact)")
    if args.rate > 0 and args.arclength:
        raise UsageError("--rate steps in time, which --arclength does not (it follows the "
                         "quasi-static path)")
    if args.imperfection == 0 and (args.mode is not None or args.seed is not None):
        raise UsageError("--mode and --seed shape the imperfection: give --imperfection > 0 too")
    if args.mode is not None and args.seed is not None:
        raise UsageError("--seed draws a random imperfection, --mode sets a single mode: give one")
    args.seed = 0 if args.seed is None else args.seed
    args.snapshot_g = _snapshot_values(args)
    if args.arclength:
        if args.snapshot_g:
            raise UsageError("--snapshots does not work with --arclength yet (continuation does "
                             "not land on given g values)")
        args.ds = 0.01 if args.ds is None else args.ds
        if not (0.0 < args.ds <= 0.1):
            raise UsageError(f"--ds must lie in (0, 0.1]; got {args.ds}")
        if steps_given:
            raise UsageError("--steps sets the steps in g, which --arclength does not take (it "
                             "steps in arc length: see --ds)")
    elif args.ds is not None:
        raise UsageError("--ds is the arc-length step: it needs --arclength")
    if not 0 <= args.stability <= 32:
        raise UsageError(f"--stability must lie in [0, 32]; got {args.stability}")
    if args.stability and not args.arclength:
        raise UsageError("--stability needs --arclength")
    if args.linear_solver == "pardiso":
        from ..solvers.pardiso import mkl_problem

        if mkl_problem():
            raise UsageError("--linear-solver pardiso needs pardiso-mkl-jax and Intel oneMKL "
                             "(x86-64: pip install pardiso-mkl-jax), or use --linear-solver klu")
    if args.linear_solver == "dense" and args.n_dofs > DENSE_MAX_UNKNOWNS:
        raise UsageError(f"--linear-solver dense takes at most {DENSE_MAX_UNKNOWNS} unknowns; "
                         f"this mesh has {args.n_dofs}")
    args.memory_estimate = check_memory(args.n_dofs, args.self_contact)
    args.out_prepared = prepare_out(args.out, overwrite=args.overwrite, results=RESULT_FILES,
                                    stale=("snapshot_g*.vtu", "snapshot_g*.png", "snapshots.pvd"))


def _solve(args, mesh, progress):
    """(tube, path) of the run the arguments ask for."""
    kw = dict(gap=args.gap, kappa=args.kappa, linear_solver=args.linear_solver,
              layers=args.layers, volumetric=args.volumetric)
    if args.compliant is not None and args.confinement == "elastic":
        from ..confinement import ElasticContactTube

        del kw["gap"]  # the mesh carries it
        tube = ElasticContactTube(mesh, args.compliant, rate=args.rate, inertia=args.inertia, **kw)
    elif args.compliant is not None:
        from ..confinement import BondedContactTube, BondedTube

        del kw["gap"]
        tube = (BondedContactTube(mesh, args.compliant, rate=args.rate, inertia=args.inertia, **kw)
                if args.self_contact else BondedTube(mesh, args.compliant, **kw))
    elif args.self_contact:
        from ..contact_tube import ContactTube

        tube = ContactTube(mesh, rate=args.rate, inertia=args.inertia, **kw)
    else:
        tube = ConfinedTube(mesh, **kw)
    if progress:
        progress(f"jaxgrow grow: A/B={args.ab} δ/h={args.gap} g 1 → {args.g_max} in {args.steps} "
                 f"steps, {mesh.n_dofs} dofs, about {format_bytes(args.memory_estimate)} of "
                 "memory (first step includes compilation)")
    if args.arclength:
        return tube, tube.follow(args.g_max, ds=args.ds, ds_min=1e-7, ds_max=5 * args.ds,
                                 stability=args.stability, progress=progress)
    # snaps can take minutes: the self-contact relaxation says what is happening
    relax = {"relax_progress": progress} if args.self_contact else {}
    return tube, tube.grow(args.g_max, dg=(args.g_max - 1.0) / args.steps, progress=progress,
                           g_stops=args.snapshot_g, **relax)


def _write_final(args, tube, path):
    g_last = path.g[-1] if path.g else 1.0
    y_last = path.u[-1] if path.u else tube.initial_displacement()
    fields = tube.element_fields(y_last, growth=tube.growth(g_last))
    write_vtu(os.path.join(args.out, "final.vtu"), tube.mesh, y_last,
              {**{k: fields[k] for k in ("J", "Je", "von_mises", "sigma_tt", "sigma_rr", "sigma_rt",
                                         "sigma_zz")}, "layer": tube.mesh.element_layer,
               "material_layer": tube.mesh.material_layer()},
              field_data={"wall_radius": float(tube.params.wall_radius), "g": float(g_last)})


def _summary(args, tube, path, snapshot_files) -> dict:
    mesh, p = tube.mesh, tube.params
    summary = path.as_dict()
    if args.self_contact:
        events, phase = tube.events(path)
        summary.update(events=events, phase=phase)
    summary.update(
        imperfection={"amplitude": args.imperfection, "mode": args.mode, "seed": args.seed},
        self_contact=bool(args.self_contact),
        snapshots=snapshot_files,
    )
    summary.update(
        theory=dict(args.critical_g),
        parameters={
            "ab": args.ab, "gap": args.gap, "g_max": args.g_max, "steps": args.steps,
            "dg": (args.g_max - 1.0) / args.steps,
            "arclength": bool(args.arclength), "ds": args.ds if args.arclength else None,
            "stability": args.stability, "rate": args.rate, "inertia": bool(args.inertia),
            "mesh": {"n_theta": mesh.n_theta, "n_r": mesh.n_r, "pattern": mesh.pattern,
                     "grading": mesh.grading, "n_nodes": mesh.n_nodes, "n_elements": mesh.n_elements,
                     "n_dofs": mesh.n_dofs},
            "layers": None if args.layers is None else args.layers.describe(),
            "resolution": args.resolution,
            "confinement": ({"kind": "rigid"} if args.compliant is None
                            else args.compliant.describe(args.n_theta, args.confinement)),
            "kappa_over_mu": args.kappa, "volumetric": args.volumetric, "mu": 1.0, "wall_radius": float(p.wall_radius),
            "barrier_dhat": float(p.dhat), "barrier_stiffness": float(p.wall_stiffness),
            "newton_rtol": tube.options.rtol, "linear_solver": tube.linear_solver,
            "linear_solver_reason": tube.linear_solver_reason,
        },
        definitions=(DEFINITIONS if args.compliant is None else {
            **DEFINITIONS, **(ELASTIC_DEFINITIONS if args.confinement == "elastic"
                              else BONDED_DEFINITIONS)}),
        provenance=provenance(),
    )
    return summary


def run(args) -> int:
    _validate(args)
    if args.compliant is not None and args.confinement == "elastic":
        from ..confinement import sliding_mesh

        mesh = sliding_mesh(args.ab, args.compliant, args.n_theta, args.n_r, args.grading,
                            args.pattern, args.layers, args.gap)
    elif args.compliant is not None:
        from ..confinement import confined_mesh

        mesh = confined_mesh(args.ab, args.compliant, args.n_theta, args.n_r, args.grading,
                             args.pattern, args.layers)
    else:
        mesh = annulus_mesh(args.ab, args.n_theta, args.n_r, pattern=args.pattern,
                            grading=args.grading,
                            interfaces=() if args.layers is None else args.layers.radii)
    if args.imperfection > 0:
        mesh = mesh.with_imperfection(args.imperfection, mode=args.mode, seed=args.seed)
    progress = progress_printer(args.quiet, g_range=(1.0, args.g_max))
    tube, path = _solve(args, mesh, progress)
    if not _write_results(args, tube, path):
        return 1
    if path.status != "converged":
        print(f"jaxgrow grow: failed: {path.message} (summary written to {args.out})", file=sys.stderr)
        return 1
    if progress:
        progress(f"jaxgrow grow: done in {path.wall_time_s:.1f} s; wrote {args.out}/summary.json, final.vtu")
    return 0


def _write_results(args, tube, path) -> bool:
    """summary.json first (the path itself), then final.vtu and the snapshots. Where the
    folder cannot take them (a full disk, a folder removed during the run), the summary goes
    to the temporary folder and the message says where; returns whether all were written."""
    snapshots = _snapshots_reached(args, path)
    files = [f"{name}{ext}" for name, _, _ in snapshots for ext in (".vtu", ".png")]
    summary = _summary(args, tube, path, files + (["snapshots.pvd"] if files else []))
    try:
        write_json(os.path.join(args.out, "summary.json"), summary)
        _write_final(args, tube, path)
        _write_snapshots(args, tube, path, snapshots)
        return True
    except OSError as exc:
        fd, spare = tempfile.mkstemp(prefix="jaxgrow-grow-", suffix="-summary.json")
        os.close(fd)
        write_json(spare, summary)
        print(f"jaxgrow grow: failed: cannot write to {args.out} ({exc.strerror or exc}); "
              f"the path's summary is in {spare}", file=sys.stderr)
        return False


def _snapshots_reached(args, path) -> list:
    """(file stem, g, index into the path) of each requested g the path reached."""
    import numpy as np

    g_all, out = np.asarray(path.g), []
    for gs in args.snapshot_g:
        if len(g_all) and np.min(np.abs(g_all - gs)) <= 1e-9:  # else the path stopped before gs
            out.append((f"snapshot_g{gs:.4f}", gs, int(np.argmin(np.abs(g_all - gs)))))
    return out


def _write_snapshots(args, tube, path, snapshots):
    """VTU + PNG per reached snapshot, and snapshots.pvd listing the VTUs (ParaView time
    series)."""
    from ..plotting import new_figure, plot_mesh, save

    rows = []
    for name, gs, k in snapshots:
        u, growth = path.u[k], tube.growth(gs)
        f = tube.element_fields(u, growth=growth)
        write_vtu(os.path.join(args.out, name + ".vtu"), tube.mesh, u,
                  {k2: f[k2] for k2 in ("J", "Je", "von_mises", "sigma_tt", "sigma_rr")},
                  field_data={"wall_radius": float(tube.params.wall_radius), "g": float(gs)})
        fig, ax = new_figure(4.6, 4.2)
        plot_mesh(ax, tube.mesh.nodes, tube.mesh.triangles, u, f["von_mises"],
                  wall_radius=float(tube.params.wall_radius), cmap="viridis", label="von Mises / μ")
        ax.set_title(f"A/B = {args.ab}, δ/h = {args.gap}, g = {gs:.4f}")
        save(fig, os.path.join(args.out, name + ".png"))
        rows.append(f'    <DataSet timestep="{gs:.6f}" group="" part="0" file="{name}.vtu"/>')
    if rows:
        with atomic_write(os.path.join(args.out, "snapshots.pvd"), "w") as fh:
            fh.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                     + "\n".join(rows) + "\n  </Collection>\n</VTKFile>\n")
