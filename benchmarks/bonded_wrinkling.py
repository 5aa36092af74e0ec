"""Wrinkling of a tube bonded in an elastic confinement: finite elements against the 1D
calculation, on two meshes.

Cases: A/B = 0.6 (one material) and the mucosa-like layered tube A/B = 0.7, T = 0.1,
M = 30 (both layers growing), each bonded in an annulus 1 ≤ R ≤ D = 4 of μ_c/μ ∈ {10⁴, 10, 3}
(the layered tube: 10⁴ and 10), and in the rigid wall for reference. Per case: the 1D onset
g_w and mode (:func:`jaxgrow.wrinkling.wrinkling_onset` with ``confinement``: one body to
R = D, outer surface free) and its flat minimum (modes within 0.1 % of the smallest onset),
and the FE onset (:func:`jaxgrow.stability.stability_report`, volumetric term per quad: the
confinement deforms with the mode, and nearly incompressible triangles lock) on 64×8 and
128×16 (n_r cells through the tube; the confinement's cells are near square).

Results: ``benchmarks/results/bonded_wrinkling.json`` (machine, versions, command), each
row written as soon as it is done. Run from the repository root:
``.venv/bin/python benchmarks/bonded_wrinkling.py``.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import argparse  # noqa: E402
import time  # noqa: E402

from jaxgrow.confinement import Confinement  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402
from jaxgrow.layers import Layers  # noqa: E402
from jaxgrow.stability import stability_report  # noqa: E402

D = 4.0
MESHES = ((64, 8), (128, 16))
CASES = ((0.6, None, (1e4, 10.0, 3.0)), (0.7, (0.1, 30.0, "both"), (1e4, 10.0)))


def run(out):
    rows = []
    for ab, layer, mus in CASES:
        layers = None if layer is None else Layers.inner_layer(ab, *layer)
        for mu in (None, *mus):
            confinement = None if mu is None else Confinement(mu, D)
            for n_theta, n_r in MESHES:
                t0 = time.perf_counter()
                r = stability_report(ab, n_theta=n_theta, n_r=n_r, n_max=40, K=30,
                                     layers=layers, volumetric="quad",
                                     confinement=confinement)
                rows.append({"ab": ab, "layers": None if layers is None else layers.describe(),
                             "mu_confinement": mu, "outer": None if mu is None else D,
                             "mesh": [n_theta, n_r], "g_w": r["g_w"], "mode": r["mode"],
                             "g_w_ode": r["g_w_ode"], "mode_ode": r["mode_ode"],
                             "relative_difference": r["relative_difference"],
                             "ode_flat_minimum": r["ode_modes_within_0.1_percent"],
                             "onset_by": r["fe"].get("onset_by"),
                             "wall_time_s": time.perf_counter() - t0})
                print({k: rows[-1][k] for k in ("ab", "mu_confinement", "mesh", "g_w", "mode",
                                                "g_w_ode", "mode_ode", "relative_difference")},
                      flush=True)
                write_json(out, {"provenance": provenance(), "rows": rows})
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/results/bonded_wrinkling.json")
    run(ap.parse_args().out)


if __name__ == "__main__":
    main()
