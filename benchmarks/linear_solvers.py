"""Linear-solver backends at 5k, 20k and 80k unknowns: a Newton iteration split into assembly and
solve for each backend, against the bare SciPy factorization and scikit-fem's pipeline.

Problem: the core benchmark's tube (A/B = 0.6, no gap, κ/μ = 3e4, default wall barrier),
grown to g = 1.1 in steps of 0.02 with the default backend; meshes ``annulus_mesh(0.6, n_theta,
n_r)`` with (n_theta, n_r) = (192, 13), (384, 26), (768, 52): 5 376, 20 736 and 81 408 DOFs.

Timed pieces, each a jitted call that blocks until its result is ready, on the converged state
at g = 1.1 (its Hessian H) and the first iterate of the load step 1.08 → 1.1 (the secant
predictor, a typical Newton iterate):

- ``assembly``: ``value_and_grad(E)`` plus the sparse Hessian values;
- ``solve_<backend>``: the backend's ``solve(H, b)`` (analysis reused where the backend keeps it,
  numerical factorization and solve);
- ``newton_<backend>``: one whole ``newton_step`` of a tube using that backend (Hessian, solve,
  rotation projection, step bound, line search, new gradient);
- ``splu``: ``scipy.sparse.linalg.splu(H).solve(b)`` (SuperLU, COLAMD), the bare factorization;
- ``skfem_centroid``, ``skfem_default``: one Newton iteration of the scikit-fem pipeline on the
  same energy (``benchmarks/core.py``'s :class:`SkfemPeer`: JAX-autodiff ``NonlinearForm``
  assembly with the one-point rule and with scikit-fem's default rule, then ``splu``);
- ``element_hessians_jaxgrow`` against ``element_hessians_numpy``: the element part of the
  Hessian alone (6×6 element matrices scattered into the pattern), by jaxgrow's autodiff and by
  a hand-vectorised NumPy closed form of the same matrices (the two agree to round-off, which is
  checked and recorded).

Timing: the pieces run in interleaved rounds (one sample of each per round, the order rotating),
so that load from other processes hits them alike; each ratio is computed within a round, and
its median, minimum and maximum over rounds are reported, with the count of rounds in which
it met the target.

Run:  python benchmarks/linear_solvers.py [--sizes 5k,20k,80k] [--rounds 5]
Writes benchmarks/results/linear_solvers.json (machine, versions, command, date inside).
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import jaxgrow  # noqa: E402
from core import SkfemPeer, machine_info  # noqa: E402
from jaxgrow.energy import element_hessians_u  # noqa: E402
from jaxgrow.solvers.backends import default_linear_solver  # noqa: E402
from jaxgrow.solvers.linear import SparseMatrix  # noqa: E402
from jaxgrow.solvers.newton import newton_init, newton_step  # noqa: E402

SIZES = {"5k": (192, 13), "20k": (384, 26), "80k": (768, 52)}
AB, G_STATE, DG = 0.6, 1.1, 0.02
BACKENDS = ("pardiso", "klu", "spsolve")
TARGETS = {"skfem_over_newton": 10.0, "newton_over_splu": 0.5}  # ≥, ≤ (the issue's)


def numpy_element_hessians(u, triangles, dm_inv, area, e_r, g_r, g_t, mu, kappa):
    """(E, 6, 6) Hessians of |T| det G W(F G⁻¹), W = μ/2 (|Fe|² + 1 − 3 − 2 ln J) + κ/2 ln²J,
    in closed form: ∂²W/∂Fe_iM∂Fe_kN = μ δ_ik δ_MN + (μ − κ ln J) Fe⁻¹_Ni Fe⁻¹_Mk
    + κ Fe⁻¹_Mi Fe⁻¹_Nk, contracted with B = ∇N·G⁻¹ (local dof 2a + i)."""
    ue = u[triangles]  # (E, 3, 2)
    du = np.stack([ue[:, 1] - ue[:, 0], ue[:, 2] - ue[:, 0]], axis=-1)  # (E, 2, 2)
    F = np.eye(2) + du @ dm_inv
    e_t = np.stack([-e_r[:, 1], e_r[:, 0]], axis=-1)
    outer = lambda a: a[:, :, None] * a[:, None, :]  # noqa: E731
    Ginv = outer(e_r) / g_r[:, None, None] + outer(e_t) / g_t[:, None, None]
    Fe = F @ Ginv
    J = Fe[:, 0, 0] * Fe[:, 1, 1] - Fe[:, 0, 1] * Fe[:, 1, 0]
    Finv = np.stack([np.stack([Fe[:, 1, 1], -Fe[:, 0, 1]], -1),
                     np.stack([-Fe[:, 1, 0], Fe[:, 0, 0]], -1)], -2) / J[:, None, None]
    lnJ = np.log(J)
    eye = np.eye(2)
    A = (mu * np.einsum("ik,MN->iMkN", eye, eye)[None]
         + (mu - kappa * lnJ)[:, None, None, None, None] * np.einsum("eNi,eMk->eiMkN", Finv, Finv)
         + kappa * np.einsum("eMi,eNk->eiMkN", Finv, Finv))
    dN = np.stack([-(dm_inv[:, 0] + dm_inv[:, 1]), dm_inv[:, 0], dm_inv[:, 1]], axis=1)  # (E,3,2)
    B = dN @ Ginv  # (E, 3, 2)
    K = np.einsum("eiMkN,eaM,ebN->eaibk", A, B, B)
    return (area * g_r * g_t)[:, None, None] * K.reshape(-1, 6, 6)


def run_size(label, rounds, skfem_default_every):
    n_theta, n_r = SIZES[label]
    mesh = jaxgrow.annulus_mesh(AB, n_theta=n_theta, n_r=n_r)
    tubes = {b: jaxgrow.ConfinedTube(mesh, linear_solver=b) for b in BACKENDS}
    ref = tubes["pardiso"]
    t0 = time.perf_counter()
    path = ref.grow(G_STATE, dg=DG)
    if path.status != "converged":
        raise RuntimeError(f"{label}: growth path failed: {path.message}")
    path_s = time.perf_counter() - t0
    i = len(path.g) - 1
    y = jnp.asarray(path.u[i].ravel())
    y1, y2 = path.u[i - 2].ravel(), path.u[i - 1].ravel()
    dy = jnp.asarray(y2 - y1)
    y_pred = jnp.asarray(y2) + min(1.0, 0.9 * float(ref.max_step(jnp.asarray(y2), dy,
                                                                  ref.params))) * dy
    params, growth = ref.params, ref.growth(G_STATE)
    args = (params, growth)
    vg = jax.jit(jax.value_and_grad(ref.energy))
    hv = jax.jit(lambda y, a: ref.hessian(y, *a).values)
    pattern = ref.pattern
    H = SparseMatrix(jnp.asarray(pattern.rows), jnp.asarray(pattern.cols),
                     jax.block_until_ready(hv(y, args)))
    rhs = jnp.asarray(np.random.default_rng(0).standard_normal(pattern.n_dofs))
    A_csc, b_np = pattern.to_scipy(H.values), np.asarray(rhs)

    # element part of the Hessian alone: jaxgrow (autodiff) and NumPy (closed form)
    tri, geom = ref.triangles, params.geom
    g_r = np.full(mesh.n_elements, G_STATE)
    mu, kappa = float(params.mu), float(params.kappa)
    el_map = np.asarray(pattern.block_maps[0]).reshape(-1)
    el_jax = jax.jit(lambda u: jax.ops.segment_sum(
        element_hessians_u(u, jnp.asarray(tri), geom, jnp.asarray(g_r), jnp.asarray(g_r), mu,
                           kappa).reshape(-1), jnp.asarray(el_map), pattern.nnz))
    u_np = np.asarray(y).reshape(-1, 2)
    u_j = jnp.asarray(u_np)
    geo = {k: np.asarray(getattr(geom, k)) for k in ("dm_inv", "area", "e_r")}

    def el_numpy():
        K = numpy_element_hessians(u_np, np.asarray(tri), geo["dm_inv"], geo["area"],
                                   geo["e_r"], g_r, g_r, mu, kappa)
        return np.bincount(el_map, weights=K.reshape(-1), minlength=pattern.nnz)

    v_jax, v_np = np.asarray(el_jax(u_j)), el_numpy()
    el_diff = float(np.max(np.abs(v_jax - v_np)) / np.max(np.abs(v_jax)))

    solves, steps, st_pred = {}, {}, {}
    for b, t in tubes.items():
        # the pattern a closure constant, as in the package's own solves (its upper-triangle
        # structure is then computed once, at trace time)
        solves[b] = jax.jit(lambda v, r, t=t: t.solver.solve(
            SparseMatrix(pattern.rows, pattern.cols, v), r))
        st_pred[b] = jax.block_until_ready(newton_init(t.problem, y_pred, args, t.options))
        steps[b] = jax.jit(lambda s, a, t=t: newton_step(t.problem, s, a, t.options))
    peer = SkfemPeer(ref, G_STATE)
    peer_default = SkfemPeer(ref, G_STATE, quadrature="default")
    y_np = np.asarray(y_pred)
    peer_parts = {"skfem_centroid": [], "skfem_default": []}

    def peer_iter(p, key):
        def f():
            _, t_asm, _ = p.iteration(y_np)
            peer_parts[key].append(t_asm)
        return f

    pieces = [("assembly", lambda: jax.block_until_ready(vg(y, *args)[1]
                                                      + hv(y, args).sum()), 1)]
    for b in BACKENDS:
        pieces += [(f"solve_{b}", lambda b=b: jax.block_until_ready(solves[b](H.values, rhs)), 1),
                   (f"newton_{b}", lambda b=b: jax.block_until_ready(steps[b](st_pred[b], args)),
                    1)]
    pieces += [("splu", lambda: spla.splu(A_csc).solve(b_np), 1),
               ("skfem_centroid", peer_iter(peer, "skfem_centroid"), 1),
               ("skfem_default", peer_iter(peer_default, "skfem_default"), skfem_default_every),
               ("element_hessians_jaxgrow", lambda: jax.block_until_ready(el_jax(u_j)), 1),
               ("element_hessians_numpy", el_numpy, 1)]
    for _, fn, _ in pieces:  # compile and warm up
        fn()
    for v in peer_parts.values():
        v.clear()
    samples = {name: [] for name, _, _ in pieces}
    for r in range(rounds):
        order = pieces[r % len(pieces):] + pieces[: r % len(pieces)]
        for name, fn, every in order:
            if r % every == 0:
                t1 = time.perf_counter()
                fn()
                samples[name].append(time.perf_counter() - t1)
        print(f"  {label} round {r + 1}/{rounds}", file=sys.stderr, flush=True)

    def summ(xs):
        return {"median_ms": 1e3 * float(np.median(xs)), "min_ms": 1e3 * float(np.min(xs)),
                "max_ms": 1e3 * float(np.max(xs)), "samples_ms": [1e3 * x for x in xs]}

    out = {"mesh": [n_theta, n_r], "n_dofs": pattern.n_dofs, "nnz": pattern.nnz,
           "path_to_g_1.1_s": path_s, "times": {k: summ(v) for k, v in samples.items()},
           "skfem_assembly": {k: summ(v) for k, v in peer_parts.items()},
           "element_hessian_rel_diff_numpy_vs_jaxgrow": el_diff}
    ratios = {}
    n = rounds
    for b in BACKENDS:
        nw = np.asarray(samples[f"newton_{b}"][:n])
        ratios[f"skfem_centroid_over_newton_{b}"] = np.asarray(samples["skfem_centroid"][:n]) / nw
        sd = np.asarray(samples["skfem_default"])
        ratios[f"skfem_default_over_newton_{b}"] = sd / nw[::skfem_default_every][: sd.size]
        ratios[f"newton_{b}_over_splu"] = nw / np.asarray(samples["splu"][:n])
        ratios[f"solve_{b}_over_splu"] = (np.asarray(samples[f"solve_{b}"][:n])
                                          / np.asarray(samples["splu"][:n]))
    ratios["element_hessians_numpy_over_jaxgrow"] = (
        np.asarray(samples["element_hessians_numpy"]) / np.asarray(
            samples["element_hessians_jaxgrow"]))
    out["ratios_per_round"] = {}
    for k, v in ratios.items():
        rec = {"median": float(np.median(v)), "min": float(np.min(v)), "max": float(np.max(v)),
               "rounds": [float(x) for x in v]}
        if k.startswith("skfem"):
            rec["rounds_meeting_target"] = f"{int(np.sum(v >= TARGETS['skfem_over_newton']))}/{v.size}"
        elif k.startswith("newton"):
            rec["rounds_meeting_target"] = f"{int(np.sum(v <= TARGETS['newton_over_splu']))}/{v.size}"
        out["ratios_per_round"][k] = rec
    # the backends agree on the solution (same matrix, same right-hand side)
    x_ref = spla.splu(A_csc).solve(b_np)
    out["solution_rel_diff_to_splu"] = {
        b: float(np.linalg.norm(np.asarray(solves[b](H.values, rhs)) - x_ref) / np.linalg.norm(x_ref))
        for b in BACKENDS}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="5k,20k,80k")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "linear_solvers.json")
    a = ap.parse_args(argv)
    res = {"machine": machine_info(), "default_linear_solver": default_linear_solver(),
           "targets": TARGETS, "sizes": {}}
    from jaxgrow.solvers.pardiso import mkl_threads  # noqa: PLC0415

    res["mkl_threads"] = mkl_threads()
    for label in a.sizes.split(","):
        print(f"== {label}", file=sys.stderr, flush=True)
        res["sizes"][label] = run_size(label, a.rounds, 1 if label != "80k" else 2)
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(res, indent=1))
        r = res["sizes"][label]
        t = {k: v["median_ms"] for k, v in r["times"].items()}
        print(json.dumps({label: {"median_ms": t, "ratio_medians": {
            k: v["median"] for k, v in r["ratios_per_round"].items()}}}, indent=1))
    res["machine"]["load_average_at_end"] = list(__import__("os").getloadavg())
    a.out.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
