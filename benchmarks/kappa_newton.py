"""How the volumetric stiffness κ/μ and where the volumetric term lives set the cost of a
creased load step.

One growth path per (κ/μ, volumetric) with self-contact: A/B = 0.6, a random 0.01 h
imperfection (seed 0), steps of 0.01 from g = 1 to ``--g-max`` on an ``--mesh`` mesh. For each
it records the Newton iterations of every accepted step, their median after the first crease
(the path's ``crease`` event), the crease g, the smallest groove angle at the end, and the
wall time. ``volumetric``: "element" (κ/2 (ln J)² per triangle) or "quad" (on each quad's
mean J, :func:`jaxgrow.energy.quad_energy_u`).

    .venv/bin/python benchmarks/kappa_newton.py [--mesh 64x8] [--kappa 1e2,3e2,1e3,3e3,3e4]
        [--volumetric element,quad] [--g-max 1.24] [--out benchmarks/results/kappa_newton.json]

Rows are merged into ``--out`` one by one (a rerun replaces the rows it computes).
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

from jaxgrow.contact_tube import ContactTube  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402
from jaxgrow.mesh import annulus_mesh  # noqa: E402


def run_one(ab, n_theta, n_r, kappa, volumetric, g_max, say):
    mesh = annulus_mesh(ab, n_theta, n_r).with_imperfection(0.01, seed=0)
    tube = ContactTube(mesh, kappa=kappa, volumetric=volumetric)
    t0 = time.perf_counter()
    path = tube.grow(g_max, dg=0.01)
    wall = time.perf_counter() - t0
    events, phase = tube.events(path)
    g = [round(v, 6) for v in path.g]
    its = [int(k) for k in path.newton_iterations]
    crease = events.get("crease")
    after = [k for gg, k in zip(g, its) if crease is not None and gg > crease + 1e-9]
    row = {"kappa_over_mu": kappa, "volumetric": volumetric, "status": path.status,
           "message": path.message, "events": events, "phase": phase, "g": g, "newton_iterations": its,
           "median_iterations_after_crease": statistics.median(after) if after else None,
           "steps_after_crease": len(after),
           "min_groove_angle_deg_at_end": path.extra["min_groove_angle_deg"][-1],
           "cutbacks": int(path.cutbacks), "wall_s": wall}
    say(f"kappa {kappa:g} {volumetric}: {path.status}, crease {crease}, median after crease "
        f"{row['median_iterations_after_crease']}, {wall:.0f} s")
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ab", type=float, default=0.6)
    ap.add_argument("--mesh", default="64x8")
    ap.add_argument("--kappa", default="1e2,3e2,1e3,3e3,3e4")
    ap.add_argument("--volumetric", default="element,quad")
    ap.add_argument("--g-max", type=float, default=1.24)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results",
                                                  "kappa_newton.json"))
    a = ap.parse_args(argv)
    n_theta, n_r = (int(v) for v in a.mesh.split("x"))
    say = lambda s: print(s, flush=True)  # noqa: E731
    old = json.load(open(a.out)) if os.path.exists(a.out) else {"rows": []}
    rows = old["rows"]
    for vol in a.volumetric.split(","):
        for kappa in (float(k) for k in a.kappa.split(",")):
            row = run_one(a.ab, n_theta, n_r, kappa, vol, a.g_max, say)
            row.update(ab=a.ab, mesh=a.mesh, g_max=a.g_max)
            rows = [r for r in rows if (r["ab"], r["mesh"], r["kappa_over_mu"], r["volumetric"])
                    != (a.ab, a.mesh, kappa, vol)] + [row]
            write_json(a.out, {"what": __doc__.splitlines()[0], "provenance": provenance(),
                               "imperfection": {"amplitude": 0.01, "seed": 0}, "dg": 0.01,
                               "rows": rows})


if __name__ == "__main__":
    main()
