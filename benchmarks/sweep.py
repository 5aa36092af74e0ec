"""Sweep benchmark: the smooth stage of a batch of cases, vmapped against sequential.

Problem. ``jaxgrow.sweep.smooth_stage`` for B cases A/B = 0.55, 0.6, …, 0.55 + 0.05(B − 1)
(no gap, default sweep settings: 64×8 mesh, imperfection 0.01 h, steps 0.01 in g/g₀): each
case grows on the wall-only model until its first Newton failure, a lumen angle below 120°,
or g_max. ``method="vmap"`` advances the whole batch through one vmapped, jitted step (every
member waits for the slowest Newton solve of each step, and for the longest path);
``method="sequential"`` runs the same jitted step case by case.

Measured: the compile + first run of each method, then ``--rounds`` interleaved warm rounds
(one run of each method per round, so a burst of load from other processes hits both); the
ratio sequential/vmap is the median of the per-round ratios. Also: steps and Newton
iterations per case, to show how much work the batch does in lock-step.

Results go to ``benchmarks/results/sweep.json`` with the machine (same fields as core.py).
Run from the repository root:  ``/work/venv/bin/python benchmarks/sweep.py [--batch 8]``.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from core import machine_info  # noqa: E402

from jaxgrow.smooth_stage import SmoothStepper
from jaxgrow.sweep import Case, SweepSettings, smooth_stage  # noqa: E402
from jaxgrow.model import ConfinedTube  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--n-theta", type=int, default=64)
    ap.add_argument("--n-r", type=int, default=8)
    ap.add_argument("--out", default=str(HERE / "results" / "sweep.json"))
    a = ap.parse_args()
    settings = SweepSettings(n_theta=a.n_theta, n_r=a.n_r)
    cases = [Case(round(0.55 + 0.05 * i, 4)) for i in range(a.batch)]
    stepper = SmoothStepper(ConfinedTube(settings.mesh(cases[0]), kappa=settings.kappa))
    info = machine_info()

    def run(method):
        t0 = time.perf_counter()
        out = smooth_stage(cases, settings, method, stepper)
        return time.perf_counter() - t0, out

    first = {}
    for m in ("vmap", "sequential"):
        first[m], out = run(m)
    work = {c.key: {"steps": len(o["g"]) - 1, "newton_iterations": sum(o["newton_iterations"]),
                    "g_end": o["g"][-1], "reason": o["reason"]} for c, o in zip(cases, out)}
    samples = {"vmap": [], "sequential": []}
    for _ in range(a.rounds):
        for m in ("vmap", "sequential"):
            samples[m].append(run(m)[0])
    ratios = [s / v for s, v in zip(samples["sequential"], samples["vmap"])]
    res = {
        "machine": info, "load_average_at_end": list(os.getloadavg()),
        "problem": {"cases": [c.key for c in cases], "settings": settings.as_dict()},
        "first_call_s (compile + run)": first,
        "warm_s": samples,
        "median_warm_s": {m: statistics.median(v) for m, v in samples.items()},
        "ratio_sequential_over_vmap": {"median_of_round_ratios": statistics.median(ratios),
                                       "per_round": ratios},
        "work_per_case": work,
    }
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as fh:
        json.dump(res, fh, indent=2)
    print(json.dumps({k: res[k] for k in ("first_call_s (compile + run)", "median_warm_s",
                                          "ratio_sequential_over_vmap")}, indent=2))


if __name__ == "__main__":
    main()
