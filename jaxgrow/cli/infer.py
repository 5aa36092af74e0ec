"""``jaxgrow infer``: estimate growth from an observed inner contour.

FILE is a CSV of contour points (two columns x, y in units of B; an optional header line
``x,y``; lines starting with # are comments), a ``summary.json`` of a finished ``jaxgrow grow``
run (its ``final.vtu`` beside it gives the contour; otherwise the last ``inner_radius``), or a
VTU from ``jaxgrow grow`` (inner boundary loop of the deformed mesh). Refused: other column
names, a run that did not finish, points on or outside the wall, an --ab/--gap that disagrees
with the file.
A two-layer tube (``--inner-layer T``, or the layers of a layered run's summary.json) is fitted
with those layers; ``--params layered`` fits each layer's growth and the modulus ratio
M = μ_inner/μ_outer, starting from ``--mu-ratio`` (default: the file's M, else 1). The fit
mesh carries the observed tube's imperfection (``--imperfection/--mode/--seed``, or the
summary's): a wrinkled contour's phase is set by it.
Writes ``DIR/estimate.json`` (value, σ, identifiability, loss history) and ``DIR/fit.png``.
Bad input: one-line error naming the problem, exit code 2, nothing written.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from .. import theory
from .common import (UsageError, add_layers, add_overwrite, check_geometry, check_memory,
                     check_mesh, layers_from_args, number, progress_printer)
from .outputs import prepare_out

#: the files of a finished fit (an --out holding one is refused without --overwrite)
RESULT_FILES = ("estimate.json", "fit.png")

__all__ = ["add_parser", "run", "read_observation"]


def add_parser(subparsers):
    p = subparsers.add_parser("infer", help="estimate growth from an observed inner contour")
    p.add_argument("--observed", required=True, help="CSV of contour points, summary.json or VTU")
    p.add_argument("--params", default="uniform",
                   help="uniform | anisotropic | radial:K | fourier:K | layered (each layer's g "
                        "and μ_inner/μ_outer of a two-layer tube; default uniform)")
    p.add_argument("--out", required=True, help="output folder (created)")
    add_overwrite(p)
    p.add_argument("--ab", type=number(), help="A/B of the tube (required for a CSV; a summary "
                   "or VTU carries its own)")
    p.add_argument("--gap", type=number(), help="initial gap δ/h (default 0; a summary or a VTU "
                   "with field data wall_radius carries its own)")
    p.add_argument("--noise", type=number(), default=1e-3, help="σ of the contour points, units of B (default 1e-3)")
    p.add_argument("--n-theta", type=number(int), default=64, help="fit mesh cells around (default 64)")
    p.add_argument("--n-r", type=number(int), default=8, help="fit mesh cells through the wall (default 8)")
    p.add_argument("--method", choices=("lbfgs", "adam"), default="lbfgs")
    p.add_argument("--max-steps", type=number(int), default=40,
                   help="optimiser iterations, in [1, 10000] (default 40)")
    p.add_argument("--contour-refine", type=number(int), default=4,
                   help="model contour: trigonometric interpolant of the inner nodes, this many "
                        "times finer (default 4; 1 = their polygon, for creased contours)")
    add_layers(p, grow=False, mu_help="μ_inner/μ_outer of the inner layer, > 0: the tube's "
               "(the start value with --params layered; default: the summary's, else 1)")
    p.add_argument("--imperfection", type=number(), default=None,
                   help="the observed tube's inner-surface imperfection (relative to h), put "
                        "on the fit mesh (default: the summary's, else 0)")
    p.add_argument("--mode", type=number(int), help="single Fourier mode of that imperfection")
    p.add_argument("--seed", type=number(int), help="seed of a random imperfection")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=run)
    return p


def _inner_loop_from_vtu(path):
    """(deformed inner-boundary points (M, 2), A/B, wall radius or None) of a jaxgrow VTU;
    UsageError where the file is not one."""
    from ..check import read_state_vtu

    try:
        X, u, tri, field_data = read_state_vtu(path, f"--observed: VTU {path!r}")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    uniq, cnt = np.unique(edges, axis=0, return_counts=True)
    nodes = np.unique(uniq[cnt == 1])
    R = np.linalg.norm(X[nodes], axis=1)
    inner = nodes[R < 0.5 * (R.min() + R.max())]
    rc = field_data.get("wall_radius")
    return (X + u)[inner], float(R.min()), (None if rc is None else float(rc))


def _read_summary(path):
    """(contour or None, inner radius or None, A/B, δ/h, tube) of a summary.json of a
    finished ``jaxgrow grow`` run (its final.vtu beside it gives the contour); ``tube``: the
    run's ``layers`` and ``imperfection`` entries (None where absent)."""
    try:
        with open(path) as fh:
            s = json.load(fh)
        ab_file, gap_file = float(s["parameters"]["ab"]), float(s["parameters"]["gap"])
        status = s.get("status")
        tube = {"layers": s["parameters"].get("layers"), "imperfection": s.get("imperfection")}
        confinement = (s["parameters"].get("confinement") or {}).get("kind", "rigid")
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise UsageError(f"--observed: not a jaxgrow summary.json ({type(exc).__name__}: "
                         f"{exc})") from None
    if confinement != "rigid":
        raise UsageError(f"--observed: {path!r} is a run in an {confinement} confinement; infer "
                         "fits tubes in a rigid wall")
    if status != "converged":
        raise UsageError(f"--observed: the run of {path!r} did not finish (status {status!r}: "
                         f"{s.get('message')}); its last state is not an equilibrium to fit")
    vtu = os.path.join(os.path.dirname(path), "final.vtu")
    if os.path.isfile(vtu):
        return _inner_loop_from_vtu(vtu)[0], None, ab_file, gap_file, tube
    r = [v for v in s.get("inner_radius", []) if v is not None]
    if not r:
        raise UsageError(f"--observed: {path!r} has no final.vtu beside it and no inner_radius")
    return None, float(r[-1]), ab_file, gap_file, tube


def _read_csv(path):
    """(M, 2) contour points of a CSV: two columns, x and y, with an optional header naming
    them ``x,y``."""
    try:
        with open(path) as fh:
            lines = [ln.strip() for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"--observed: cannot read {path!r} ({exc})") from None
    rows = [[c.strip() for c in ln.split(",")] for ln in lines]
    if rows:
        try:
            [float(c) for c in rows[0]]
        except ValueError:  # a header: it must name the columns x and y
            header = [c.lower() for c in rows.pop(0)]
            if header != ["x", "y"]:
                raise UsageError(f"--observed: contour columns must be x,y (positions in "
                                 f"units of B); the header names {','.join(header)}") from None
    if rows and any(len(r) != 2 for r in rows):
        raise UsageError(f"--observed: contour: need 2 columns (x, y); got "
                         f"{max(len(r) for r in rows)}")
    try:
        return np.array([[float(a), float(b)] for a, b in rows]) if rows else np.zeros((0, 2))
    except ValueError as exc:
        raise UsageError(f"--observed: contour: values are not numbers ({exc})") from None


def _agree(name, given, from_file, path):
    """The file's value, refusing a different one given on the command line."""
    if given is not None and abs(given - from_file) > 1e-9:
        raise UsageError(f"{name} {given} disagrees with {path!r}, which is for {name} "
                         f"{from_file:.10g}: leave {name} out, or give that value")
    return from_file


def read_observation(path, ab=None, gap=None):
    """(contour (M, 2) or None, inner_radius or None, A/B, δ/h, tube) from FILE; UsageError
    naming the problem. A summary or VTU carries its own A/B (and δ/h); ``ab``/``gap`` given
    for one must agree with it. ``tube``: a summary's layers and imperfection, else {}."""
    if not os.path.isfile(path):
        raise UsageError(f"--observed: no such file: {path!r}")
    low = path.lower()
    if low.endswith(".vtu"):
        pts, ab_file, rc = _inner_loop_from_vtu(path)
        ab = _agree("--ab", ab, ab_file, path)
        if rc is not None:
            gap = _agree("--gap", gap, (rc - 1.0) / (1.0 - ab), path)
        return pts, None, ab, 0.0 if gap is None else gap, {}
    if low.endswith(".json"):
        contour, radius, ab_file, gap_file, tube = _read_summary(path)
        return (contour, radius, _agree("--ab", ab, ab_file, path),
                _agree("--gap", gap, gap_file, path), tube)
    pts = _read_csv(path)
    if ab is None:
        raise UsageError("--ab is required with a CSV contour")
    return pts, None, ab, 0.0 if gap is None else gap, {}


def _fit_figure(prob, res, obs, contour, out_png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9, 4))
    inner, _ = prob.contours(np.asarray(res.y))
    inner = np.asarray(inner)
    if contour is not None:
        ax[0].plot(obs.contour[:, 0], obs.contour[:, 1], ".", ms=3, label="observed")
    ax[0].plot(*np.vstack([inner, inner[:1]]).T, "-", label="fitted")
    ax[0].set_aspect("equal")
    ax[0].legend()
    ax[0].set_title("inner contour (units of B)")
    ax[1].semilogy(res.loss_history)
    ax[1].set_xlabel("iteration")
    ax[1].set_ylabel("loss")
    fig.tight_layout()
    fig.savefig(out_png, dpi=100)
    plt.close(fig)


def _validate(args):
    """(growth field, observation, A/B, δ/h) of the arguments, every one checked; then the
    output folder is created."""
    from ..growth_fields import parse_field
    from ..inverse import Observation

    try:
        field = parse_field(args.params)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    contour, radius, ab, gap, from_file = read_observation(args.observed, args.ab, args.gap)
    check_geometry(ab, gap)
    layers, args.imperfection_spec = _fit_tube(args, ab, from_file)
    if field.kind == "layered" and layers is None:
        raise UsageError("--params layered fits a two-layer tube: give --inner-layer T (or "
                         "observe a layered run's summary.json)")
    if not args.noise > 0:
        raise UsageError(f"--noise must be > 0; got {args.noise}")
    if not 1 <= args.max_steps <= 10000:
        raise UsageError(f"--max-steps must lie in [1, 10000]; got {args.max_steps}")
    if not 1 <= args.contour_refine <= 16:
        raise UsageError(f"--contour-refine must lie in [1, 16]; got {args.contour_refine}")
    check_memory(check_mesh(args.n_theta, args.n_r))
    try:
        obs = Observation(contour=contour, inner_radius=radius, noise=args.noise)
    except ValueError as exc:
        raise UsageError(f"--observed: {exc}") from None
    if contour is not None:
        rc = float(theory.confinement_radius(ab, gap))
        r = np.linalg.norm(contour, axis=1)
        if r.max() >= rc:
            raise UsageError(f"--observed: contour point {int(r.argmax())} lies at |x| = "
                             f"{r.max():.6g} B, on or outside the wall (Rc = {rc:.6g} B for A/B "
                             f"{ab}, δ/h {gap}): an inner contour lies inside the wall")
    args.out_prepared = prepare_out(args.out, overwrite=args.overwrite, results=RESULT_FILES)
    return field, obs, ab, gap, layers


def _layers_out(layers, field, ab):
    """The fit tube's layers for estimate.json: thickness fraction, interface and M (a
    layered fit's M is the estimate's ``value.mu_ratio``; its start is ``mu_ratio_start``)."""
    if layers is None:
        return None
    m = layers.mu[0] / layers.mu[1]
    out = {"thickness_fraction": (layers.radii[0] - ab) / (1.0 - ab),
           "interfaces": list(layers.radii)}
    return {**out, "mu_ratio_start": m} if field.kind == "layered" else {**out, "mu_ratio": m}


def _fit_tube(args, ab, from_file):
    """(layers or None, imperfection dict) of the fit's tube: the command line's, else those
    of the observed run's summary (``from_file``); UsageError where they disagree or are out
    of range."""
    file_layers = from_file.get("layers")
    if file_layers:
        radii, mu = file_layers["interfaces"], file_layers["mu_relative"]
        if len(radii) != 1:
            raise UsageError(f"--observed: a tube of {len(radii) + 1} layers; infer fits tubes "
                             "of one or two")
        t_file = (radii[0] - ab) / (1.0 - ab)
        args.inner_layer = _agree("--inner-layer", args.inner_layer, t_file, args.observed)
        if args.mu_ratio is None:
            args.mu_ratio = mu[0] / mu[1]
    args.ab = ab
    layers = layers_from_args(args)
    imp = from_file.get("imperfection") or {}
    if args.imperfection is None and args.mode is None and args.seed is None:
        amp, mode = imp.get("amplitude", 0.0), imp.get("mode")
        seed = None if mode is not None or not amp else imp.get("seed")  # a mode's run records seed 0
    else:
        amp, mode, seed = (args.imperfection or 0.0), args.mode, args.seed
    if not 0.0 <= amp < 0.2:
        raise UsageError(f"--imperfection must lie in [0, 0.2) (relative to h); got {amp}")
    if amp == 0 and (mode is not None or seed is not None):
        raise UsageError("--mode and --seed shape the imperfection: give --imperfection > 0 too")
    if mode is not None and seed is not None:
        raise UsageError("--seed draws a random imperfection, --mode sets a single mode: give one")
    return layers, {"amplitude": amp, "mode": mode, "seed": seed}


def run(args) -> int:
    from ..inverse import InverseProblem, fit
    from ..io import _jsonable, provenance, write_json
    from ..mesh import annulus_mesh
    from ..model import ConfinedTube

    field, obs, ab, gap, layers = _validate(args)
    mesh = annulus_mesh(ab, args.n_theta, args.n_r,
                        interfaces=() if layers is None else layers.radii)
    imp = args.imperfection_spec
    if imp["amplitude"] > 0:
        mesh = mesh.with_imperfection(imp["amplitude"], mode=imp["mode"], seed=imp["seed"] or 0)
    tube = ConfinedTube(mesh, gap=gap, layers=layers)
    prob = InverseProblem(tube, field, obs, contour_refine=args.contour_refine)
    # a layered fit starts from a tube whose M may not wrinkle it yet, where M is invisible:
    # holding the directions unseen at the start would hold M there
    res = fit(prob, method=args.method, max_steps=args.max_steps, warn=False,
              progress=progress_printer(args.quiet),
              freeze_non_identifiable=field.kind != "layered")
    out = res.as_dict()
    out.update(params=field.spec, observed=args.observed, ab=ab, gap=gap,
               mesh={"n_theta": args.n_theta, "n_r": args.n_r},
               layers=_layers_out(layers, field, ab), imperfection=imp,
               contour_refine=args.contour_refine, provenance=provenance())
    out.pop("cov_theta", None)
    write_json(os.path.join(args.out, "estimate.json"), out)
    _fit_figure(prob, res, obs, obs.contour, os.path.join(args.out, "fit.png"))
    for d in res.non_identifiable:
        print(f"jaxgrow infer: warning: not identifiable from this observation: "
              f"{d['combination']} (σ = ∞; see estimate.json)", file=sys.stderr)
    print(json.dumps(_jsonable({"value": res.value, "sigma": res.sigma,  # σ = ∞ → null
                                "identifiable": res.identifiable}), allow_nan=False))
    return 0
