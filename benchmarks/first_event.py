"""The first event of a forward run on the mesh chosen from the critical modes, and on its
refinement.

For each A/B the mesh is :func:`jaxgrow.resolution.resolved_mesh` (8 cells per wavelength of
the largest mode of the 1D flat minimum, innermost cells no taller than wide; level 1) and
the same refined by 2 in both directions (level 2). On each, a forward run with self-contact
(``ContactTube``, random imperfection 0.01 h, seed 0, steps of 0.01) stops at its first
event (crease: a lumen angle below 90°; detach: the outer surface 0.01 g₀h off the wall;
lumen closure). Recorded per run: the events seen by then, the first one, the Newton
iterations per step, the wall time, and the independent checker's verdict on every
accepted state. The question is whether the first event is the same on both levels.

Results: ``benchmarks/results/first_event.json`` (machine, versions, command), one row per
run, written after each run; a rerun skips the runs already in the file.
Run from the repository root: ``.venv/bin/python benchmarks/first_event.py [--ab 0.55,0.6]``.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import jaxgrow as jg  # noqa: E402
from jaxgrow import theory  # noqa: E402
from jaxgrow.check import check_mesh_state  # noqa: E402
from jaxgrow.contact_tube import ContactTube  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402
from jaxgrow.resolution import cells_per_wavelength, resolved_mesh  # noqa: E402

EVENTS = ("crease", "detach", "lumen_closed")


def run(ab, n_theta, n_r, modes, g_max, amplitude=0.01, seed=0, dg=0.01):
    mesh = jg.annulus_mesh(ab, n_theta, n_r).with_imperfection(amplitude, seed=seed)
    tube = ContactTube(mesh)

    def first(path):
        events, _ = tube.events(path)
        seen = [e for e in EVENTS if events.get(e) is not None]
        return f"first event: {', '.join(seen)}" if seen else None

    t0 = time.perf_counter()
    path = tube.grow(g_max, dg=dg, stop=first)
    wall = time.perf_counter() - t0
    events, phase = tube.events(path)
    seen = sorted((events[e], e) for e in EVENTS if events.get(e) is not None)
    rc = float(tube.params.wall_radius)
    invalid = [float(g) for g, u in zip(path.g, path.u)
               if not check_mesh_state(mesh, np.asarray(u), rc).valid]
    return {"ab": ab, "mesh": [n_theta, n_r], "n_dofs": mesh.n_dofs,
            "cells_per_wavelength": cells_per_wavelength(n_theta, modes.n_max),
            "flat_minimum": list(modes.flat), "g_w_1d": modes.g_w,
            "imperfection": amplitude, "seed": seed, "dg": dg, "g_max": g_max,
            "status": str(path.status), "message": path.message, "g_last": path.g[-1],
            "events": {e: events.get(e) for e in EVENTS},
            "first_event": [e for g, e in seen if g == seen[0][0]] if seen else None,
            "g_first_event": seen[0][0] if seen else None,
            "g_crease_hong": float(theory.g_crease(ab)),
            "newton_iterations": path.newton_iterations, "invalid_states": invalid,
            "wall_time_s": wall}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ab", default="0.55,0.6,0.75,0.9,0.95")
    ap.add_argument("--levels", type=int, default=2, help="refinement levels (default 2)")
    ap.add_argument("--out", default="benchmarks/results/first_event.json")
    args = ap.parse_args()
    data = json.load(open(args.out)) if os.path.exists(args.out) else {"rows": []}
    done = {(r["ab"], tuple(r["mesh"])) for r in data["rows"]}
    for ab in (float(v) for v in args.ab.split(",")):
        choice = resolved_mesh(ab)
        g_max = 0.98 * float(theory.g_close(ab))
        for level in range(args.levels):
            nt, nr = choice.n_theta * 2 ** level, choice.n_r * 2 ** level
            if (ab, (nt, nr)) in done:
                continue
            row = run(ab, nt, nr, choice.modes, g_max)
            row["level"] = level + 1
            data["rows"].append(row)
            data["provenance"] = provenance()
            write_json(args.out, data)
            print(json.dumps({k: row[k] for k in ("ab", "mesh", "cells_per_wavelength",
                                                  "status", "first_event", "g_first_event",
                                                  "wall_time_s")}), flush=True)


if __name__ == "__main__":
    main()
