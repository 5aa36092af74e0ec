"""Locking of nearly incompressible P1 triangles: onsets with the volumetric term per
triangle ("element") and on each quad's mean J ("quad", :func:`jaxgrow.energy.quad_energy_u`).

Two kinds of row, each on several meshes so that which way it moves is visible:

- ``wrinkling``: the FE linear-bifurcation onset g_w of the wall-supported state
  (:func:`jaxgrow.stability.fe_wrinkling`) against the 1D calculation's
  (:func:`jaxgrow.wrinkling.wrinkling_onset`), which has no locking;
- ``crease``: the crease's fold and Maxwell g on one mesh (:func:`jaxgrow.onset.energy_onset`
  with its defaults: random imperfection 0.01 h, seed 0) against Hong's closed form.

    .venv/bin/python benchmarks/volumetric.py wrinkling AB:NTxNR:VOL[:KAPPA] [...]
    .venv/bin/python benchmarks/volumetric.py crease AB:NTxNR:VOL[:KAPPA] [...]

e.g. ``wrinkling 0.8:128x16:quad 0.8:128x16:element``; κ/μ = 3·10⁴ (the default) unless
KAPPA is given. Rows are merged into ``benchmarks/results/volumetric.json`` (or
``--out FILE``) one by one.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import json  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from jaxgrow import theory, wrinkling  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402
from jaxgrow.tube.params import DEFAULT_KAPPA  # noqa: E402

OUT = os.path.join(os.path.dirname(__file__), "results", "volumetric.json")


def wrinkling_row(ab, n_theta, n_r, volumetric, kappa):
    from jaxgrow.stability import fe_wrinkling

    t0 = time.perf_counter()
    fe = fe_wrinkling(ab, n_theta=n_theta, n_r=n_r, volumetric=volumetric, kappa=kappa)
    g_ode, n_ode, _ = wrinkling.wrinkling_onset(ab, 0.0)
    return {"g_w": fe["g_w"], "mode": fe["mode"], "g_w_ode": g_ode, "mode_ode": n_ode,
            "relative_difference": fe["g_w"] / g_ode - 1.0, "wall_s": time.perf_counter() - t0}


def crease_row(ab, n_theta, n_r, volumetric, kappa):
    from jaxgrow.onset import energy_onset

    g_close = float(theory.g_close(ab, 0.0))
    res = energy_onset(ab, "crease", 0.97 * g_close, n_theta=n_theta, n_r=n_r,
                       imperfection=0.01, volumetric=volumetric, kappa=kappa,
                       progress=lambda s: print(s, file=sys.stderr, flush=True))
    hong = float(theory.g_crease(ab, 0.0))
    out = res.summary()
    out.update(hong=hong, maxwell_relative_to_hong=(None if res.g_maxwell is None
                                                    else res.g_maxwell / hong - 1.0))
    return out


def main(argv):
    out = OUT
    if "--out" in argv:
        k = argv.index("--out")
        out, argv = argv[k + 1], argv[:k] + argv[k + 2:]
    kind, specs = argv[0], argv[1:]
    for spec in specs:
        ab, mesh, vol, *rest = spec.split(":")
        kappa = float(rest[0]) if rest else DEFAULT_KAPPA
        n_theta, n_r = (int(v) for v in mesh.split("x"))
        row = (wrinkling_row if kind == "wrinkling" else crease_row)(float(ab), n_theta, n_r,
                                                                       vol, kappa)
        row.update(kind=kind, ab=float(ab), mesh=mesh, volumetric=vol, kappa_over_mu=kappa)
        print(json.dumps(row), flush=True)
        key = lambda r: (r["kind"], r["ab"], r["mesh"], r["volumetric"],  # noqa: E731
                         r["kappa_over_mu"])
        rows = json.load(open(out))["rows"] if os.path.exists(out) else []  # others' rows too
        rows = [r for r in rows if key(r) != key(row)] + [row]
        write_json(out, {"what": __doc__.splitlines()[0], "provenance": provenance(),
                         "rows": sorted(rows, key=lambda r: (r["kind"], r["ab"], r["volumetric"],
                                                             r["kappa_over_mu"], r["mesh"]))})


if __name__ == "__main__":
    main(sys.argv[1:])
