"""Layered wrinkling on 512×16 for the cases that miss the 1 % / flat-minimum criterion on
256×16: prints one JSON line per case and writes ``benchmarks/results/layered_512x16.json``.

    .venv/bin/python benchmarks/layered_fine.py AB T M GROW [AB T M GROW ...]
"""
import jax; jax.config.update("jax_enable_x64", True)
import sys, time
from jaxgrow import wrinkling
from jaxgrow.layers import Layers
from jaxgrow.stability import stability_report
import json  # noqa: E402
import os  # noqa: E402

from jaxgrow.io import provenance, write_json  # noqa: E402

OUT = "benchmarks/results/layered_512x16.json"
data = json.load(open(OUT)) if os.path.exists(OUT) else {"rows": []}
args = sys.argv[1:]
for i in range(0, len(args), 4):
    ab, T, M, gr = float(args[i]), float(args[i + 1]), float(args[i + 2]), args[i + 3]
    L = Layers.inner_layer(ab, T, M, gr)
    t0 = time.time()
    g_ode, n_ode, _ = wrinkling.wrinkling_onset(ab, n_max=60, layers=L)
    rep = stability_report(ab, n_theta=512, n_r=16, n_max=60, layers=L,
                           g_start=1.0 + 0.8 * (g_ode - 1.0))
    row = {k: rep[k] for k in ("g_w", "mode", "g_w_ode", "mode_ode", "relative_difference",
                               "ode_modes_within_0.1_percent")}
    row.update(ab=ab, thickness=T, mu_ratio=M, grow=gr, n_theta=512, n_r=16,
               onset_by=rep["fe"].get("onset_by"), wall_time_s=time.time() - t0,
               mode_in_flat_minimum=rep["mode"] in rep["ode_modes_within_0.1_percent"])
    print(json.dumps(row, default=float), flush=True)
    data["rows"] = [r for r in data["rows"] if (r["ab"], r["thickness"], r["mu_ratio"],
                                                r["grow"]) != (ab, T, M, gr)] + [row]
    data["provenance"] = provenance()
    write_json(OUT, data)
