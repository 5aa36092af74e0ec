"""How far the A/B = 0.75 tube lifts off the wall: the paper's Fig. 9 transition, by mesh and seed.

The paper shows A/B = 0.75 creasing first and then detaching. ``jaxgrow figures evolution``
runs one such tube (128×16, random imperfection 0.01 h, seed 0) and records the events. This
study asks whether its ``detach`` event (an outer node more than 0.01·h from the wall) is a
robust feature or a marginal one. It repeats the run over the seeds of the imperfection and
over meshes, and records the largest lift along each path.

Each case is ``ContactTube(annulus_mesh(ab, n_theta, n_r).with_imperfection(0.01, seed=s))``
grown with ``tube.grow(g_max, dg=0.01)`` (the settings of ``evolution_figures``). Every
accepted state is checked by :func:`jaxgrow.check.check_mesh_state`. Per case the record
holds: the events and phase (:meth:`ContactTube.events`); the largest wall gap / h and its g;
the number of accepted and invalid states; the wall time; and the path of (g, gap/h, smallest
lumen-side angle).

Results go to ``benchmarks/results/evolution_lift_ab0.75.json`` with provenance. A rerun
skips the cases already in the file, so an interrupted study resumes.

Run from the repository root:
``python benchmarks/evolution_lift.py [--cases 128x16:0,128x16:1,...] [--ab 0.75] [--g-max 1.5]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

DEFAULT_CASES = "64x8:0,128x16:0,128x16:1,128x16:2,192x24:0"


def parse_cases(text: str) -> list[tuple[int, int, int]]:
    """"NTxNR:SEED,..." → [(n_theta, n_r, seed), ...]; raises ValueError on bad input."""
    out = []
    for item in text.split(","):
        try:
            mesh, seed = item.strip().split(":")
            nt, nr = mesh.lower().split("x")
            out.append((int(nt), int(nr), int(seed)))
        except ValueError:
            raise ValueError(f"a case is NTHETAxNR:SEED, e.g. 128x16:0; got {item!r}") from None
    return out


def run_case(ab, n_theta, n_r, seed, g_max, progress=None) -> dict:
    """One forward self-contact run; returns its record (see the module doc)."""
    import numpy as np

    from jaxgrow.check import check_mesh_state
    from jaxgrow.contact_tube import ContactTube
    from jaxgrow.mesh import annulus_mesh

    mesh = annulus_mesh(ab, n_theta, n_r).with_imperfection(0.01, seed=seed)
    tube = ContactTube(mesh)
    t0 = time.perf_counter()
    path = tube.grow(g_max, dg=0.01, progress=progress)
    wall_s = time.perf_counter() - t0
    events, phase = tube.events(path)
    h = 1.0 - ab
    gaps = np.asarray(path.extra["max_wall_gap"]) / h
    k = int(np.argmax(gaps))
    rc = float(tube.params.wall_radius)
    invalid = [float(g) for g, u in zip(path.g, path.u) if not check_mesh_state(mesh, u, rc).valid]
    return {"ab": ab, "mesh": f"{n_theta}x{n_r}", "n_theta": n_theta, "n_r": n_r, "seed": seed,
            "imperfection": 0.01, "g_max": g_max, "status": path.status,
            "g_end": float(path.g[-1]), "events": events, "phase": phase,
            "max_lift_over_h": float(gaps[k]), "g_at_max_lift": float(path.g[k]),
            "accepted_states": len(path.g), "invalid_states_g": invalid, "wall_time_s": wall_s,
            "path": {"g": [float(v) for v in path.g],
                     "lift_over_h": [float(v) for v in gaps],
                     "min_groove_angle_deg": [float(v) for v in
                                              path.extra["min_groove_angle_deg"]]}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=DEFAULT_CASES,
                    help="NTHETAxNR:SEED,... (default: %(default)s)")
    ap.add_argument("--ab", type=float, default=0.75)
    ap.add_argument("--g-max", type=float, default=1.5, help="end of each run (default 1.5, "
                    "below lumen closure at 1.512 for A/B = 0.75)")
    ap.add_argument("--out", default=None, help="results file (default "
                    "benchmarks/results/evolution_lift_ab{AB}.json)")
    args = ap.parse_args(argv)
    try:
        cases = parse_cases(args.cases)
    except ValueError as e:
        print(f"evolution_lift: {e}", file=sys.stderr)
        return 2

    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxgrow.io import provenance, write_json

    out = args.out or os.path.join(os.path.dirname(__file__), "results",
                                   f"evolution_lift_ab{args.ab:g}.json")
    data = {"study": "largest lift of the outer surface off the wall, by mesh and seed",
            "cases": {}}
    if os.path.exists(out):
        with open(out) as fh:
            data = json.load(fh)
    for nt, nr, seed in cases:
        key = f"{nt}x{nr}_seed{seed}"
        if key in data["cases"]:
            print(f"[lift] {key}: already in {out}, skipped", flush=True)
            continue
        t0 = time.perf_counter()

        def say(msg, key=key, t0=t0):
            print(f"[lift {key} {time.perf_counter() - t0:7.1f}s] {msg}", flush=True)

        rec = run_case(args.ab, nt, nr, seed, args.g_max, progress=say)
        rec["provenance"] = provenance()
        data["cases"][key] = rec
        write_json(out, data)
        print(f"[lift] {key}: events {rec['events']}, phase {rec['phase']}, largest lift "
              f"{rec['max_lift_over_h']:.2%} of h at g = {rec['g_at_max_lift']:.4f}, "
              f"{rec['accepted_states']} states ({len(rec['invalid_states_g'])} invalid), "
              f"{rec['wall_time_s']:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
