"""Inverse-stage benchmark of jaxgrow: cost of a gradient through the equilibrium, and of fits.

Problem. The default mesh ``jaxgrow.annulus_mesh(0.6)`` (128 × 16 cells, alternating P1
triangulation, grading 1.5: 4 352 DOFs), ``ConfinedTube(mesh)`` with its defaults, uniform
growth g = 1.1 (θ = [ln g], :func:`jaxgrow.growth_fields.uniform`). ``--quick`` uses
n_theta=48, n_r=6 and fewer repeats (smoke test, about 70 s on 2 cores, most of it compiling the fit).

What is measured (wall clock; the per-call pieces are timed in interleaved rounds, one sample
of each per round, and a ratio is the median over rounds of the ratio within the round):

(a) ``gradient``: one jitted ``jax.grad`` of the scalar loss L(θ) = mean inner radius
    (mean |x_i| over the inner-surface nodes) through ``make_equilibrium`` (Newton on the
    pinned energy + implicit-function-theorem tangent, gauge fix), started from the converged
    state at θ, so the forward Newton only checks convergence. The number of forward Newton
    iterations that call ran is recorded. Split: ``forward_only`` (the jitted equilibrium +
    loss from the same start) and ``adjoint_only`` (the jitted backward function of
    ``jax.vjp``, i.e. the adjoint sparse solve with H, the VJP of ∇_y E with respect to θ and
    the gauge-fix / loss VJPs; the forward residuals are already stored).
(b) ``newton_step``: one jitted ``jaxgrow.solvers.newton.newton_step(tube.problem, state,
    (params, growth))`` from the converged state at g = 1.1 (Hessian, KLU solve, projection,
    step bound, line search, new energy and gradient), as in ``benchmarks/core.py``.
    Ratios: gradient / newton_step (target ≤ 1.5) and adjoint_only / newton_step.
(c) Fits: synthetic inner contour from a finer mesh (192 × 24; quick: 64 × 8) at g = 1.1 with
    noise σ = 0.01·a (a = its mean inner radius, seed 0), fitted on the benchmark mesh with
    ``inverse.fit`` (L-BFGS): uniform g, and anisotropic (g_r, g_θ) with max_steps=20.
    ``cold`` = new InverseProblem + fit (includes tracing/compilation); ``warm`` = the same fit
    again on the same problem (not fully compiled: ``fit`` jits its L-BFGS step afresh on each
    call; skipped with ``--quick``, which also skips the anisotropic fit).
(d) ``fits.fourier3``: a g(θ) field with 3 Fourier modes (amplitudes 0.01–0.02), data on
    128 × 16, fit on 96 × 12 (quick: 64 × 8 → 48 × 6): the noise-free error, and ``--seeds``
    fits with 1 % noise: fraction of estimates within 2σ and mean z² (calibration of σ).
    (a) is also timed from a start one small load step away (θ − 1e-4), where the forward Newton
    really iterates (``gradient_from_nearby_start``).

Results go to ``benchmarks/results/inverse.json`` (``inverse_quick.json`` with ``--quick``)
with the machine, package versions, date, command line and every sample; a table is printed.

Run from the repository root:  ``/work/venv/bin/python benchmarks/inverse.py [--quick]``.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxgrow  # noqa: E402
from jaxgrow import growth_fields as gf  # noqa: E402
from jaxgrow import inverse as inv  # noqa: E402
from jaxgrow.equilibrium import check_converged, make_equilibrium, tube_params  # noqa: E402
from jaxgrow.solvers.newton import newton_init, newton_step  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from core import machine_info, stats, timed  # noqa: E402

HERE = Path(__file__).resolve().parent
AB, G = 0.6, 1.1
TARGET_GRAD_OVER_NEWTON = 1.5  # ≤


def bench_gradient(tube, reps):
    """(a) and (b), interleaved."""
    field = gf.uniform()
    params = tube_params(tube)
    eq = make_equilibrium(tube)
    inner = tube.inner_nodes
    theta = field.from_natural([G])

    def solve(th, y0):
        return eq(params, field.growth(th, params, tube.mesh), y0)

    def loss_aux(th, y0):
        res = solve(th, y0)
        x = params.X + res.y.reshape(-1, 2)
        return jnp.mean(jnp.linalg.norm(x[inner], axis=1)), res

    y_init = tube.initial_displacement(params)
    res0 = jax.jit(solve)(theta, y_init)
    check_converged(res0, "benchmark state g = 1.1")
    y_conv = jax.block_until_ready(res0.y)
    iters_from_start = int(res0.iterations)

    grad_fn = jax.jit(jax.grad(loss_aux, has_aux=True))
    fwd_fn = jax.jit(loss_aux)
    _, vjp_fn, _aux = jax.vjp(lambda th: loss_aux(th, y_conv), theta, has_aux=True)
    bwd_fn = jax.jit(lambda f, ct: f(ct))
    one = jnp.ones(())

    growth = tube.growth(G)
    args = (tube.params, growth)
    step = jax.jit(lambda s, a: newton_step(tube.problem, s, a, tube.options))
    s_conv = jax.block_until_ready(newton_init(tube.problem, y_conv, args, tube.options))

    # a start one small load step away (θ − 1e-4), so the forward Newton really iterates
    y_near = jax.block_until_ready(jax.jit(solve)(theta - 1e-4, y_conv).y)
    _, aux_near = jax.block_until_ready(grad_fn(theta, y_near))
    check_converged(aux_near, "gradient call from the nearby start")
    near_iters = int(aux_near.iterations)

    g0, aux = jax.block_until_ready(grad_fn(theta, y_conv))
    check_converged(aux, "gradient call")
    fwd_iters = int(aux.iterations)
    loss_val = float(fwd_fn(theta, y_conv)[0])
    g_adj = float(jax.block_until_ready(bwd_fn(vjp_fn, one))[0][0])
    # finite-difference check of dL/dθ (central, from the reference start)
    h = 1e-5
    lp = float(jax.jit(loss_aux)(theta + h, y_conv)[0])
    lm = float(jax.jit(loss_aux)(theta - h, y_conv)[0])
    fd = (lp - lm) / (2 * h)

    pieces = [
        ("gradient", lambda: jax.block_until_ready(grad_fn(theta, y_conv))),
        ("gradient_from_nearby_start", lambda: jax.block_until_ready(grad_fn(theta, y_near))),
        ("forward_only", lambda: jax.block_until_ready(fwd_fn(theta, y_conv))),
        ("adjoint_only", lambda: jax.block_until_ready(bwd_fn(vjp_fn, one))),
        ("newton_step", lambda: jax.block_until_ready(step(s_conv, args))),
    ]
    for _, fn in pieces:  # warm-up / compile
        fn()
    samples = {n: [] for n, _ in pieces}
    for _ in range(reps):
        for n, fn in pieces:
            samples[n].append(timed(fn))
    out = {n: stats(s) for n, s in samples.items()}

    def ratio(a, b):
        per = [x / y for x, y in zip(samples[a], samples[b])]
        return {"median_of_round_ratios": float(np.median(per)),
                "ratio_of_medians": out[a]["median_s"] / out[b]["median_s"],
                "ratio_of_minima": out[a]["min_s"] / out[b]["min_s"], "per_round": per}

    out["ratios"] = {"gradient_over_newton_step": ratio("gradient", "newton_step"),
                     "gradient_from_nearby_start_over_newton_step":
                         ratio("gradient_from_nearby_start", "newton_step"),
                     "adjoint_only_over_newton_step": ratio("adjoint_only", "newton_step"),
                     "forward_only_over_newton_step": ratio("forward_only", "newton_step")}
    out["forward_newton_iterations_in_gradient_call"] = fwd_iters
    out["forward_newton_iterations_from_nearby_start"] = near_iters
    out["newton_iterations_from_reference_start"] = iters_from_start
    out["loss_mean_inner_radius"] = loss_val
    out["dloss_dtheta"] = {"grad": float(g0[0]), "vjp_backward": g_adj, "central_fd_h1e-5": fd}
    out["rounds"] = reps
    return out


def bench_fits(tube, fine_tube, repeats, anisotropic=True):
    """(c): uniform and anisotropic fits of a synthetic contour from the finer mesh."""
    f = gf.uniform()
    clean = inv.synthesize(fine_tube, f, f.from_natural([G]))
    a = float(np.mean(np.linalg.norm(clean, axis=1)))
    noise = 0.01 * a
    obs_pts = clean + np.random.default_rng(0).normal(0.0, noise, size=clean.shape)
    obs = inv.Observation(contour=obs_pts, noise=noise)
    out = {"synthetic": {"mesh": [fine_tube.mesh.n_theta, fine_tube.mesh.n_r],
                         "n_points": int(obs_pts.shape[0]), "inner_radius": a,
                         "noise_sigma": noise, "seed": 0}}
    for name, field, kw in (("uniform", gf.uniform(), {}),
                            ("anisotropic", gf.anisotropic(), {"max_steps": 20}))[:2 if anisotropic else 1]:
        t0 = time.perf_counter()
        prob = inv.InverseProblem(tube, field, obs)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", inv.NonIdentifiableWarning)
            res = inv.fit(prob, **kw)
            cold = time.perf_counter() - t0
            warm = [timed(lambda: inv.fit(prob, **kw)) for _ in range(repeats)] or [float("nan")]
        out[name] = {
            "cold_s": cold, "warm": stats(warm), "fit_internal_wall_time_s": res.wall_time_s,
            "iterations": res.iterations, "message": res.message, "value": res.value,
            "sigma": res.sigma, "identifiable": res.identifiable,
            "non_identifiable": [d["combination"] for d in res.non_identifiable],
            "loss_history": res.loss_history, "fit_kwargs": kw,
        }
    return out


FOURIER_TRUE = [1.1, 0.02, -0.015, 0.01, 0.02, -0.02, 0.01]  # g0, a1, b1, a2, b2, a3, b3


def bench_fourier(fit_mesh, data_mesh, seeds):
    """(d): a g(θ) field with 3 Fourier modes: synthetic contour (192 points) from
    ``data_mesh``, fitted on ``fit_mesh``: noise-free (bias of the method and the meshes), then
    with 1 % noise for each seed (calibration of the reported σ: the fraction of coefficients
    within 2σ, and the mean of z² = ((estimate − true)/σ)², which is 1 for a calibrated σ)."""
    f = gf.fourier(3)
    data_tube = jaxgrow.ConfinedTube(jaxgrow.annulus_mesh(AB, *data_mesh))
    fit_tube = jaxgrow.ConfinedTube(jaxgrow.annulus_mesh(AB, *fit_mesh))
    clean = inv.synthesize(data_tube, f, f.from_natural(FOURIER_TRUE), n_points=192)
    a = float(np.mean(np.linalg.norm(clean, axis=1)))
    out = {"data_mesh": list(data_mesh), "fit_mesh": list(fit_mesh), "n_points": 192,
           "true": dict(zip(f.names, FOURIER_TRUE)), "noise_sigma": 0.01 * a, "runs": []}
    for seed in [None] + list(range(seeds)):
        pts, noise = clean, 1e-3
        if seed is not None:
            noise = 0.01 * a
            pts = clean + np.random.default_rng(seed).normal(0.0, noise, clean.shape)
        t0 = time.perf_counter()
        res = inv.fit(inv.InverseProblem(fit_tube, f, inv.Observation(contour=pts, noise=noise)))
        err = {n: res.value[n] - t for n, t in zip(f.names, FOURIER_TRUE)}
        run = {"seed": seed, "time_s": time.perf_counter() - t0, "iterations": res.iterations,
               "error": err, "sigma": res.sigma, "residual_rms": res.residual_rms,
               "max_abs_error": max(abs(v) for v in err.values())}
        if seed is not None:
            run["z"] = {n: err[n] / res.sigma[n] for n in f.names}
        out["runs"].append(run)
        print(f"  fourier:3 seed {seed}: max |error| {run['max_abs_error']:.2e}"
              f" ({run['time_s']:.0f} s)", file=sys.stderr)
    z = np.array([list(r["z"].values()) for r in out["runs"] if r["seed"] is not None])
    if z.size:
        out["calibration"] = {"n_estimates": int(z.size),
                              "fraction_within_2sigma": float(np.mean(np.abs(z) < 2)),
                              "mean_z2": float(np.mean(z**2)),
                              "max_abs_z": float(np.max(np.abs(z)))}
    out["noise_free_max_abs_error"] = out["runs"][0]["max_abs_error"]
    return out


def print_table(res):
    g, fits = res["gradient"], res["fits"]
    ms = lambda s: f"{1e3 * s:.1f} ms"  # noqa: E731
    r = g["ratios"]
    rows = [
        ("problem", f"{res['problem']['n_dofs']} DOFs (n_theta={res['problem']['n_theta']}, "
                    f"n_r={res['problem']['n_r']})"),
        ("gradient (jax.grad through make_equilibrium)",
         f"{ms(g['gradient']['median_s'])} (min {ms(g['gradient']['min_s'])})"),
        ("  forward Newton iterations in that call", str(g["forward_newton_iterations_in_gradient_call"])),
        ("  forward only (equilibrium + loss)", ms(g["forward_only"]["median_s"])),
        ("  adjoint only (jax.vjp backward)", ms(g["adjoint_only"]["median_s"])),
        ("one Newton iteration (newton_step)",
         f"{ms(g['newton_step']['median_s'])} (min {ms(g['newton_step']['min_s'])})"),
        ("gradient / Newton iteration",
         f"{r['gradient_over_newton_step']['median_of_round_ratios']:.2f} "
         f"(target ≤ {TARGET_GRAD_OVER_NEWTON})"),
        ("gradient from a start 1e-4 away in ln g / Newton iteration",
         f"{r['gradient_from_nearby_start_over_newton_step']['median_of_round_ratios']:.2f} "
         f"({g['forward_newton_iterations_from_nearby_start']} forward iterations, "
         f"{ms(g['gradient_from_nearby_start']['median_s'])})"),
        ("adjoint / Newton iteration", f"{r['adjoint_only_over_newton_step']['median_of_round_ratios']:.2f}"),
        ("dL/dθ grad vs central FD", f"{g['dloss_dtheta']['grad']:.6e} vs "
                                     f"{g['dloss_dtheta']['central_fd_h1e-5']:.6e}"),
    ]
    for name in [n for n in ("uniform", "anisotropic") if n in fits]:
        fr = fits[name]
        rows.append((f"{name} fit: cold (incl. compile) / warm",
                     f"{fr['cold_s']:.1f} s / {fr['warm']['median_s']:.1f} s, "
                     f"{fr['iterations']} it, {fr['message']}"))
        rows.append((f"  {name} estimate", ", ".join(
            f"{k} = {v:.5f} ± {fr['sigma'][k]:.2g}" for k, v in fr["value"].items())))
    fo = fits.get("fourier3")
    if fo:
        rows.append(("fourier:3 noise-free max |error|", f"{fo['noise_free_max_abs_error']:.2e}"
                     f" (data {fo['data_mesh']}, fit {fo['fit_mesh']})"))
        if "calibration" in fo:
            c = fo["calibration"]
            rows.append(("fourier:3 with 1 % noise: within 2σ / mean z²",
                         f"{c['fraction_within_2sigma']:.2f} / {c['mean_z2']:.2f} "
                         f"({c['n_estimates']} estimates, max |z| {c['max_abs_z']:.2f})"))
    w = max(len(a) for a, _ in rows)
    for a, b in rows:
        print(f"{a:<{w}}  {b}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small mesh, few repeats, uniform fit only (~70 s)")
    ap.add_argument("--out", type=Path, default=None,
                    help="output JSON (default benchmarks/results/inverse.json, "
                         "inverse_quick.json with --quick)")
    ap.add_argument("--seeds", type=int, default=10,
                    help="noisy Fourier fits for the calibration of sigma (default 10)")
    opts = ap.parse_args(argv)
    if opts.quick:
        (n_t, n_r), fine, reps, fit_reps = (48, 6), (64, 8), 5, 0
    else:
        (n_t, n_r), fine, reps, fit_reps = (128, 16), (192, 24), 21, 1
    out_path = opts.out or HERE / "results" / ("inverse_quick.json" if opts.quick else "inverse.json")
    info = machine_info()
    tube = jaxgrow.ConfinedTube(jaxgrow.annulus_mesh(AB, n_theta=n_t, n_r=n_r))
    fine_tube = jaxgrow.ConfinedTube(jaxgrow.annulus_mesh(AB, n_theta=fine[0], n_r=fine[1]))
    print(f"mesh {n_t}x{n_r}: {tube.mesh.n_dofs} DOFs", file=sys.stderr)
    print("[1/3] gradient vs Newton iteration ...", file=sys.stderr)
    grad = bench_gradient(tube, reps)
    print("[2/3] fits ...", file=sys.stderr)
    fits = bench_fits(tube, fine_tube, fit_reps, anisotropic=not opts.quick)
    print("[3/3] Fourier field: bias and calibration of sigma ...", file=sys.stderr)
    fits["fourier3"] = bench_fourier((48, 6) if opts.quick else (96, 12),
                                     (64, 8) if opts.quick else (128, 16),
                                     1 if opts.quick else opts.seeds)
    info["load_average_at_end"] = list(__import__("os").getloadavg())
    ratio = grad["ratios"]["gradient_over_newton_step"]["median_of_round_ratios"]
    res = {
        "machine": info,
        "problem": {"ab": AB, "g": G, "n_theta": n_t, "n_r": n_r, "n_dofs": int(tube.mesh.n_dofs),
                    "loss": "mean inner radius", "field": "uniform, theta = [ln g]"},
        "gradient": grad,
        "fits": fits,
        "targets": {"gradient_over_newton_step": {
            "target": TARGET_GRAD_OVER_NEWTON, "relation": "<=", "measured": ratio,
            "met": bool(ratio <= TARGET_GRAD_OVER_NEWTON)}},
    }
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(res, indent=2) + "\n")
    print_table(res)
    print(f"wrote {out_path}", file=sys.stderr)


if __name__ == "__main__":
    main()
