"""What JAX's persistent compile cache saves a second ``jaxgrow grow`` run, per linear solver.

For each backend, in a fresh cache folder (``JAXGROW_XLA_CACHE``): the same ``jaxgrow grow`` run
(A/B = 0.6, 128×16, g → 1.1 in 5 steps, the default mesh) three times, each a new process:
with the cache off, then twice with it on (the first fills it, the second reads it). Recorded:
wall time of each process, the number of cache entries after each run, and whether the second
run added any (a run that compiles nothing new adds none). The runs are interleaved over the
backends and repeated ``--repeats`` times; medians are reported.

Run:  python benchmarks/compile_cache.py [--repeats 3]
Writes benchmarks/results/compile_cache.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from core import machine_info  # noqa: E402

GROW = ["grow", "--ab", "0.6", "--g-max", "1.1", "--steps", "5", "--n-theta", "128", "--n-r",
        "16", "--quiet", "--overwrite"]


def one_run(backend, cache, out):
    env = dict(os.environ, JAXGROW_XLA_CACHE=cache)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    cmd = [sys.executable, "-m", "jaxgrow", *GROW, "--linear-solver", backend, "--out", out]
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    entries = (sum(1 for _ in Path(cache).rglob("*-cache")) if cache != "off" and
               Path(cache).exists() else 0)
    summary = json.loads((Path(out) / "summary.json").read_text())
    return wall, entries, summary["inner_radius"][-1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--backends", default="pardiso,klu")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "compile_cache.json")
    a = ap.parse_args(argv)
    backends = a.backends.split(",")
    rec = {b: {"cache_off_s": [], "first_s": [], "second_s": [], "entries_after_first": [],
               "entries_after_second": [], "same_result": []} for b in backends}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(a.repeats):
            for b in backends:
                cache = os.path.join(tmp, f"cache-{b}-{r}")
                out = os.path.join(tmp, f"out-{b}")
                off, _, x0 = one_run(b, "off", out)
                first, n1, x1 = one_run(b, cache, out)
                second, n2, x2 = one_run(b, cache, out)
                d = rec[b]
                d["cache_off_s"].append(off)
                d["first_s"].append(first)
                d["second_s"].append(second)
                d["entries_after_first"].append(n1)
                d["entries_after_second"].append(n2)
                d["same_result"].append(bool(x0 == x1 == x2))
                print(f"{b} round {r + 1}: off {off:.1f} s, first {first:.1f} s, second "
                      f"{second:.1f} s, entries {n1} -> {n2}", file=sys.stderr, flush=True)
    for b, d in rec.items():
        d["median_cache_off_s"] = float(np.median(d["cache_off_s"]))
        d["median_second_s"] = float(np.median(d["second_s"]))
        d["median_saved_s"] = float(np.median(np.asarray(d["cache_off_s"])
                                              - np.asarray(d["second_s"])))
        d["second_run_compiled_nothing_new"] = all(
            n1 == n2 for n1, n2 in zip(d["entries_after_first"], d["entries_after_second"]))
    res = {"machine": machine_info(), "command_line": GROW, "backends": rec}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=1))
    print(json.dumps({b: {k: v for k, v in d.items() if k.startswith(("median", "second_run"))}
                      for b, d in rec.items()}, indent=1))


if __name__ == "__main__":
    main()
