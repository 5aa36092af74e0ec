"""The finite-element solution against closed forms and an independent 1D calculation.

Writes ``benchmarks/results/validation.json``, which the README's validation table is read
from (``tests/test_docs.py`` checks every number of that table against the file):

- ``base``: A/B = 0.6, no gap, the default 128×16 mesh, steps of 0.01 to g = 1.2. The inner
  radius a(g) against a = √(Rc² − g²(B² − A²)), and the ring-averaged stresses σθθ and σrr
  at g = 1.1 against the paper's Eqs. 18–19 at each ring's mean current radius.
- ``gap``: A/B = 0.6, δ/h = 0.5, 96×12, to g = 1.35: stress-free growth (r = gR) before
  contact at g₀ = 1 + δ/B = 1.2, then the closed form.
- ``gradient``: d(mean inner radius)/dg at g = 1.1 on the default mesh, by reverse mode
  through the equilibrium (implicit function theorem), against central differences of two
  Newton solves (h = 1e-5) and against the closed form −g(B² − A²)/a.
- ``wrinkling``: the FE wrinkling onset of the wall-supported axisymmetric state (A/B = 0.6,
  on 64×8 and 128×16, smallest Hessian eigenvalue scanned in g) against the 1D second-variation
  calculation of :mod:`jaxgrow.wrinkling`.

    .venv/bin/python benchmarks/validation.py [--only base,gap,gradient,wrinkling]
        [--out benchmarks/results/validation.json]

``--only`` recomputes the named parts and keeps the others of an existing file.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from jaxgrow import theory  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402
from jaxgrow.mesh import annulus_mesh  # noqa: E402
from jaxgrow.model import ConfinedTube  # noqa: E402
from jaxgrow.stability import fe_wrinkling  # noqa: E402
from jaxgrow.wrinkling import wrinkling_onset  # noqa: E402


def rel(a, b):
    return abs(float(a) / float(b) - 1.0)


def base_state():
    ab, n_theta, n_r = 0.6, 128, 16
    tube = ConfinedTube(annulus_mesh(ab, n_theta, n_r))
    path = tube.grow(1.2, dg=0.01)
    g = np.asarray(path.g)
    a = np.asarray(path.inner_radius)
    exact = np.array([theory.inner_radius(x, ab) for x in g])
    err = np.abs(a / exact - 1.0)
    i11 = int(np.argmin(np.abs(g - 1.1)))
    growth = tube.growth(float(g[i11]))
    rings = tube.ring_averages(path.u[i11], growth=growth)
    r = np.asarray(rings["r"])
    stt = np.asarray(rings["sigma_tt"])
    srr = np.asarray(rings["sigma_rr"])
    stt_exact = np.array([theory.sigma_tt(x, float(g[i11]), ab) for x in r])
    srr_exact = np.array([theory.sigma_rr(x, float(g[i11]), ab) for x in r])
    scale = np.max(np.abs(stt_exact))
    return {
        "ab": ab, "mesh": [n_theta, n_r], "status": str(path.status),
        "inner_radius_max_rel_err_g_le_1.15": float(err[g <= 1.15 + 1e-9].max()),
        "inner_radius_rel_err_g_1.2": float(err[int(np.argmin(np.abs(g - 1.2)))]),
        "sigma_tt_ring_max_err_over_max_g_1.1": float(np.max(np.abs(stt - stt_exact)) / scale),
        "sigma_rr_ring_max_err_over_max_g_1.1": float(np.max(np.abs(srr - srr_exact)) / scale),
        "newton_iterations_per_step_max": int(np.max(path.newton_iterations)),
    }


def gap_state():
    ab, gap, n_theta, n_r = 0.6, 0.5, 96, 12
    tube = ConfinedTube(annulus_mesh(ab, n_theta, n_r), gap=gap)
    path = tube.grow(1.35, dg=0.01)
    g = np.asarray(path.g)
    g0 = theory.g_contact(ab, gap)
    X = np.asarray(tube.mesh.nodes)
    free = [i for i, x in enumerate(g) if x < g0 - 1e-9]
    free_err = max(float(np.max(np.abs(np.asarray(path.u[i]).reshape(-1, 2) - (g[i] - 1) * X)))
                   for i in free)
    a = np.asarray(path.inner_radius)
    after = [i for i, x in enumerate(g) if x > g0 + 1e-9]
    a_err = max(rel(a[i], theory.inner_radius(g[i], ab, gap)) for i in after)
    return {"ab": ab, "gap": gap, "mesh": [n_theta, n_r], "status": str(path.status),
            "g_contact_closed_form": float(g0),
            "free_growth_max_abs_err": free_err,
            "inner_radius_max_rel_err_after_contact": float(a_err)}


def gradient():
    import jax.numpy as jnp

    from jaxgrow.equilibrium import make_equilibrium

    ab, g = 0.6, 1.1
    tube = ConfinedTube(annulus_mesh(ab, 128, 16))
    eq, p = make_equilibrium(tube), tube.params
    y0 = tube.initial_displacement(p)

    @jax.jit
    def mean_inner_radius(gg):
        x = p.X + eq(p, tube.growth(gg), y0).y.reshape(-1, 2)
        return jnp.mean(jnp.linalg.norm(x[tube.inner_nodes], axis=1))

    h = 1e-5
    fd = float((mean_inner_radius(g + h) - mean_inner_radius(g - h)) / (2 * h))
    rev = float(jax.jit(jax.grad(mean_inner_radius))(g))
    a = theory.inner_radius(g, ab)
    exact = -g * (1 - ab**2) / a
    return {"ab": ab, "g": g, "mesh": [128, 16], "reverse_mode": rev, "central_fd": fd,
            "closed_form": exact, "reverse_vs_fd_rel": abs(rev / fd - 1),
            "reverse_vs_closed_form_rel": abs(rev / exact - 1)}


def wrinkling():
    ab = 0.6
    g_ode, n_ode, _ = wrinkling_onset(ab)
    out = {"ab": ab, "g_w_ode": float(g_ode), "mode_ode": int(n_ode)}
    for n_theta, n_r in ((64, 8), (128, 16)):
        fe = fe_wrinkling(ab, n_theta=n_theta, n_r=n_r)
        out[f"{n_theta}x{n_r}"] = {"g_w_fe": float(fe["g_w"]), "mode_fe": int(fe["mode"]),
                                   "fe_over_ode_minus_1": float(fe["g_w"]) / float(g_ode) - 1.0}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/results/validation.json")
    ap.add_argument("--only", default="base,gap,gradient,wrinkling")
    args = ap.parse_args()
    parts = {"base": base_state, "gap": gap_state, "gradient": gradient, "wrinkling": wrinkling}
    only = args.only.split(",")
    out = {}
    if set(only) != set(parts) and os.path.exists(args.out):
        with open(args.out) as f:
            out = json.load(f)
    out["what"] = __doc__.split("\n\n")[0]
    out.setdefault("provenance", {})[",".join(only)] = provenance()
    for name in only:
        fn = parts[name]
        t0 = time.perf_counter()
        out[name] = fn()
        out[name]["wall_time_s"] = round(time.perf_counter() - t0, 1)
        print(name, out[name], flush=True)
    write_json(args.out, out)


if __name__ == "__main__":
    main()
