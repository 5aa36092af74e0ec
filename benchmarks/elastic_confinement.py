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
- ``detach_seeds``: A/B = 0.9 on 64×4 to g = 2.0, the rigid wall and μ_c/μ = 10⁴, with
  imperfection seeds 0–4 and seed 0 at an amplitude one part in 10¹² larger: the spread of a
  forward run's detach g over imperfections and round-off, beside the confinements' offset.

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
from jaxgrow.confinement import Confinement, ElasticContactTube, sliding_mesh  # noqa: E402
from jaxgrow.contact_tube import ContactTube  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402

D = 4.0


def axisymmetric():
    rows = []
    for n in ((64, 8), (128, 16)):
        for layers in (None, jg.Layers.inner_layer(0.6, 0.2, 10.0)):
            mesh = jg.annulus_mesh(0.6, *n, interfaces=() if layers is None else layers.radii)
            rigid = jg.ConfinedTube(mesh, layers=layers).grow(1.15, dg=0.05)
            for mu in (1.0, 10.0, 100.0, 1e4):
                t0 = time.perf_counter()
                c = Confinement(mu, D)
                tube = ElasticContactTube(sliding_mesh(0.6, c, *n, layers=layers), c,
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
        mesh = sliding_mesh(ab, c, *n).with_imperfection(amplitude, seed=seed)
        tube = ElasticContactTube(mesh, c)
    t0 = time.perf_counter()
    path = tube.grow(g_max, dg=dg)
    events, phase = tube.events(path)
    row = {"kind": kind, "ab": ab, "mesh": list(n), "mu_confinement": mu, "outer": D,
           "g_max": g_max, "status": str(path.status), "message": path.message,
           "g_last": path.g[-1], "events": events, "phase": phase,
           "dg": dg, "seed": seed, "amplitude": amplitude, "states": len(path.g),
           "newton_iterations": path.newton_iterations,
           "inner_radius": path.inner_radius, "g": path.g,
           "min_groove_angle_deg": path.extra.get("min_groove_angle_deg"),
           "max_wall_gap": path.extra.get("max_wall_gap"),
           "hessian_negative_changes": _inertia_changes(path),
           "wall_time_s": time.perf_counter() - t0}
    print(json.dumps({k: row[k] for k in ("kind", "ab", "mu_confinement", "seed", "amplitude",
                                          "status", "g_last",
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
    """A/B = 0.9, the rigid wall and μ_c/μ = 10⁴ on 128×4 and 256×4 to g = 2.0."""
    rows = []
    for n in ((128, 4), (256, 4)):
        for mu in (None, 1e4):
            rows.append(_run("rigid" if mu is None else "elastic", 0.9, n, 2.0, mu))
            save(rows)
    return rows


def detach_seeds(save):
    """A/B = 0.9 on 64×4 to g = 2.0, the rigid wall and μ_c/μ = 10⁴, imperfection seeds 0–4
    and seed 0 with the amplitude changed by one part in 10¹²: how far a forward run's detach
    g is set by the imperfection and by round-off, against the two confinements' difference."""
    rows = []
    plan = [(s, 0.01) for s in range(5)] + [(0, 0.01 * (1 + 1e-12))]
    for mu in (None, 1e4):
        for seed, amplitude in plan:
            rows.append(_run("rigid" if mu is None else "elastic", 0.9, (64, 4), 2.0, mu,
                             seed=seed, amplitude=amplitude))
            save(rows)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("axisymmetric", "events", "crease_fine", "detach_fine",
                                       "detach_seeds"))
    ap.add_argument("--out", default="benchmarks/results/elastic_confinement.json")
    args = ap.parse_args()
    data = json.load(open(args.out)) if os.path.exists(args.out) and args.only else {}
    def save(name, rows):
        data[name], data["provenance_" + name] = rows, provenance()
        write_json(args.out, data)

    if args.only in (None, "axisymmetric"):
        save("axisymmetric", axisymmetric())
    if args.only in (None, "events"):
        events(lambda rows: save("events", rows))
    if args.only in (None, "crease_fine"):
        crease_fine(lambda rows: save("crease_fine", rows))
    if args.only == "detach_fine":
        detach_fine(lambda rows: save("detach_fine", rows))
    if args.only == "detach_seeds":
        detach_seeds(lambda rows: save("detach_seeds", rows))


if __name__ == "__main__":
    main()
