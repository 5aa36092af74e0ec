"""Why an anisotropic fit of an axisymmetric observation reports the wrong null direction.

Case (from the issue): A/B = 0.7, no gap, true g_r = g_θ = 1.08; the observed contour is the
deformed inner nodes of a 96×12 forward solve (what ``jaxgrow grow --n-theta 96 --n-r 12``
writes to final.vtu and ``jaxgrow infer --observed summary.json`` reads; ``inv.synthesize``
gives the same points to 3e-15); the fit is ``--params anisotropic --n-theta 48 --n-r 6`` with
the CLI defaults (noise 1e-3, contour_refine 4, L-BFGS, max_steps 40).

What this script measures (all on the 48×6 fit mesh):

1. the fits, for 96×12 data (the issue) and 48×6 data (same mesh): free along every
   direction (``freeze_non_identifiable=False``, how ``jaxgrow infer`` ran before) and as it
   runs now (the direction not identifiable at the start held fixed): estimate, loss history,
   the reported eigenpairs and combination string, the wall contact;
2. state reports at the truth and at each estimate: loss, the period-2 ripple of the inner
   node radii, the outer nodes' wall gaps Rc − |x| against the barrier distance d̂ (contact
   'all' / 'some' / 'none' of the outer nodes within d̂), the Gauss–Newton eigenpairs
   (forward-mode J, checked against a central finite difference) and the angle of the weak
   eigenvector to (1, −1)/√2;
3. the loss along ln g_r + ln g_θ = 2 ln 1.08 versus s = ln(g_r/g_θ) for both data sets, and
   its local minimum over the product at each s (the valley);
4. the off-wall branch: the loss minimised over g_θ at fixed g_r from the estimate downwards;
5. the L-BFGS path of the issue's fit, iterate by iterate, continued past max_steps = 40;
6. the lift-off ratio s* on g_r·g_θ = 1.08² (bisection, fit and data meshes).

Writes benchmarks/results/anisotropic_identifiability.json. About 2.5 minutes on 2 CPU cores.
Run from the repository root:  .venv/bin/python benchmarks/identifiability/anisotropic.py
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

import argparse  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxgrow as jg  # noqa: E402
from jaxgrow import growth_fields as gf  # noqa: E402
from jaxgrow import inverse as inv  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402

AB, G_TRUE = 0.7, 1.08
DATA_MESH, FIT_MESH = (96, 12), (48, 6)
NOISE, REFINE, MAX_STEPS = 1e-3, 4, 40  # the `jaxgrow infer` defaults
NULL = np.array([1.0, -1.0]) / math.sqrt(2.0)  # the documented null direction (1, −1)/√2
HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "results", "anisotropic_identifiability.json")


def _max_normalised(v):
    """The direction as a report that divides by its largest coefficient writes it."""
    v = np.asarray(v) / np.max(np.abs(v))
    return " ".join(f"{c:+.3f}·ln {n}" for c, n in zip(v, ("g_r", "g_theta")) if abs(c) > 1e-3)


def angle_deg(v, w=NULL):
    """Angle (degrees, 0–90) between the lines spanned by v and w."""
    c = abs(float(np.dot(v, w))) / (np.linalg.norm(v) * np.linalg.norm(w))
    return float(np.degrees(np.arccos(min(1.0, c))))


def _contact(gap, dhat):
    """'all' / 'some' / 'none' of the outer nodes within the barrier distance d̂ of the wall
    (the barrier acts only there: 'none' means no wall force at all)."""
    n = int(np.sum(gap < dhat))
    return "all" if n == gap.size else ("none" if n == 0 else "some")


class Evaluator:
    """Equilibrium, whitened residuals and their θ-Jacobian on the fit mesh for a given observed
    contour (the same residuals as InverseProblem.residuals_of_state, with the contour an
    argument so that one compilation serves both data sets of equal size)."""

    def __init__(self, prob: inv.InverseProblem):
        self.prob = prob
        self.dhat = float(prob.params.dhat)
        self.rc = float(prob.params.wall_radius)

        def residuals(theta, y0, contour):
            y = prob.solve(theta, y0).y
            inner, _ = prob.contours(y)
            return inv.signed_distances(contour, inv.trig_refine(inner, REFINE)) / NOISE

        self._solve = jax.jit(prob.solve)
        self._res = jax.jit(residuals)
        self._jac = jax.jit(jax.jacfwd(residuals))

    def report(self, theta, y0, contour, fd_check=False):
        th = jnp.asarray(theta, jnp.float64)
        sol = self._solve(th, y0)
        y = sol.y
        c = jnp.asarray(contour)
        r = np.asarray(self._res(th, y, c))
        J = np.asarray(self._jac(th, y, c))
        inner, outer = (np.asarray(v) for v in self.prob.contours(y))
        gap = self.rc - np.linalg.norm(outer, axis=1)
        rin = np.linalg.norm(inner, axis=1)
        lam, V = np.linalg.eigh(J.T @ J)
        v = V[:, 0] * np.sign(V[0, 0] if abs(V[0, 0]) > 1e-12 else 1.0)
        g = np.exp(np.asarray(th))
        out = {
            "g_r": float(g[0]), "g_theta": float(g[1]), "product": float(g[0] * g[1]),
            "s_ln_ratio": float(th[0] - th[1]), "newton_status": int(sol.status),
            "loss": float(0.5 * np.mean(r**2)), "residual_rms_B": float(np.sqrt(np.mean(r**2)) * NOISE),
            "residual_mean_B": float(np.mean(r) * NOISE),
            "inner_node_radius_mean": float(rin.mean()),
            "inner_node_radius_ripple_pp": float(rin.max() - rin.min()),
            "wall_gap_min": float(gap.min()), "wall_gap_max": float(gap.max()),
            "dhat": self.dhat, "outer_nodes_within_dhat": int(np.sum(gap < self.dhat)),
            "n_outer_nodes": int(gap.size), "on_wall": bool(np.all(gap < self.dhat)),
            "contact": _contact(gap, self.dhat),
            "gn_eigenvalues": lam.tolist(), "gn_relative_small": float(lam[0] / lam[1]),
            "weak_eigenvector_unit": v.tolist(),
            "weak_angle_to_(1,-1)_deg": angle_deg(v),
            "stiff_eigenvector_unit": V[:, 1].tolist(),
            "reported_string_max_normalised": _max_normalised(V[:, 0]),
        }
        if fd_check:  # central FD of the residuals (same warm start), h = 1e-5 in ln g
            h = 1e-5
            Jfd = np.stack([(np.asarray(self._res(th + h * e, y, c))
                             - np.asarray(self._res(th - h * e, y, c))) / (2 * h)
                            for e in jnp.eye(2)], axis=1)
            lf, Vf = np.linalg.eigh(Jfd.T @ Jfd)
            out["fd_check_h1e-5"] = {
                "rel_diff_J": float(np.linalg.norm(J - Jfd) / np.linalg.norm(Jfd)),
                "gn_eigenvalues_fd": lf.tolist(),
                "weak_angle_to_(1,-1)_deg_fd": angle_deg(Vf[:, 0]),
                "angle_between_weak_vectors_deg": angle_deg(Vf[:, 0], V[:, 0])}
        return out, y

    def _loss(self, th, y0, c):
        sol = self._solve(jnp.asarray(th), y0)
        if int(sol.status) != 0:  # retry from the reference state, as fit() does
            sol = self._solve(jnp.asarray(th), self.prob.y_init)
        r = np.asarray(self._res(jnp.asarray(th), sol.y, c))
        return float(0.5 * np.mean(r**2)), r, sol.y

    def line_min(self, theta_of, u0, y0, contour, d_theta, iters=30):
        """min over u of L(theta_of(u)) by Gauss–Newton in u with step halving (monotone),
        from u0; d_theta = dθ/du (2,). Returns (u, loss, y)."""
        c = jnp.asarray(contour)
        u = u0
        L0, r, y = self._loss(theta_of(u), y0, c)
        for _ in range(iters):
            j = np.asarray(self._jac(jnp.asarray(theta_of(u)), y, c)) @ np.asarray(d_theta)
            du = -float(j @ r) / float(j @ j)
            a = 1.0
            while a > 1e-4:
                Ln, rn, yn = self._loss(theta_of(u + a * du), y, c)
                if Ln < L0:
                    break
                a *= 0.5
            else:
                break
            u, L0, r, y = u + a * du, Ln, rn, yn
            if abs(a * du) < 1e-11:
                break
        return u, L0, y

    def profile(self, s, t0, y0, contour):
        """min over t = ln(g_r g_θ) of the loss at fixed s = ln(g_r/g_θ) (a local minimum,
        found from t0 = ln 1.08²: the on-wall valley)."""
        t, L, y = self.line_min(lambda t: [(t + s) / 2, (t - s) / 2], t0, y0, contour,
                                [0.5, 0.5])
        _, outer = self.prob.contours(y)
        gap = self.rc - np.linalg.norm(np.asarray(outer), axis=1)
        return {"loss_min_over_product": L, "product_at_min": math.exp(t),
                "wall_gap_min_at_min": float(gap.min()), "wall_gap_max_at_min": float(gap.max())}


def scan(ev, contour, s_values, label):
    """Loss etc. along ln g_r + ln g_θ = 2 ln G_TRUE, warm-started point to point from s = 0."""
    t = 2 * math.log(G_TRUE)
    rows = {}
    y0 = ev.prob.y_init
    order = np.argsort(np.abs(s_values))  # start at s = 0, walk outwards on both sides
    ys = {}
    for i in order:
        s = float(s_values[i])
        near = min(ys, key=lambda k: abs(k - s)) if ys else None
        start = ys[near] if near is not None else y0
        rep, y = ev.report([(t + s) / 2, (t - s) / 2], start, contour)
        rep.update(ev.profile(s, t, y, contour))
        rows[s] = rep
        ys[s] = y
    out = [rows[float(s)] for s in s_values]
    print(f"\nscan at fixed g_r·g_θ = {G_TRUE**2:.4f}, {label}:")
    print("   s=ln(gr/gθ)  loss      ripple_pp  gap_min   gap_max  contact angle(1,-1) | "
          "min over product: loss  product   gap_min   gap_max")
    for r in out:
        print(f"  {r['s_ln_ratio']:+.4f}  {r['loss']:.4e}  {r['inner_node_radius_ripple_pp']:.2e}  "
              f"{r['wall_gap_min']:.2e}  {r['wall_gap_max']:.2e}  {r['contact']:5s}  "
              f"{r['weak_angle_to_(1,-1)_deg']:6.2f}   | {r['loss_min_over_product']:.4e}  "
              f"{r['product_at_min']:.5f}  {r['wall_gap_min_at_min']:.2e}  "
              f"{r['wall_gap_max_at_min']:.2e}")
    return out


def free_branch(ev, contour, theta_start, g_r_values, label):
    """The loss minimised over ln g_θ at fixed g_r, walking from the estimate (lift-off) to
    smaller g_r: the off-wall family of states that match the contour."""
    c = jnp.asarray(contour)
    y = ev._solve(jnp.asarray(theta_start), ev.prob.y_init).y
    lgt = float(theta_start[1])
    rows = []
    for gr in g_r_values:
        lgr = math.log(gr)
        lgt, L, y = ev.line_min(lambda u: [lgr, u], lgt, y, contour, [0.0, 1.0])
        rep, y = ev.report([lgr, lgt], y, c)
        rows.append(rep)
    print(f"\noff-wall branch (loss minimised over g_θ at fixed g_r), {label}:")
    print("   g_r     g_θ       product   loss      ripple_pp gap_min   gap_max   angle(1,-1)")
    for r in rows:
        print(f"  {r['g_r']:.3f}  {r['g_theta']:.5f}  {r['product']:.5f}  {r['loss']:.4e}  "
              f"{r['inner_node_radius_ripple_pp']:.2e}  {r['wall_gap_min']:.2e}  "
              f"{r['wall_gap_max']:.2e}  {r['weak_angle_to_(1,-1)_deg']:6.2f}")
    return rows


def trajectory(prob, ev, contour, max_steps):
    """The iterates of inv.fit (same loop: L-BFGS step, warm start, retry from y_init, ftol
    test recorded but not applied), with s, product, wall gap and weak-vector angle."""
    theta = prob.initial_guess()
    opt, opt_step = prob.optimizer_step("lbfgs", 0.01)
    state = jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype=a.dtype), opt.init(theta))
    (value, res), grad = prob._vg(theta, prob.y_init)
    c = jnp.asarray(contour)
    rows = []

    def record(k, theta, value, y, grad):
        inner, outer = prob.contours(y)
        gap = ev.rc - np.linalg.norm(np.asarray(outer), axis=1)
        J = np.asarray(ev._jac(theta, y, c))
        lam, V = np.linalg.eigh(J.T @ J)
        th = np.asarray(theta)
        rows.append({"iteration": k, "g_r": float(np.exp(th[0])), "g_theta": float(np.exp(th[1])),
                     "s_ln_ratio": float(th[0] - th[1]), "product": float(np.exp(th.sum())),
                     "loss": float(value), "grad_inf": float(jnp.max(jnp.abs(grad))),
                     "wall_gap_min": float(gap.min()), "wall_gap_max": float(gap.max()),
                     "on_wall": bool(np.all(gap < ev.dhat)), "contact": _contact(gap, ev.dhat),
                     "weak_angle_to_(1,-1)_deg": angle_deg(V[:, 0])})

    record(0, theta, value, res.y, grad)
    for k in range(1, max_steps + 1):
        y0 = res.y
        theta_new, state = opt_step(theta, state, y0, value, grad)
        (v_new, res_new), g_new = prob._vg(theta_new, y0)
        if int(res_new.status) != 0:
            (v_new, res_new), g_new = prob._vg(theta_new, prob.y_init)
        if not bool(jnp.isfinite(v_new)):
            break
        theta, value, res, grad = theta_new, v_new, res_new, g_new
        record(k, theta, value, res.y, grad)
        if float(jnp.max(jnp.abs(grad))) <= 1e-7:
            break
    for a, b in zip(rows[:-1], rows[1:]):
        b["rel_loss_change"] = abs(a["loss"] - b["loss"]) / abs(b["loss"])
    return rows


def detach_ratio(tube, lo=0.0, hi=0.4, n=14):
    """s* where the smallest wall gap first exceeds d̂ along the fixed-product line
    g_r·g_θ = 1.08² (bisection), on ``tube``'s mesh."""
    from jaxgrow.equilibrium import make_equilibrium, tube_params

    params = tube_params(tube)
    eq = jax.jit(make_equilibrium(tube))
    af = gf.anisotropic()
    rc, dhat = float(params.wall_radius), float(params.dhat)
    outer_nodes = np.asarray(tube.outer_nodes)
    t = 2 * math.log(G_TRUE)
    y = eq(params, af.growth(jnp.asarray([t / 2, t / 2]), params, tube.mesh),
           tube.initial_displacement(params)).y
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        th = jnp.asarray([(t + mid) / 2, (t - mid) / 2])
        sol = eq(params, af.growth(th, params, tube.mesh), y)
        x = np.asarray(params.X + sol.y.reshape(-1, 2))[outer_nodes]
        gmin = rc - float(np.min(np.linalg.norm(x, axis=1)))
        if gmin > dhat:
            hi = mid
        else:
            lo, y = mid, sol.y
    return 0.5 * (lo + hi)


def fit_summary(res: inv.FitResult):
    lam, V = res.eigenvalues, res.eigenvectors
    return {"value": res.value, "product": res.value["g_r"] * res.value["g_theta"],
            "product_rel_error": res.value["g_r"] * res.value["g_theta"] / G_TRUE**2 - 1,
            "theta": res.theta.tolist(), "s_ln_ratio": float(res.theta[0] - res.theta[1]),
            "iterations": res.iterations, "message": res.message,
            "residual_rms_B": res.residual_rms, "loss_history": res.loss_history,
            "gn_eigenvalues": lam.tolist(), "eigenvectors_columns": V.T.tolist(),
            "non_identifiable": res.non_identifiable,
            "weak_angle_to_(1,-1)_deg": angle_deg(V[:, 0]),
            "wall_time_s": res.wall_time_s}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--s-values", type=float, nargs="+",
                    default=[-0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2, 0.21, 0.22,
                             0.23, 0.24, 0.25, 0.3, 0.4])
    ap.add_argument("--long-steps", type=int, default=120,
                    help="iterations of the recorded L-BFGS path (fit() stops at 40)")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    uf, af = gf.uniform(), gf.anisotropic()

    # data: the deformed inner nodes of a uniform-growth forward solve (= jaxgrow grow's VTU)
    data = {}
    for name, mesh in (("mismatched_96x12", DATA_MESH), ("same_mesh_48x6", FIT_MESH)):
        tube = jg.ConfinedTube(jg.annulus_mesh(AB, *mesh))
        data[name] = inv.synthesize(tube, uf, uf.from_natural([G_TRUE]))
    fit_tube = jg.ConfinedTube(jg.annulus_mesh(AB, *FIT_MESH))
    result = {"case": {"ab": AB, "g_true": G_TRUE, "data_mesh": DATA_MESH, "fit_mesh": FIT_MESH,
                       "noise": NOISE, "contour_refine": REFINE, "max_steps": MAX_STEPS,
                       "method": "lbfgs", "params": "anisotropic",
                       "cli_equivalent": ["jaxgrow grow --ab 0.7 --g-max 1.08 --n-theta 96 "
                                          "--n-r 12 --out OBS",
                                          "jaxgrow infer --observed OBS/summary.json --params "
                                          "anisotropic --n-theta 48 --n-r 6 --out FIT"]}}

    # 1. the fits, free to move along every direction (freeze_non_identifiable=False)
    fits, probs = {}, {}
    for name, c in data.items():
        prob = inv.InverseProblem(fit_tube, af, inv.Observation(contour=c, noise=NOISE),
                                  contour_refine=REFINE)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", inv.NonIdentifiableWarning)
            res = inv.fit(prob, method="lbfgs", max_steps=MAX_STEPS, freeze_non_identifiable=False)
            frozen = inv.fit(prob, method="lbfgs", max_steps=MAX_STEPS)  # the default
        result.setdefault("fits_frozen_at_start", {})[name] = dict(
            fit_summary(frozen), frozen=frozen.frozen, wall_contact=frozen.wall_contact)
        print(f"fit {name} (default, frozen {frozen.frozen}): g_r={frozen.value['g_r']:.6f} "
              f"g_θ={frozen.value['g_theta']:.6f}, {frozen.message}, {frozen.iterations} "
              f"iterations; outer nodes on the wall {frozen.wall_contact['n_in_contact']}/"
              f"{frozen.wall_contact['n_outer']}")
        fits[name], probs[name] = res, prob
        s = fit_summary(res)
        result.setdefault("fits", {})[name] = s
        print(f"fit {name}: g_r={res.value['g_r']:.5f} g_θ={res.value['g_theta']:.5f} "
              f"product err {s['product_rel_error']:+.2e}, {res.message}; reported "
              f"{[d['combination'] for d in res.non_identifiable]}, weak-vector angle to (1,-1) "
              f"{s['weak_angle_to_(1,-1)_deg']:.1f}°")

    # 2. state reports
    ev = Evaluator(probs["mismatched_96x12"])
    c_mm, c_sm = data["mismatched_96x12"], data["same_mesh_48x6"]
    th_true = [math.log(G_TRUE)] * 2
    y_init = ev.prob.y_init
    states = {}
    states["truth_mismatched"], y_true = ev.report(th_true, y_init, c_mm, fd_check=True)
    est = fits["mismatched_96x12"]
    states["estimate_mismatched"], _ = ev.report(est.theta, jnp.asarray(est.y), c_mm,
                                                 fd_check=True)
    states["estimate_mismatched_cold_start"], _ = ev.report(est.theta, y_init, c_mm)
    ev_sm = Evaluator(probs["same_mesh_48x6"])
    states["truth_same_mesh"], _ = ev_sm.report(th_true, y_init, c_sm)
    est_sm = fits["same_mesh_48x6"]
    states["estimate_same_mesh"], _ = ev_sm.report(est_sm.theta, jnp.asarray(est_sm.y), c_sm)
    result["states"] = states
    for k, r in states.items():
        print(f"{k:32s} g=({r['g_r']:.4f},{r['g_theta']:.4f}) loss={r['loss']:.4e} "
              f"gap {r['wall_gap_min']:.2e}..{r['wall_gap_max']:.2e} (d̂={r['dhat']:.2e}) "
              f"λ={r['gn_eigenvalues'][0]:.3e},{r['gn_eigenvalues'][1]:.3e} "
              f"weak v={np.round(r['weak_eigenvector_unit'], 4)} "
              f"angle {r['weak_angle_to_(1,-1)_deg']:.2f}°  '{r['reported_string_max_normalised']}'")

    # 3. loss scans along the fixed-product line, and the off-wall branch
    s_values = np.array(args.s_values)
    result["scan_fixed_product"] = {
        "product": G_TRUE**2, "s_values": s_values.tolist(),
        "note": "loss at g_r·g_θ = 1.08²; loss_min_over_product: local minimum over the product "
                "at that s, by Gauss–Newton from 1.08² (the valley)",
        "mismatched_96x12": scan(ev, c_mm, s_values, "data 96×12, fit 48×6"),
        "same_mesh_48x6": scan(ev_sm, c_sm, s_values, "data 48×6, fit 48×6")}
    g_r_values = [1.216, 1.20, 1.18, 1.15, 1.12, 1.10, 1.08, 1.05, 1.0]
    result["off_wall_branch"] = {
        "note": "loss minimised over ln g_θ at fixed g_r, from the mismatched estimate",
        "g_r_values": g_r_values,
        "mismatched_96x12": free_branch(ev, c_mm, est.theta, g_r_values, "data 96×12, fit 48×6")}

    # 4. the L-BFGS path of the mismatched fit, continued past max_steps
    traj = trajectory(probs["mismatched_96x12"], ev, c_mm, args.long_steps)
    first_off = next((r["iteration"] for r in traj if r["contact"] != "all"), None)
    first_free = next((r["iteration"] for r in traj if r["contact"] == "none"), None)
    at40 = traj[min(MAX_STEPS, len(traj) - 1)]
    result["trajectory_mismatched"] = {
        "note": "the iterates of inv.fit's loop (ftol not applied) for the mismatched data",
        "first_iteration_not_all_in_contact": first_off,
        "first_iteration_no_contact": first_free,
        "theta_at_max_steps_matches_fit": bool(abs(at40["g_r"] - est.value["g_r"]) < 1e-9),
        "iterates": traj}
    print("\nL-BFGS path (mismatched data):")
    print("  it   g_r      g_θ      product   s        loss        |ΔL|/L     gap_min   "
          "contact angle(1,-1)")
    for r in traj:
        if r["iteration"] <= 5 or r["iteration"] % 5 == 0 or r is traj[-1] \
                or r["iteration"] in (first_off, first_free):
            print(f"  {r['iteration']:3d}  {r['g_r']:.5f}  {r['g_theta']:.5f}  {r['product']:.5f}  "
                  f"{r['s_ln_ratio']:+.4f}  {r['loss']:.6e}  {r.get('rel_loss_change', 0):.1e}  "
                  f"{r['wall_gap_min']:.2e}  {r['contact']:5s}  "
                  f"{r['weak_angle_to_(1,-1)_deg']:6.2f}")

    # 5. detachment threshold on both meshes
    result["detachment"] = {
        "definition": "smallest s = ln(g_r/g_θ) on g_r·g_θ = 1.08² where min(Rc − |x_outer|) "
                      "exceeds the barrier distance d̂ (no outer node feels the wall)"}
    for name, mesh in (("fit_48x6", FIT_MESH), ("data_96x12", DATA_MESH)):
        s_star = detach_ratio(jg.ConfinedTube(jg.annulus_mesh(AB, *mesh)))
        result["detachment"][name] = {
            "s_star_ln_ratio": s_star, "g_r_over_g_theta": math.exp(s_star),
            "g_r": G_TRUE * math.exp(s_star / 2), "g_theta": G_TRUE * math.exp(-s_star / 2)}
        print(f"detachment on {name}: s* = {s_star:.4f} (g_r/g_θ = {math.exp(s_star):.4f})")

    st, sc = result["states"], result["scan_fixed_product"]["mismatched_96x12"]
    val = {r["s_ln_ratio"]: r["loss_min_over_product"] for r in sc}
    result["summary"] = {
        "truth": {k: st["truth_mismatched"][k] for k in (
            "gn_eigenvalues", "weak_eigenvector_unit", "weak_angle_to_(1,-1)_deg",
            "wall_gap_min", "wall_gap_max", "dhat", "contact", "loss")},
        "estimate": {k: st["estimate_mismatched"][k] for k in (
            "g_r", "g_theta", "product", "gn_eigenvalues", "weak_eigenvector_unit",
            "weak_angle_to_(1,-1)_deg", "reported_string_max_normalised", "wall_gap_min",
            "wall_gap_max", "dhat", "contact", "loss")},
        "estimate_small_eigenvalue_spread": {
            "jacfwd_warm": st["estimate_mismatched"]["gn_eigenvalues"][0],
            "jacfwd_cold_start": st["estimate_mismatched_cold_start"]["gn_eigenvalues"][0],
            "central_fd_h1e-5": st["estimate_mismatched"]["fd_check_h1e-5"]["gn_eigenvalues_fd"][0],
            "fit_report": fits["mismatched_96x12"].eigenvalues[0]},
        "valley_loss_vs_s_mismatched": val,
        "lift_off_s_star": result["detachment"]["fit_48x6"]["s_star_ln_ratio"],
        "same_mesh_fit": result["fits"]["same_mesh_48x6"]["value"],
        "path_at_iteration_3": traj[3] if len(traj) > 3 else None,
        "path_last": traj[-1],
    }
    result["wall_time_s"] = time.perf_counter() - t_start
    result["provenance"] = provenance()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_json(args.out, result)
    print(f"wrote {os.path.abspath(args.out)} ({result['wall_time_s']:.0f} s)")


if __name__ == "__main__":
    main()
