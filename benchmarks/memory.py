"""Peak memory of one growth step against the number of unknowns: the data behind the
estimate of :mod:`jaxgrow.resources`.

Each run is ``jaxgrow grow --ab 0.6 --g-max 1.02 --steps 1`` on one mesh (optionally with
``--self-contact --imperfection 0.01``) in a fresh process, which reports its own peak
resident memory (``getrusage``: compile, assembly, factorization and solve included) and wall
time. Writes ``benchmarks/results/memory.json`` with the estimate beside each measurement.

    .venv/bin/python benchmarks/memory.py            # about 10 minutes on 2 cores
    .venv/bin/python benchmarks/memory.py --large    # adds 2048×128 (526k unknowns; ~20 min more)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "results", "memory.json")

RUNS = [((64, 8), False), ((128, 16), False), ((256, 32), False), ((512, 64), False),
        ((1024, 64), False), ((1024, 128), False), ((128, 16), True), ((512, 64), True)]
LARGE = [((2048, 128), False)]

CHILD = """
import json, resource, sys, time
t0 = time.perf_counter()
from jaxgrow.cli import main
code = main(sys.argv[2:])
print(json.dumps({"code": code, "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                  "wall_s": time.perf_counter() - t0}), file=open(sys.argv[1], "w"))
"""


def measure(n_theta, n_r, self_contact, folder):
    report = os.path.join(folder, "report.json")
    argv = ["grow", "--ab", "0.6", "--g-max", "1.02", "--steps", "1", "--n-theta", str(n_theta),
            "--n-r", str(n_r), "--quiet", "--out",
            os.path.join(folder, f"run_{n_theta}_{n_r}{'_contact' if self_contact else ''}")]
    if self_contact:
        argv += ["--self-contact", "--imperfection", "0.01"]
    env = dict(os.environ, JAXGROW_XLA_CACHE="off")
    subprocess.run([sys.executable, "-c", CHILD, report, *argv], check=True, env=env)
    with open(report) as fh:
        r = json.load(fh)
    return r  # a run that exits 1 (its solve failed) still measured the memory it used


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--large", action="store_true", help="add the 2048×128 mesh")
    ap.add_argument("--out", default=OUT)
    args = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxgrow import resources
    from jaxgrow.io import provenance, write_json

    rows, t0 = [], time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        for (n_theta, n_r), contact in RUNS + (LARGE if args.large else []):
            r = measure(n_theta, n_r, contact, folder)
            n_dofs = 2 * n_theta * (n_r + 1)
            est = resources.estimate_bytes(n_dofs, contact)
            rows.append({"n_theta": n_theta, "n_r": n_r, "n_dofs": n_dofs, "self_contact": contact,
                         "peak_rss_bytes": r["peak_rss_bytes"], "wall_s": r["wall_s"],
                         "exit_code": r["code"],
                         "estimate_bytes": est, "estimate_over_peak": est / r["peak_rss_bytes"]})
            print(f"{n_theta:5d}×{n_r:<4d} {'contact' if contact else 'wall   '} {n_dofs:8d} dofs: "
                  f"peak {r['peak_rss_bytes'] / 2**20:8.0f} MiB, estimate "
                  f"{est / 2**20:8.0f} MiB ({est / r['peak_rss_bytes']:.2f}×), {r['wall_s']:.0f} s",
                  flush=True)
    write_json(args.out, {
        "what": "peak resident memory of one growth step (jaxgrow grow --ab 0.6 --g-max 1.02 "
                "--steps 1), fresh process per run, compiled-program cache off",
        "model": {"base_bytes": resources.BASE_BYTES, "per_dof_bytes": resources.PER_DOF_BYTES,
                  "contact_base_bytes": resources.CONTACT_BASE_BYTES, "margin": resources.MARGIN},
        "runs": rows, "wall_time_s": time.perf_counter() - t0, "provenance": provenance()})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
