"""What a contour of a two-layer tube tells about its layers: fits of ``--params layered``.

Problem. A/B = 0.6, an inner layer of thickness fraction T = 0.3 and modulus ratio M = 10
(1D wrinkling onset g = 1.054, mode 4), a mode-4 inner-surface imperfection of 0.01 h, both
layers grown to g = 1.04 (below the onset: an axisymmetric lumen) and g = 1.065 (wrinkled).
The observed contour is the forward run's inner surface on the data mesh (``jaxgrow grow``'s
path at dg = 0.005), with i.i.d. noise σ on each coordinate (seeded). The fit mesh carries the
same imperfection; the fit (``inverse.fit``, L-BFGS, the layered field θ = ln(g_i, g_o, M))
starts from M = 5 and uniform g from the lumen area, as ``jaxgrow infer --params layered
--mu-ratio 5`` does (no direction held at the start).

Recorded per case: the estimate, its σ, the Gauss–Newton report (eigenvalues relative to the
largest; the flattest direction and σ along it), iterations, wall time; for the data mesh =
fit mesh cases the error is the optimiser's, for a finer data mesh it includes the model
(discretisation) error of the fit mesh.

Results: ``benchmarks/results/inverse_layered.json`` (machine, versions, command).
Run from the repository root:  ``.venv/bin/python benchmarks/inverse_layered.py [--quick]``
(``--quick``: the 64×8 cases only).
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

import jaxgrow as jg  # noqa: E402
from jaxgrow import growth_fields as gf  # noqa: E402
from jaxgrow import inverse  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402

AB, T, M, AMP, MODE, M_START = 0.6, 0.3, 10.0, 0.01, 4, 5.0


def tube_on(n_theta, n_r, mu):
    layers = jg.Layers.inner_layer(AB, T, mu)
    mesh = jg.annulus_mesh(AB, n_theta=n_theta, n_r=n_r, interfaces=layers.radii)
    return jg.ConfinedTube(mesh.with_imperfection(AMP, mode=MODE), layers=layers)


def observed(n_theta, n_r, g):
    """The inner contour (n, 2) of the forward run to g on the data mesh."""
    tube = tube_on(n_theta, n_r, M)
    path = tube.grow(g, dg=0.005)
    if path.status != "converged":
        raise RuntimeError(f"data run {n_theta}x{n_r} to g = {g}: {path.message}")
    y = np.asarray(path.u[-1]).reshape(-1, 2)
    return np.asarray(tube.params.X)[tube.inner_nodes] + y[tube.inner_nodes]


def case(data_mesh, fit_mesh, g, noise, seed=0):
    t0 = time.perf_counter()
    c = observed(*data_mesh, g)
    if noise > 0:
        c = c + np.random.default_rng(seed).normal(0.0, noise, c.shape)
    r = np.linalg.norm(c, axis=1)
    obs = inverse.Observation(contour=c, noise=noise if noise > 0 else 1e-3)
    prob = inverse.InverseProblem(tube_on(*fit_mesh, M_START), gf.layered(), obs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", inverse.NonIdentifiableWarning)
        res = inverse.fit(prob, max_steps=100, freeze_non_identifiable=False)
    lam = np.asarray(res.eigenvalues)
    flat = np.asarray(res.eigenvectors)[:, 0]
    flat = flat * np.sign(flat[np.argmax(np.abs(flat))])
    row = {"data_mesh": list(data_mesh), "fit_mesh": list(fit_mesh), "g": g, "noise": noise,
           "seed": seed, "sigma_of_the_points_for_the_covariance": obs.noise,
           "contour_peak_to_peak": float(r.max() - r.min()),
           "value": res.value, "sigma": res.sigma,
           "relative_error": {"g_inner": res.value["g_inner"] / g - 1.0,
                              "g_outer": res.value["g_outer"] / g - 1.0,
                              "mu_ratio": res.value["mu_ratio"] / M - 1.0},
           "gauss_newton_relative_eigenvalues": (lam / lam.max()).tolist(),
           "flattest_direction_theta": flat.tolist(),
           "sigma_along_flattest": float(1.0 / np.sqrt(lam[0])) if lam[0] > 0 else None,
           "identifiable": res.identifiable,
           "non_identifiable": [d["combination"] for d in res.non_identifiable],
           "iterations": res.iterations, "message": res.message,
           "residual_rms": res.residual_rms, "wall_time_s": time.perf_counter() - t0}
    print(f"{data_mesh} → {fit_mesh} g={g} σ={noise:g}: M={res.value['mu_ratio']:.5g} "
          f"g_i={res.value['g_inner']:.6f} g_o={res.value['g_outer']:.6f} "
          f"σ_flat={row['sigma_along_flattest']} ({row['wall_time_s']:.0f} s)", flush=True)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="benchmarks/results/inverse_layered.json")
    args = ap.parse_args()
    coarse, fine = (64, 8), (128, 16)
    plan = [(coarse, coarse, 1.04, 0.0), (coarse, coarse, 1.065, 0.0),
            (coarse, coarse, 1.065, 1e-3), (coarse, coarse, 1.065, 1e-4)]
    if not args.quick:
        plan += [(fine, coarse, 1.065, 0.0), (fine, fine, 1.065, 0.0)]
    rows = [case(*p) for p in plan]
    write_json(args.out, {"provenance": provenance(), "ab": AB, "thickness": T, "mu_ratio": M,
                          "imperfection": {"amplitude": AMP, "mode": MODE},
                          "mu_ratio_start": M_START, "cases": rows})


if __name__ == "__main__":
    main()
