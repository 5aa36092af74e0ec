"""``jaxgrow infer``: estimate growth from an observed inner contour.

FILE is a CSV of contour points (two columns x, y in units of B; one header line allowed), a
``summary.json`` of ``jaxgrow grow`` (its ``final.vtu`` beside it gives the contour; otherwise the
last ``inner_radius``), or a VTU from ``jaxgrow grow`` (inner boundary loop of the deformed mesh).
Writes ``DIR/estimate.json`` (value, σ, identifiability, loss history) and ``DIR/fit.png``.
Bad input: one-line error naming the problem, exit code 2, nothing written.
"""

from __future__ import annotations

import json
import os

import numpy as np

from .common import UsageError, check_out, number

__all__ = ["add_parser", "run", "read_observation"]


def add_parser(subparsers):
    p = subparsers.add_parser("infer", help="estimate growth from an observed inner contour")
    p.add_argument("--observed", required=True, help="CSV of contour points, summary.json or VTU")
    p.add_argument("--params", default="uniform",
                   help="uniform | anisotropic | radial:K | fourier:K (default uniform)")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--ab", type=number(), help="A/B of the tube (required for a CSV)")
    p.add_argument("--gap", type=number(), default=0.0, help="initial gap δ/h (default 0)")
    p.add_argument("--noise", type=number(), default=1e-3, help="σ of the contour points, units of B (default 1e-3)")
    p.add_argument("--n-theta", type=number(int), default=64, help="fit mesh cells around (default 64)")
    p.add_argument("--n-r", type=number(int), default=8, help="fit mesh cells through the wall (default 8)")
    p.add_argument("--method", choices=("lbfgs", "adam"), default="lbfgs")
    p.add_argument("--max-steps", type=number(int), default=40)
    p.add_argument("--contour-refine", type=number(int), default=4,
                   help="model contour: trigonometric interpolant of the inner nodes, this many "
                        "times finer (default 4; 1 = their polygon, for creased contours)")
    p.set_defaults(func=run)
    return p


def _inner_loop_from_vtu(path):
    from ..io import read_vtu

    X, u, tri, _ = read_vtu(path)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    uniq, cnt = np.unique(edges, axis=0, return_counts=True)
    bnd = uniq[cnt == 1]
    nodes = np.unique(bnd)
    R = np.linalg.norm(X[nodes], axis=1)
    inner = nodes[R < 0.5 * (R.min() + R.max())]
    ab = float(R.min())
    return (X + u)[inner], ab


def _read_summary(path):
    try:
        with open(path) as fh:
            s = json.load(fh)
        ab_file = float(s["parameters"]["ab"])
        vtu = os.path.join(os.path.dirname(path), "final.vtu")
        if os.path.isfile(vtu):
            return _inner_loop_from_vtu(vtu)[0], None, ab_file
        r = [v for v in s["inner_radius"] if v is not None]
        if not r:
            raise ValueError("no inner_radius values")
        return None, float(r[-1]), ab_file
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UsageError(f"--observed: not a jaxgrow summary.json: {exc}") from None


def _read_csv(path, ab):
    try:
        with open(path) as fh:
            lines = [ln.strip() for ln in fh if ln.strip()]
        if lines and not lines[0].replace(",", "").replace(".", "").replace("-", "").replace("e", "").replace("+", "").replace(" ", "").isdigit():
            lines = lines[1:]  # header
        rows = [ln.split(",") for ln in lines]
        if rows and any(len(r) != 2 for r in rows):
            raise UsageError(f"--observed: contour: need 2 columns (x, y); got {max(len(r) for r in rows)}")
        pts = np.array([[float(a), float(b)] for a, b in rows]) if rows else np.zeros((0, 2))
    except ValueError as exc:
        raise UsageError(f"--observed: contour: values are not numbers ({exc})") from None
    if ab is None:
        raise UsageError("--ab is required with a CSV contour")
    return pts, None, ab


def read_observation(path, ab=None):
    """(contour (M, 2) or None, inner_radius or None, ab) from FILE; UsageError naming the problem."""
    if not os.path.isfile(path):
        raise UsageError(f"--observed: no such file: {path!r}")
    low = path.lower()
    if low.endswith(".vtu"):
        try:
            pts, ab_file = _inner_loop_from_vtu(path)
        except Exception as exc:  # noqa: BLE001
            raise UsageError(f"--observed: cannot read VTU {path!r}: {exc}") from None
        return pts, None, ab_file
    if low.endswith(".json"):
        return _read_summary(path)
    return _read_csv(path, ab)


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


def run(args) -> int:
    from ..growth_fields import parse_field
    from ..inverse import InverseProblem, Observation, fit
    from ..io import provenance, write_json
    from ..mesh import annulus_mesh
    from ..model import ConfinedTube

    check_out(args.out)
    try:
        field = parse_field(args.params)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    contour, radius, ab = read_observation(args.observed, args.ab)
    if not 0.0 < ab < 1.0:
        raise UsageError(f"--ab must lie in (0, 1); got {ab}")
    if args.noise <= 0:
        raise UsageError(f"--noise must be > 0; got {args.noise}")
    try:
        obs = Observation(contour=contour, inner_radius=radius, noise=args.noise)
    except ValueError as exc:
        raise UsageError(f"--observed: {exc}") from None

    tube = ConfinedTube(annulus_mesh(ab, args.n_theta, args.n_r), gap=args.gap)
    if not 1 <= args.contour_refine <= 16:
        raise UsageError(f"--contour-refine must be in [1, 16]; got {args.contour_refine}")
    prob = InverseProblem(tube, field, obs, contour_refine=args.contour_refine)
    res = fit(prob, method=args.method, max_steps=args.max_steps, warn=False)
    os.makedirs(args.out, exist_ok=True)
    out = res.as_dict()
    out.update(params=field.spec, observed=args.observed, ab=ab, gap=args.gap,
               mesh={"n_theta": args.n_theta, "n_r": args.n_r},
               contour_refine=args.contour_refine, provenance=provenance())
    out.pop("cov_theta", None)
    write_json(os.path.join(args.out, "estimate.json"), out)
    _fit_figure(prob, res, obs, contour, os.path.join(args.out, "fit.png"))
    for d in res.non_identifiable:
        print(f"jaxgrow infer: warning: not identifiable: {d['combination']}")
    print(json.dumps({"value": res.value, "sigma": res.sigma, "identifiable": res.identifiable}))
    return 0
