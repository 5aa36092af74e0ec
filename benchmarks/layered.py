"""Layered tubes: the finite-element solution against the closed form and the 1D calculation.

Writes ``benchmarks/results/layered.json``:

- ``axisymmetric``: A/B = 0.6, an inner layer of thickness fraction T = 0.2 and modulus ratio
  M = μ_inner/μ_outer = 10, both layers growing or only the inner one; the FE inner radius at
  g = 1.15 (64×8 and 128×16) against :func:`jaxgrow.theory.layered_state`.
- ``confinement``: the tube bonded in an elastic annulus B ≤ R ≤ D = 4 (one material, and
  T = 0.2, M = 10), μ_c/μ ∈ {1, 10⁴}: the FE inner radius at g = 1.15 against the compliant
  closed form, and for μ_c/μ = 10⁴ against the rigid wall's FE on the same tube mesh
  (``--only confinement``); ``confinement_events``: a crease run (A/B 0.6, 64×8, imperfection
  0.01 h) in the rigid wall and in a bonded confinement of μ_c/μ = 10⁴.
- ``rotation``: the second-order energy of a rigid rotation in the 1D calculation, interior
  and wall parts (they must cancel on a frictionless circular wall).
- ``single_layer_limit``: the 1D onset of a layered tube with M = 1 (both layers growing)
  against the single-layer one.
- ``convergence``: one thin-layer case (A/B 0.6, T = 0.1, M = 3) on 128×16 (4 and 8 cells
  across the layer), 256×16 and 256×32.
- ``fold``: a forward run past wrinkling (A/B 0.7, T = 0.1, M = 30, 256×16, imperfection
  0.005 h, self-contact) to g = 1.2: the fold count of every state against the 1D mode, and
  every state through the independent checker (``--only fold``, not in the default list;
  written to ``layered_fold.json``).
- ``fold_closure``: the same tube on 160×8 with the volumetric term per quad, steps of 0.01,
  on toward lumen closure until three states after the folds' flanks first touch (self-contact
  of the inner surface) or g = 1.38 (``--only fold_closure``; ``layered_fold_closure.json``).
- ``wrinkling``: per mesh ("256x16": ``--n-theta 256 --n-r 16``), FE (the scan starts at
  80 % of the 1D onset's g − 1) against 1D wrinkling onsets for A/B ∈ {0.6, 0.7},
  T ∈ {0.1, 0.3}, M ∈ {3, 30}, both growth cases; the FE mode against the 1D flat minimum
  (modes whose onset lies within 0.1 % of the smallest).

    .venv/bin/python benchmarks/layered.py [--only axisymmetric,rotation,single_layer_limit,convergence,wrinkling]
        [--out benchmarks/results/layered.json] [--n-theta 128 --n-r 16]

Each part is written as soon as it is done (``--only`` keeps the other parts of the file).
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import argparse  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from jaxgrow import theory, wrinkling  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402
from jaxgrow.layers import Layers  # noqa: E402
from jaxgrow.mesh import annulus_mesh  # noqa: E402
from jaxgrow.model import ConfinedTube  # noqa: E402
from jaxgrow.stability import stability_report  # noqa: E402


def axisymmetric():
    out = []
    for grow in ("both", "inner"):
        layers = Layers.inner_layer(0.6, 0.2, 10.0, grow)
        exact = theory.layered_state(1.15, 0.6, layers)
        for n_theta, n_r in ((64, 8), (128, 16)):
            t0 = time.perf_counter()
            mesh = annulus_mesh(0.6, n_theta, n_r, interfaces=layers.radii)
            path = ConfinedTube(mesh, layers=layers).grow(1.15, dg=0.05)
            x = mesh.nodes + np.asarray(path.u[-1])
            a_fe = float(np.mean(np.linalg.norm(x[mesh.inner_nodes], axis=1)))
            out.append({"grow": grow, "ab": 0.6, "thickness": 0.2, "mu_ratio": 10.0,
                        "g": 1.15, "n_theta": n_theta, "n_r": n_r, "status": path.status,
                        "inner_radius_fe": a_fe, "inner_radius_closed_form": exact.a,
                        "relative_error": a_fe / exact.a - 1.0,
                        "contact_pressure_closed_form": exact.pressure,
                        "wall_time_s": time.perf_counter() - t0})
            print(out[-1], flush=True)
    return out


def confinement():
    """The tube bonded in an elastic annulus (D = 4): FE against the compliant closed form, and
    a stiff one (μ_c/μ = 10⁴) against the rigid wall's FE on the same tube mesh."""
    from jaxgrow.confinement import BondedTube, Confinement, confined_mesh

    out = []
    for mu_c, lay in itertools.product((1.0, 1e4), (None, (0.2, 10.0))):
        layers = None if lay is None else Layers.inner_layer(0.6, *lay)
        c = Confinement(mu_c, 4.0)
        exact = theory.layered_state(1.15, 0.6, layers, 0.0, mu_c, 4.0)
        rigid_exact = theory.layered_state(1.15, 0.6, layers)
        for n_theta, n_r in ((64, 8), (128, 16)):
            t0 = time.perf_counter()
            mesh = confined_mesh(0.6, c, n_theta, n_r, layers=layers)
            path = BondedTube(mesh, c, layers=layers).grow(1.15, dg=0.05)
            row = {"mu_confinement": mu_c, "outer": 4.0, "ab": 0.6, "g": 1.15,
                   "layers": None if layers is None else {"thickness": lay[0],
                                                          "mu_ratio": lay[1]},
                   "n_theta": n_theta, "n_r": n_r, "confinement_cells": c.radial_cells(n_theta),
                   "status": path.status, "inner_radius_fe": path.inner_radius[-1],
                   "inner_radius_closed_form": exact.a,
                   "relative_error": path.inner_radius[-1] / exact.a - 1.0,
                   "inner_radius_rigid_closed_form": rigid_exact.a,
                   "newton_iterations": path.newton_iterations[1:],
                   "wall_time_s": time.perf_counter() - t0}
            if mu_c >= 1e4:
                imesh = annulus_mesh(0.6, n_theta, n_r, interfaces=() if layers is None
                                     else layers.radii)
                rigid = ConfinedTube(imesh, layers=layers).grow(1.15, dg=0.05)
                row["inner_radius_rigid_fe"] = rigid.inner_radius[-1]
                row["relative_to_rigid_fe"] = path.inner_radius[-1] / rigid.inner_radius[-1] - 1
            out.append(row)
            print(row, flush=True)
    return out


def confinement_events(n_theta=64, n_r=8):
    """A/B 0.6, imperfection 0.01 h (seed 0), self-contact, dg = 0.01 until the crease's flanks
    touch: the rigid wall's events against a bonded confinement of μ_c/μ = 10⁴ (D = 4)."""
    from jaxgrow.confinement import BondedContactTube, Confinement, confined_mesh
    from jaxgrow.contact_tube import ContactTube

    def stop(path):
        return "lumen contact" if path.extra["active_inner_contacts"][-1] > 0 else None

    out = {}
    c = Confinement(1e4, 4.0)
    for name in ("rigid", "bonded_1e4"):
        t0 = time.perf_counter()
        if name == "rigid":
            tube = ContactTube(annulus_mesh(0.6, n_theta, n_r).with_imperfection(0.01, seed=0))
        else:
            tube = BondedContactTube(confined_mesh(0.6, c, n_theta, n_r)
                                     .with_imperfection(0.01, seed=0), c)
        path = tube.grow(1.3, dg=0.01, stop=stop)
        events, phase = tube.events(path)
        out[name] = {"n_theta": n_theta, "n_r": n_r, "status": path.status,
                     "message": path.message, "events": events, "phase": phase,
                     "g_last": path.g[-1],
                     "median_newton_iterations": float(np.median(path.newton_iterations[1:])),
                     "wall_time_s": time.perf_counter() - t0}
        print(name, out[name], flush=True)
    return out


def rotation():
    cases = []
    for ab, layers, gap in ((0.6, None, 0.0), (0.6, Layers.inner_layer(0.6, 0.2, 10.0), 0.0),
                            (0.7, Layers.inner_layer(0.7, 0.1, 30.0, "inner"), 0.0),
                            (0.6, None, 0.5)):
        g = 1.15 if gap == 0 else 1.35
        interior, wall = wrinkling.rotation_energy(g, ab, gap, layers)
        cases.append({"ab": ab, "gap": gap, "g": g,
                      "layers": None if layers is None else layers.describe(),
                      "interior": interior, "wall": wall,
                      "relative_sum": (interior + wall) / abs(wall)})
    return cases


def single_layer_limit():
    g1, n1, _ = wrinkling.wrinkling_onset(0.6, n_max=20)
    out = {"single": {"g_w": g1, "mode": n1}, "layered_mu_1": []}
    for T in (0.1, 0.3, 0.7):
        g, n, _ = wrinkling.wrinkling_onset(0.6, n_max=20, layers=Layers.inner_layer(0.6, T, 1.0))
        out["layered_mu_1"].append({"thickness": T, "g_w": g, "mode": n, "difference": g - g1})
    return out


def convergence():
    """A/B 0.6, T = 0.1, M = 3, both growing: the FE onset on four meshes (the first with the
    inner layer's 4 default cells, the second with 8), against the 1D onset."""
    import functools

    import jaxgrow.stability as stab

    layers = Layers.inner_layer(0.6, 0.1, 3.0)
    g_ode, n_ode, _ = wrinkling.wrinkling_onset(0.6, n_max=60, layers=layers)
    rows = []
    for n_theta, n_r, cells in ((128, 16, 4), (128, 16, 8), (256, 16, 4), (256, 32, 4)):
        t0 = time.perf_counter()
        mesh_fn = stab.annulus_mesh
        stab.annulus_mesh = functools.partial(mesh_fn, min_layer_cells=cells)
        try:
            fe = stab.fe_wrinkling(0.6, n_theta=n_theta, n_r=n_r, layers=layers, g_start=1.07)
        finally:
            stab.annulus_mesh = mesh_fn
        rows.append({"n_theta": n_theta, "n_r": n_r, "min_layer_cells": cells,
                     "g_w": fe["g_w"], "mode": fe["mode"], "fe_over_ode_minus_1": fe["g_w"] / g_ode - 1,
                     "wall_time_s": time.perf_counter() - t0})
        print(rows[-1], flush=True)
    return {"ab": 0.6, "thickness": 0.1, "mu_ratio": 3.0, "grow": "both", "g_w_ode": g_ode,
            "mode_ode": n_ode, "meshes": rows}


def fold_count(mesh, u):
    """Dominant Fourier mode of the deformed inner radius r(Θ) (the number of folds), and the
    three strongest modes with their amplitudes relative to the first."""
    x = mesh.nodes + np.asarray(u).reshape(-1, 2)
    inner = np.asarray(mesh.inner_nodes)
    th = np.arctan2(mesh.nodes[inner, 1], mesh.nodes[inner, 0])
    r = np.linalg.norm(x[inner][np.argsort(th)], axis=1)
    spec = np.abs(np.fft.rfft(r - r.mean()))
    top = np.argsort(spec[1:])[::-1][:3] + 1
    return int(top[0]), [[int(k), float(spec[k] / spec[top[0]])] for k in top]


def fold(g_max=1.2, dg=0.005, n_theta=256, n_r=16, volumetric="element", stop_after_contact=None):
    """A/B 0.7, T = 0.1, M = 30, both growing, imperfection 0.005 h (seed 0), self-contact: the
    fold count along the path against the 1D mode and its flat minimum; every accepted state
    through the independent checker. With ``stop_after_contact`` k, the run ends k states after
    the first one with self-contact of the inner surface (the folds' flanks touching)."""
    from jaxgrow.check import check_mesh_state
    from jaxgrow.contact_tube import ContactTube
    from jaxgrow.folds import fold_shape

    layers = Layers.inner_layer(0.7, 0.1, 30.0)
    g_ode, n_ode, table = wrinkling.wrinkling_onset(0.7, n_max=40, layers=layers)
    flat = sorted(n for n, g in table.items() if g is not None and g <= g_ode * (1 + 1e-3))
    mesh = annulus_mesh(0.7, n_theta, n_r, interfaces=layers.radii).with_imperfection(0.005, seed=0)

    def stop(path):
        touching = np.nonzero(np.asarray(path.extra["active_inner_contacts"]) > 0)[0]
        if stop_after_contact is not None and touching.size \
                and len(path.g) - 1 - touching[0] >= stop_after_contact:
            return f"{stop_after_contact} states after the folds' flanks first touched"
        return None

    t0 = time.perf_counter()
    tube = ContactTube(mesh, layers=layers, volumetric=volumetric)
    path = tube.grow(g_max, dg=dg, progress=lambda s: print(s, flush=True), stop=stop)
    events, phase = tube.events(path)
    states = []
    for k, (g, u) in enumerate(zip(path.g, path.u)):
        chk = check_mesh_state(mesh, u, float(tube.params.wall_radius))
        n, top = fold_count(mesh, u)
        shape = fold_shape(mesh.nodes, mesh.inner_nodes, u, 0.7)
        states.append({"g": g, "folds": n, "modes": top, "ridges": shape.folds,
                       "deep_ridges": shape.deep_folds, "depth_over_h": shape.depth,
                       "valid": bool(chk.valid),
                       "newton_iterations": path.newton_iterations[k],
                       "self_contacts_inner": int(path.extra["active_inner_contacts"][k]),
                       "min_groove_angle_deg": path.extra["min_groove_angle_deg"][k]})
    return {"ab": 0.7, "thickness": 0.1, "mu_ratio": 30.0, "grow": "both", "imperfection": 0.005,
            "seed": 0, "n_theta": n_theta, "n_r": n_r, "volumetric": volumetric, "dg": dg,
            "g_w_ode": g_ode, "mode_ode": n_ode,
            "ode_flat_minimum": flat, "status": str(path.status), "message": path.message,
            "events": events, "phase": phase, "all_valid": all(s["valid"] for s in states),
            "states": states, "wall_time_s": time.perf_counter() - t0}


def wrinkling_grid(n_theta, n_r, done):
    rows = list(done)
    have = {(r["ab"], r["thickness"], r["mu_ratio"], r["grow"]) for r in rows}
    cases = [(ab, T, M, grow) for grow in ("both", "inner") for ab, T, M in
             itertools.product((0.6, 0.7), (0.1, 0.3), (3.0, 30.0))]
    for ab, T, M, grow in cases:
        if (ab, T, M, grow) in have:
            continue
        layers = Layers.inner_layer(ab, T, M, grow)
        t0 = time.perf_counter()
        try:
            g_ode, _, _ = wrinkling.wrinkling_onset(ab, n_max=60, layers=layers)
            # the FE scan starts at 80 % of the 1D onset's growth strain, reached by a plain
            # growth path (the onset lies above it wherever the FE and the 1D calculation agree
            # to better than 20 % of g − 1)
            rep = stability_report(ab, n_theta=n_theta, n_r=n_r, n_max=60, layers=layers,
                                   g_start=1.0 + 0.8 * (g_ode - 1.0))
            row = {k: rep[k] for k in ("g_w", "mode", "g_w_ode", "mode_ode",
                                       "relative_difference", "ode_modes_within_0.1_percent")}
            row["mode_in_flat_minimum"] = rep["mode"] in rep["ode_modes_within_0.1_percent"]
        except RuntimeError as exc:
            row = {"error": str(exc)}
        row.update({"ab": ab, "thickness": T, "mu_ratio": M, "grow": grow, "n_theta": n_theta,
                    "n_r": n_r, "wall_time_s": time.perf_counter() - t0})
        rows.append(row)
        print(row, flush=True)
        yield rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="axisymmetric,rotation,single_layer_limit,convergence,"
                    "wrinkling")
    ap.add_argument("--fold-out", default="benchmarks/results/layered_fold.json",
                    help="where --only fold writes (its own file: a long run)")
    ap.add_argument("--closure-out", default="benchmarks/results/layered_fold_closure.json",
                    help="where --only fold_closure writes (its own file: a long run)")
    ap.add_argument("--out", default="benchmarks/results/layered.json")
    ap.add_argument("--n-theta", type=int, default=128)
    ap.add_argument("--n-r", type=int, default=16)
    args = ap.parse_args()
    parts = args.only.split(",")
    data = {}
    if os.path.exists(args.out):
        with open(args.out) as fh:
            data = json.load(fh)
    data["provenance"] = provenance()
    data.setdefault("commands", {})
    for part in parts:
        name = f"wrinkling/{args.n_theta}x{args.n_r}" if part == "wrinkling" else part
        data["commands"][name] = " ".join(["benchmarks/layered.py", *sys.argv[1:]])

    def save():
        write_json(args.out, data)

    for name, fn in (("axisymmetric", axisymmetric), ("confinement", confinement),
                     ("confinement_events", confinement_events),
                     ("rotation", rotation),
                     ("single_layer_limit", single_layer_limit), ("convergence", convergence)):
        if name in parts:
            data[name] = fn()
            save()
    if "fold" in parts:
        write_json(args.fold_out, {"provenance": provenance(),
                                   "command": "benchmarks/layered.py --only fold", **fold()})
    if "fold_closure" in parts:
        write_json(args.closure_out, {
            "provenance": provenance(), "command": "benchmarks/layered.py --only fold_closure",
            **fold(g_max=1.38, dg=0.01, n_theta=160, n_r=8, volumetric="quad",
                   stop_after_contact=3)})
    if "wrinkling" in parts:
        key = f"{args.n_theta}x{args.n_r}"
        grids = data.setdefault("wrinkling", {})
        done = [r for r in grids.get(key, []) if "error" not in r]
        for rows in wrinkling_grid(args.n_theta, args.n_r, done):
            grids[key] = rows
            save()


if __name__ == "__main__":
    main()
