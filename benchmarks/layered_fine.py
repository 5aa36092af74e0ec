"""Layered wrinkling for the cases that miss the 1 % / flat-minimum criterion on 256×16, on a
finer mesh or with the per-quad volumetric term: one JSON line per case, rows written to
``--out`` (default ``benchmarks/results/layered_512x16.json``; a case already there is
replaced).

    .venv/bin/python benchmarks/layered_fine.py [--n-theta 512] [--n-r 16]
        [--volumetric element|quad] [--out FILE] AB T M GROW [AB T M GROW ...]
"""
import jax

jax.config.update("jax_enable_x64", True)

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402

from jaxgrow import wrinkling  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402
from jaxgrow.layers import Layers  # noqa: E402
from jaxgrow.stability import stability_report  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--n-theta", type=int, default=512)
ap.add_argument("--n-r", type=int, default=16)
ap.add_argument("--volumetric", choices=("element", "quad"), default="element")
ap.add_argument("--out", default="benchmarks/results/layered_512x16.json")
ap.add_argument("cases", nargs="+", help="AB T M GROW, repeated")
opts = ap.parse_args()
data = json.load(open(opts.out)) if os.path.exists(opts.out) else {"rows": []}
args = opts.cases
for i in range(0, len(args), 4):
    ab, T, M, gr = float(args[i]), float(args[i + 1]), float(args[i + 2]), args[i + 3]
    L = Layers.inner_layer(ab, T, M, gr)
    t0 = time.time()
    g_ode, n_ode, _ = wrinkling.wrinkling_onset(ab, n_max=60, layers=L)
    rep = stability_report(ab, n_theta=opts.n_theta, n_r=opts.n_r, n_max=60, layers=L,
                           g_start=1.0 + 0.8 * (g_ode - 1.0), volumetric=opts.volumetric)
    row = {k: rep[k] for k in ("g_w", "mode", "g_w_ode", "mode_ode", "relative_difference",
                               "ode_modes_within_0.1_percent")}
    row.update(ab=ab, thickness=T, mu_ratio=M, grow=gr, n_theta=opts.n_theta, n_r=opts.n_r,
               volumetric=opts.volumetric, onset_by=rep["fe"].get("onset_by"),
               wall_time_s=time.time() - t0,
               mode_in_flat_minimum=rep["mode"] in rep["ode_modes_within_0.1_percent"])
    print(json.dumps(row, default=float), flush=True)
    data["rows"] = [r for r in data["rows"] if (r["ab"], r["thickness"], r["mu_ratio"],
                                                r["grow"]) != (ab, T, M, gr)] + [row]
    data["provenance"] = provenance()
    write_json(opts.out, data)
