"""The tube in a frictionless elastic confinement against its closed form and the rigid wall.

Parts (``--only NAME`` runs one):

- ``axisymmetric``: A/B = 0.6 in an annulus 1 ≤ R ≤ D = 4 (``ElasticContactTube`` on
  ``sliding_mesh``; one material, and an inner layer T = 0.2, M = 10), grown to g = 1.15 in
  steps of 0.05 on 64×8 and 128×16: the FE inner radius against
  ``theory.layered_state(..., mu_confinement, D)``, for μ_c/μ = 1, 10, 100, 10⁴; and the
  rigid-wall FE (``ConfinedTube``) on the same tube mesh.
- ``events``: forward runs with self-contact (imperfection 0.01 h, seed 0, dg 0.01) of the
  rigid wall (``ContactTube``) and of the sliding confinement with μ_c/μ = 10⁴ (and 1, 10),
  D = 4: A/B = 0.6 on 64×8 to g = 1.25 (crease), A/B = 0.9 on 64×4 to g = 2.0 (detach). Each
  run's events, phase, Newton iterations and wall time.
- ``crease_fine``: A/B = 0.6 on 64×8 again, the rigid wall and μ_c/μ = 10⁴, in steps of
  0.0025 to g = 1.21: the crease g to a quarter of the step above.
- ``detach_fine``: A/B = 0.9 again, the rigid wall and μ_c/μ = 10⁴, on 128×4 and 256×4 (steps
  of 0.01 to g = 2.0): whether the sliding tube's later detach on 64×4 is the faceting of the
  confinement's inner surface (an n_θ-gon whose chords lie 1 − cos(π/n_θ) inside its vertices,
  1.2e-3 B at 64 cells, about this tube's detach threshold of 1e-3 B), which falls as 1/n_θ².
- ``detach_onset``: A/B = 0.9, the detached branch's fold and Maxwell g
  (:func:`jaxgrow.onset.energy_onset`, volumetric "quad", κ/μ = 10³, the onsets' settings) in
  the rigid wall, seeded from the ring model's lobe at g = 1.2, and in the sliding
  confinement (μ_c/μ = 10⁴; on the coarse mesh also 10², and 10⁴ with the tube–confinement
  barrier's reach d̂_s a quarter of the default), seeded from the rigid wall's first
  branch state with the confinement at rest; on 64×4 and 128×8: the imperfection-free
  counterpart of the forward runs' detach g. ``--only detach_shapes``: both tubes on 64×4
  from that state solved down to g = 1 (each g from the last state), their energies, active
  contacts and how the contact pushes the outer surface (across the confinement's radius as
  well as along it?), and the figure ``elastic_confinement_detached_branch.png``.
- ``gear``: A/B = 0.9, μ_c/μ = 10⁴ at g = 1.1 with the confinement turned by a fraction of a
  cell against the tube, its count the tube's, two more or twice the tube's: whether the
  discrete contact lets the tube turn at no cost, as frictionless contact on a circle does.
- ``detach_seeds``: A/B = 0.9 on 64×4 to g = 2.0, the rigid wall and μ_c/μ = 10⁴, with
  imperfection seeds 0–4 and seed 0 at an amplitude one part in 10¹² larger: the spread of a
  forward run's detach g over imperfections and round-off, beside the confinements' offset.

The sliding confinement has the package's default count of cells around,
``CONFINEMENT_REFINEMENT`` times the tube's n_θ (``sliding_mesh``); with ``--confinement-count
same`` (the tube's n_θ) or ``plus2`` (n_θ + 2) a part's rows go under ``NAME_same`` or
``NAME_plus2``. Each row of the sliding confinement gives its ``confinement_n_theta``.

Results: ``benchmarks/results/elastic_confinement.json`` (machine, versions, command).
Run from the repository root: ``.venv/bin/python benchmarks/elastic_confinement.py``.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402

import jaxgrow as jg  # noqa: E402
from jaxgrow import theory  # noqa: E402
from jaxgrow.confinement import (CONFINEMENT_REFINEMENT, Confinement,  # noqa: E402
                                 ElasticContactTube, sliding_mesh)
from jaxgrow.contact_tube import ContactTube  # noqa: E402
import numpy as np  # noqa: E402

from jaxgrow.check import check_mesh_state  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402
from jaxgrow.tube.contact import ring_nodes  # noqa: E402

D = 4.0
#: the confinement's cells around for a tube of n cells (``--confinement-count``; ``double``
#: is the package's default, ``sliding_mesh``'s doc says what each does)
COUNTS = {"double": lambda n: CONFINEMENT_REFINEMENT * n, "same": lambda n: n,
          "plus2": lambda n: n + 2}
COUNT = "double"
COARSE_ONLY = False
CONFINEMENT_ONLY = False


def _sliding(ab, c, n, **kw):
    return sliding_mesh(ab, c, *n, confinement_n_theta=COUNTS[COUNT](n[0]), **kw)


def axisymmetric():
    rows = []
    for n in ((64, 8), (128, 16)):
        for layers in (None, jg.Layers.inner_layer(0.6, 0.2, 10.0)):
            mesh = jg.annulus_mesh(0.6, *n, interfaces=() if layers is None else layers.radii)
            rigid = jg.ConfinedTube(mesh, layers=layers).grow(1.15, dg=0.05)
            for mu in (1.0, 10.0, 100.0, 1e4):
                t0 = time.perf_counter()
                c = Confinement(mu, D)
                tube = ElasticContactTube(_sliding(0.6, c, n, layers=layers), c,
                                          layers=layers)
                path = tube.grow(1.15, dg=0.05)
                exact = theory.layered_state(1.15, 0.6, layers, tube.initial_gap, mu, D).a
                rows.append({
                    "mesh": list(n), "layers": None if layers is None else layers.describe(),
                    "mu_confinement": mu, "outer": D, "g": 1.15, "status": str(path.status),
                    "inner_radius_fe": path.inner_radius[-1], "inner_radius_closed_form": exact,
                    "relative_error": path.inner_radius[-1] / exact - 1.0,
                    "inner_radius_rigid_fe": rigid.inner_radius[-1],
                    "relative_to_rigid_fe": path.inner_radius[-1] / rigid.inner_radius[-1] - 1.0,
                    "max_gap_to_confinement": max(path.extra["max_wall_gap"][1:]),
                    "newton_iterations": path.newton_iterations,
                    "wall_time_s": time.perf_counter() - t0})
                print(json.dumps({k: rows[-1][k] for k in ("mesh", "mu_confinement",
                                                             "relative_error",
                                                             "relative_to_rigid_fe")}),
                      flush=True)
    return rows


def _inertia_changes(path):
    """[g, count before, count after] for each change of the exact Hessian's number of
    negative eigenvalues between consecutive states (``path.inertia_changes``); None where
    the solver does not reveal it."""
    if not path.extra.get("hessian_negative"):
        return None
    return [[c["g_after"], c["negative_before"], c["negative_after"]]
            for c in path.inertia_changes]


def _run(kind, ab, n, g_max, mu=None, dg=0.01, seed=0, amplitude=0.01):
    mesh = jg.annulus_mesh(ab, *n).with_imperfection(amplitude, seed=seed)
    if kind == "rigid":
        tube = ContactTube(mesh)
    else:
        c = Confinement(mu, D)
        mesh = _sliding(ab, c, n).with_imperfection(amplitude, seed=seed)
        tube = ElasticContactTube(mesh, c)
    t0 = time.perf_counter()
    path = tube.grow(g_max, dg=dg)
    events, phase = tube.events(path)
    wall = float(tube.params.wall_radius) if kind == "rigid" else None
    invalid = [g for g, u in zip(path.g, path.u)
               if not check_mesh_state(mesh, np.asarray(u), wall).valid]
    row = {"kind": kind, "ab": ab, "mesh": list(n), "mu_confinement": mu, "outer": D,
           "g_max": g_max, "status": str(path.status), "message": path.message,
           "g_last": path.g[-1], "events": events, "phase": phase,
           "dg": dg, "seed": seed, "amplitude": amplitude, "states": len(path.g),
           "newton_iterations": path.newton_iterations,
           "inner_radius": path.inner_radius, "g": path.g,
           "min_groove_angle_deg": path.extra.get("min_groove_angle_deg"),
           "max_wall_gap": path.extra.get("max_wall_gap"),
           "hessian_negative_changes": _inertia_changes(path),
           "invalid_states": invalid,
           "confinement_n_theta": COUNTS[COUNT](n[0]) if kind == "elastic" else None,
           "wall_time_s": time.perf_counter() - t0}
    print(json.dumps({k: row[k] for k in ("kind", "ab", "mu_confinement", "seed", "amplitude",
                                          "status", "g_last", "invalid_states",
                                          "events", "phase", "wall_time_s")}), flush=True)
    return row


def events(save):
    """The rigid wall and μ_c/μ = 10⁴ first (both tubes), then the softer confinements;
    ``save(rows)`` after each run."""
    cases = {0.6: ((64, 8), 1.25), 0.9: ((64, 4), 2.0)}
    plan = [(ab, None) for ab in cases] + [(ab, 1e4) for ab in cases] + \
        [(ab, mu) for mu in (10.0, 1.0) for ab in cases]
    rows = []
    for ab, mu in plan:
        rows.append(_run("rigid" if mu is None else "elastic", ab, *cases[ab], mu))
        save(rows)
    return rows


def crease_fine(save):
    """A/B = 0.6, 64×8, the rigid wall and μ_c/μ = 10⁴ with steps of 0.0025 to g = 1.21: the
    crease g to a quarter of the events part's step."""
    rows = []
    for mu in (None, 1e4):
        rows.append(_run("rigid" if mu is None else "elastic", 0.6, (64, 8), 1.21, mu,
                         dg=0.0025))
        save(rows)
    return rows


def detach_fine(save):
    """A/B = 0.9, the rigid wall on 128×4 and 256×4 and μ_c/μ = 10⁴ on 128×4, to g = 2.0 (the
    sliding tube's first load steps on 256×4 take over a thousand Newton iterations each)."""
    rows = []
    for n, mus in (((128, 4), (None, 1e4)), ((256, 4), (None,))):
        for mu in mus:
            if mu is None and CONFINEMENT_ONLY:
                continue
            rows.append(_run("rigid" if mu is None else "elastic", 0.9, n, 2.0, mu))
            save(rows)
    return rows


def detach_onset(save):
    """Fold and Maxwell g of the detached branch, rigid wall against the sliding confinement,
    A/B = 0.9 on 64×4 and 128×8 (the module doc)."""
    from jaxgrow.onset import energy_onset
    from jaxgrow.onset_sequence import ring_start
    from jaxgrow.transfer import MeshState

    ab, g_seed, kw, rows = 0.9, 1.2, {"volumetric": "quad", "kappa": 1e3}, []

    def valid(mesh, y):
        return None if y is None else bool(check_mesh_state(mesh, np.asarray(y), None).valid)

    def row(kind, n, mu, res, dhat_rel=None, mesh=None):
        s = res.summary()
        mesh = jg.annulus_mesh(ab, *n) if mesh is None else mesh
        start = None if res.start_state is None else res.start_state.y
        rows.append({"kind": kind, "ab": ab, "mesh": list(n), "mu_confinement": mu,
                     "outer": D, "contact_dhat_rel": dhat_rel, "g_seed": g_seed, **kw,
                     "status": s["status"],
                     "message": s["message"], "g_fold": s["g_fold"],
                     "g_maxwell": s["g_maxwell"], "continuation_points":
                     res.continuation_points, "wall_lift_last_point": (res.branch.get(
                         "wall_lift") or [None])[-1], "wall_time_s": s["wall_time_s"],
                     "branch": {k: res.branch.get(k) for k in ("g", "delta", "max_distance",
                                                               "wall_lift")},
                     "start_state_valid": valid(mesh, start),
                     "fold_state_valid": valid(mesh, res.fold_state),
                     "confinement_n_theta": COUNTS[COUNT](n[0]) if kind == "elastic"
                     else None})
        print(json.dumps({k: rows[-1][k] for k in ("kind", "mesh", "mu_confinement",
                                                     "status", "g_fold", "g_maxwell",
                                                     "start_state_valid", "fold_state_valid",
                                                     "wall_time_s")}), flush=True)
        save(rows)

    # (μ_c/μ, contact_dhat_rel): the stiff and a soft gel, and the stiff one with a contact
    # barrier of a quarter of the reach
    plan = (((64, 4), ((1e4, 1e-2), (1e2, 1e-2), (1e4, 2.5e-3))), ((128, 8), ((1e4, 1e-2),)))
    if COARSE_ONLY:
        plan = (((64, 4), ((1e4, 1e-2),)),)
    for n, cases in plan:
        start, why = ring_start(ab, g_seed, jg.annulus_mesh(ab, *n))
        if start is None:
            raise RuntimeError(why)
        rigid = energy_onset(ab, "detach", 2.0, n_theta=n[0], n_r=n[1], start=start, **kw)
        row("rigid", n, None, rigid)
        if rigid.start_state is None:
            continue
        for mu, dhat_rel in cases:
            c = Confinement(mu, D)
            tube = ElasticContactTube(_sliding(ab, c, n), c, contact_dhat_rel=dhat_rel,
                                      **kw)
            y = tube.state_of_tube(rigid.start_state.y)
            res = energy_onset(ab, "detach", 2.0, tube=tube,
                               start=MeshState.from_mesh(tube.mesh, y, rigid.start_state.g))
            row("elastic", n, mu, res, dhat_rel, tube.mesh)
    return rows


def _contact_traction(tube, y, g, x, nt, nr):
    """How the contact pushes the tube's outer surface: at equilibrium the contact force on
    each outer node is minus the elastic one, split into the part along the confinement's
    radius (about its centre) and across it. Frictionless contact on a circle pushes along
    the radius; ``tangential_ratio`` = Σ|f_t| / Σ|f_n| over the outer nodes."""
    import jax
    import numpy as np

    import dataclasses

    growth = tube.growth(g)
    elastic = dataclasses.replace(tube.params, wall_stiffness=0.0 * tube.params.wall_stiffness)
    f = np.asarray(jax.grad(lambda q: tube.energy(q, elastic, growth))(y)).reshape(-1, 2)
    outer = slice(nr * nt, (nr + 1) * nt)
    sliding = isinstance(tube, ElasticContactTube)
    centre = x[ring_nodes(tube.mesh, tube.confinement_ring)].mean(0) if sliding else 0.0
    r = x[outer] - centre
    e_r = r / np.linalg.norm(r, axis=1)[:, None]
    f_n = np.sum(f[outer] * e_r, 1)
    f_t = f[outer, 0] * -e_r[:, 1] + f[outer, 1] * e_r[:, 0]
    return {"contact_normal_force": float(np.sum(np.abs(f_n))),
            "tangential_ratio": float(np.sum(np.abs(f_t)) / max(np.sum(np.abs(f_n)), 1e-300))}


def detach_shapes(save, figure):
    """The rigid wall's and the sliding confinement's (μ_c/μ = 10⁴) detached states on 64×4
    from g = 1.2 down to 1: energy, largest gap, active contacts; the figure of their shapes."""
    import jax.numpy as jnp
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from jaxgrow.onset import total_energy
    from jaxgrow.onset_sequence import ring_start
    from jaxgrow.solvers.newton import NewtonStatus

    ab, n, kw = 0.9, (64, 4), {"volumetric": "quad", "kappa": 1e3}
    mesh = jg.annulus_mesh(ab, *n)
    start, why = ring_start(ab, 1.2, mesh)
    c = Confinement(1e4, D)
    rigid = ContactTube(mesh, **kw)
    gel = ElasticContactTube(_sliding(ab, c, n), c, **kw)
    st, _, _ = rigid.solve_contact(jnp.asarray(start.y), g=1.2)
    ys = {"rigid": st.y, "elastic": jnp.asarray(gel.state_of_tube(st.y))}
    tubes = {"rigid": rigid, "elastic": gel}
    gs = (1.2, 1.15, 1.1, 1.07, 1.05, 1.04, 1.02, 1.0)
    fig, axes = plt.subplots(2, len(gs), figsize=(2.2 * len(gs), 4.6))
    rows, nt = [], n[0]
    t = np.linspace(0.0, 2.0 * np.pi, 361)
    for j, g in enumerate(gs):
        for i, kind in enumerate(("rigid", "elastic")):
            tube = tubes[kind]
            st, _, _ = tube.solve_contact(ys[kind], g=g)
            ys[kind] = st.y
            rec = tube.contact_record(st.y, tube.build_contact(st.y))
            x = np.asarray(tube.params.X) + np.asarray(st.y).reshape(-1, 2)
            rows.append({"kind": kind, "g": g, "status": NewtonStatus(int(st.status)).name,
                         "newton_iterations": int(st.iteration),
                         "energy": total_energy(tube, st.y, g), **rec,
                         **_contact_traction(tube, st.y, g, x, nt, n[1])})
            ax = axes[i, j]
            for k, style in ((0, "C0-"), (n[1], "C3-")):
                ring = x[k * nt:(k + 1) * nt]
                ax.plot(*np.vstack([ring, ring[:1]]).T, style, lw=0.8)
            if kind == "elastic":
                ring = x[(n[1] + 1) * nt:(n[1] + 2) * nt]
                ax.plot(*np.vstack([ring, ring[:1]]).T, "k-", lw=0.6)
            else:
                ax.plot(np.cos(t), np.sin(t), "k-", lw=0.6)
            ax.set_aspect("equal")
            ax.set_axis_off()
            ax.set_title(f"g = {g:g}\nE = {rows[-1]['energy']:.4f} μB²", fontsize=8)
        save(rows)
    axes[0, 0].text(-1.3, 0.0, "rigid wall", rotation=90, va="center", fontsize=9)
    axes[1, 0].text(-1.3, 0.0, "gel, μc/μ = 10⁴", rotation=90, va="center", fontsize=9)
    fig.suptitle("A/B = 0.9, 64×4: the detached state solved down in g from the ring "
                 "model's lobe at g = 1.2 (inner surface blue, outer red)", fontsize=9)
    fig.savefig(figure, dpi=110, bbox_inches="tight")
    return rows


def gear(save):
    """A/B = 0.9, μ_c/μ = 10⁴, grown to g = 1.1 (steps of 0.05, no imperfection) with the
    confinement's reference turned by 0, ¼ and ½ of a tube cell against the tube's, for a
    confinement of the tube's count and of two cells more, on 64×4 and 128×4: on a circle a
    frictionless contact makes the equilibrium energy independent of the turn."""
    import dataclasses

    from jaxgrow.onset import total_energy

    rows, c = [], Confinement(1e4, D)
    for n in ((64, 4), (128, 4)):
        for count in (COUNTS[k](n[0]) for k in ("same", "plus2", "double")):
            base = sliding_mesh(0.9, c, *n, confinement_n_theta=count)
            n_tube = (n[1] + 1) * n[0]
            for turn in (0.0, 0.25, 0.5):
                q = turn * 2 * np.pi / n[0]
                nodes = base.nodes.copy()
                nodes[n_tube:] = nodes[n_tube:] @ np.array([[np.cos(q), np.sin(q)],
                                                            [-np.sin(q), np.cos(q)]])
                tube = ElasticContactTube(dataclasses.replace(base, nodes=nodes), c)
                t0 = time.perf_counter()
                path = tube.grow(1.1, dg=0.05)
                y = np.asarray(path.u[-1])
                gaps = tube.confinement_gaps(y)
                rows.append({"mesh": list(n), "confinement_n_theta": count,
                             "turn_cells": turn, "g": 1.1, "status": str(path.status),
                             "energy": total_energy(tube, y, 1.1),
                             "inner_radius": path.inner_radius[-1],
                             "inner_radius_theory": path.inner_radius_theory[-1],
                             "confinement_gap_min": float(gaps.min()),
                             "confinement_gap_max": float(gaps.max()),
                             "valid": bool(check_mesh_state(tube.mesh, y, None).valid),
                             "wall_time_s": time.perf_counter() - t0})
                print(json.dumps(rows[-1]), flush=True)
                save(rows)
    return rows


def detach_seeds(save):
    """A/B = 0.9 on 64×4 to g = 2.0, the rigid wall and μ_c/μ = 10⁴, imperfection seeds 0–4
    and seed 0 with the amplitude changed by one part in 10¹²: how far a forward run's detach
    g is set by the imperfection and by round-off, against the two confinements' difference."""
    rows = []
    plan = [(s, 0.01) for s in range(5)] + [(0, 0.01 * (1 + 1e-12))]
    for mu in ((1e4,) if CONFINEMENT_ONLY else (None, 1e4)):
        for seed, amplitude in plan:
            rows.append(_run("rigid" if mu is None else "elastic", 0.9, (64, 4), 2.0, mu,
                             seed=seed, amplitude=amplitude))
            save(rows)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("axisymmetric", "events", "crease_fine", "detach_fine",
                                       "detach_onset", "detach_shapes", "detach_seeds",
                                       "gear"))
    ap.add_argument("--out", default="benchmarks/results/elastic_confinement.json")
    ap.add_argument("--confinement-count", choices=tuple(COUNTS), default="double",
                    help="the confinement's cells around: twice the tube's (the package's "
                         "default), the tube's, or two more")
    ap.add_argument("--coarse-only", action="store_true",
                    help="detach_onset: the stiff confinement on 64x4 only")
    ap.add_argument("--confinement-only", action="store_true",
                    help="detach_seeds, detach_fine: run the confinement only, and keep the "
                         "rigid wall's rows of the results file (they do not depend on the "
                         "confinement's count)")
    args = ap.parse_args()
    global COUNT, COARSE_ONLY, CONFINEMENT_ONLY
    COUNT, COARSE_ONLY = args.confinement_count, args.coarse_only
    CONFINEMENT_ONLY = args.confinement_only
    data = json.load(open(args.out)) if os.path.exists(args.out) and args.only else {}
    rigid_rows = {}  # part name -> (rows, provenance) of the rigid wall kept from the file

    def save(name, rows):
        base, prov = name, provenance()
        if COUNT != "double" and name != "gear":
            name += f"_{COUNT}"
        if CONFINEMENT_ONLY:
            if name not in rigid_rows:
                kept = next((k for k in (name, base, base + "_same", base + "_plus2")
                             if any(r["kind"] == "rigid" for r in data.get(k, ()))), None)
                rigid_rows[name] = ([], None) if kept is None else (
                    [r for r in data[kept] if r["kind"] == "rigid"],
                    {"from": kept, **data["provenance_" + kept]})
            kept_rows, kept_prov = rigid_rows[name]
            rows = kept_rows + [r for r in rows if r["kind"] != "rigid"]
            if kept_prov is not None:
                prov = {**prov, "rigid_wall_rows": kept_prov}
        data[name], data["provenance_" + name] = rows, prov
        write_json(args.out, data)

    if args.only in (None, "axisymmetric"):
        save("axisymmetric", axisymmetric())
    if args.only in (None, "events"):
        events(lambda rows: save("events", rows))
    if args.only in (None, "crease_fine"):
        crease_fine(lambda rows: save("crease_fine", rows))
    if args.only == "detach_fine":
        detach_fine(lambda rows: save("detach_fine", rows))
    if args.only == "detach_onset":
        detach_onset(lambda rows: save("detach_onset", rows))
    if args.only == "detach_shapes":
        detach_shapes(lambda rows: save("detach_shapes", rows), os.path.join(
            os.path.dirname(args.out), "elastic_confinement_detached_branch.png"))
    if args.only == "detach_seeds":
        detach_seeds(lambda rows: save("detach_seeds", rows))
    if args.only == "gear":
        gear(lambda rows: save("gear", rows))


if __name__ == "__main__":
    main()
