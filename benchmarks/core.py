"""Core performance benchmark of jaxgrow on one fixed problem.

Problem. A plane-strain neo-Hookean tube, A/B = 0.6, grows isotropically (G = g·I) inside a
rigid circular wall with no initial gap, g = 1 → 1.2 in steps of 0.01. Mesh:
``jaxgrow.annulus_mesh(0.6, n_theta=384, n_r=26)`` (the default alternating P1 triangulation, grading 1.5):
10 368 nodes, 20 736 DOFs, 19 968 triangles. Model: ``ConfinedTube(mesh)`` with defaults
(κ/μ = 3e4, IPC wall barrier, Newton rtol 1e-9). ``--quick`` uses n_theta=64, n_r=8
(1 152 DOFs) and fewer repeats, as a smoke test that runs in well under a minute.

What is measured (all times are wall clock, medians over repeats). The per-iteration pieces
are timed in interleaved rounds (one sample of each piece per round), so that load from other
processes hits them alike; a ratio is the median over rounds of the ratio in the round.

1. Compile time of the jitted Newton solve (first call minus a warm call with the same
   arguments), the whole growth path ``tube.grow(1.2, dg=0.01)`` after warm-up, Newton
   iterations per load step and the final residual.
2. One Newton iteration split into assembly (jitted ``jax.value_and_grad(tube.energy)`` and
   the sparse Hessian values of ``tube.hessian``) and the KLU linear solve
   (``jaxgrow.solvers.linear.sparse_solve``: analysis + factorisation + solve), at the
   converged state g = 1.1; and one full jitted ``newton_step`` (Hessian, solve, rotation
   projection, step bound, line search, new gradient), which the ratios use. It is timed
   from the first iterate of the load step 1.09 → 1.1 (grow()'s secant predictor, the
   typical iteration) and, as a check, from the converged state.
3. Floor: ``scipy.sparse.linalg.splu`` factor + solve of the same matrix (default options,
   and ``permc_spec="MMD_AT_PLUS_A"`` as extra information).
4. Peer: scikit-fem assembling the same energy on the same mesh with its JAX-based
   ``skfem.autodiff.NonlinearForm(hessian=True)`` (one-point quadrature, exact for P1), plus
   the same wall barrier and diagonal shift in closed form (NumPy); one peer iteration is
   assemble (K, residual) + ``splu`` solve. The peer Hessian and gradient are checked
   against jaxgrow's (relative Frobenius / 2-norm), which proves the energies are the same.
5. Peak memory: ``ru_maxrss`` of the process before and after the path, and the bytes held
   in live JAX arrays after the path.
6. When Intel MKL PARDISO is installed (the ``pardiso`` extra), items 1-2 again for
   ``ConfinedTube(mesh, linear_solver="pardiso")`` (the same model with PARDISO's symmetric
   LDLᵀ, the analysis reused between solves), timed in the same interleaved rounds, and the
   same ratios for it (keys ending in ``_pardiso``). ``--no-pardiso`` skips it.

Results go to ``benchmarks/results/core.json`` (``core_quick.json`` with ``--quick``) together
with the machine, the package versions, the date and the command line; a table is printed.

Run from the repository root:  ``/work/venv/bin/python benchmarks/core.py [--quick]``.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # before anything that solves is imported

import argparse  # noqa: E402
import datetime  # noqa: E402
import importlib.metadata  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import shlex  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

import jaxgrow  # noqa: E402
from jaxgrow.solvers.backends import sparse_solve  # noqa: E402
from jaxgrow.solvers.linear import SparseMatrix  # noqa: E402
from jaxgrow.solvers.newton import newton_init, newton_step  # noqa: E402

HERE = Path(__file__).resolve().parent
AB = 0.6
G_MAX, DG = 1.2, 0.01
G_STATE = 1.1  # state at which the per-iteration pieces are timed

TARGETS = {
    "newton_iteration_over_splu": 1.3,  # ≤
    "skfem_iteration_over_newton_iteration": 10.0,  # ≥
    "path_time_s": 30.0,  # ≤
}


# --------------------------------------------------------------------------- helpers
def timed(fn):
    """Seconds taken by fn() (fn must block until its result is ready)."""
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def stats(samples):
    s = [float(x) for x in samples]
    return {"median_s": float(np.median(s)), "min_s": min(s), "samples_s": s}


def maxrss_mib():
    """Peak resident set size of this process so far (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def live_jax_bytes():
    return int(sum(a.nbytes for a in jax.live_arrays()))


def machine_info():
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass

    def version(pkg):
        try:
            return importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            return None

    try:
        root = HERE.parent
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                                text=True, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--", "jaxgrow"], cwd=root,
                                    capture_output=True, text=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = None, None
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_model": cpu,
        "cpu_count": os.cpu_count(),
        "cpus_available": len(os.sched_getaffinity(0)),
        "load_average_at_start": list(os.getloadavg()),
        "python": platform.python_version(),
        "versions": {p: version(p) for p in
                     ("jax", "jaxlib", "klujax", "scipy", "scikit-fem", "numpy", "mkl",
                      "pardiso-mkl-jax", "jaxgrow")},
        "mkl_num_threads_env": os.environ.get("MKL_NUM_THREADS"),
        "jax_backend": jax.default_backend(),
        "git_commit": commit,
        "jaxgrow_dirty": dirty,
        "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "command": shlex.join([sys.executable] + sys.argv),
    }


# --------------------------------------------------------------------------- jaxgrow
def bench_compile_and_path(tube, path_repeats):
    """Items 1 and 5: compile time, whole path, iterations, residual, memory."""
    params = tube.params
    y0 = jax.block_until_ready(tube.initial_displacement(params))
    growth = jax.block_until_ready(tube.growth(1.0))
    solve = tube.solve_fn  # the jitted Newton solve
    t_first = timed(lambda: jax.block_until_ready(solve(y0, params, growth)))
    t_warm = float(np.median([timed(lambda: jax.block_until_ready(solve(y0, params, growth)))
                              for _ in range(3)]))

    # Warm-up of everything else grow() touches (eager post-processing ops).
    tube.grow(1.0 + 2 * DG, dg=DG)
    rss_before = maxrss_mib()
    times, final_res, path = [], [], None
    for _ in range(path_repeats):
        path = tube.grow(G_MAX, dg=DG)
        if path.status != "converged":
            raise RuntimeError(f"growth path failed: {path.message}")
        times.append(path.wall_time_s)
        final_res.append(float(path.residual[-1]))
    its = np.asarray(path.newton_iterations)
    steps = its[1:]  # path.g[0] = 1 is the initial solve, then one entry per load step
    return path, {
        "compile_s": t_first - t_warm,
        "first_call_s": t_first,
        "warm_call_s": t_warm,
        "path": {
            **stats(times),
            "n_steps": int(steps.size),
            "cutbacks": int(path.cutbacks),
            "newton_iterations_per_step": [int(i) for i in steps],
            "initial_solve_iterations": int(its[0]),
            "mean_newton_iterations_per_step": float(steps.mean()),
            "total_newton_iterations": int(its.sum()),
            "path_time_per_newton_iteration_s": float(np.median(times)) / float(its.sum()),
            "final_residual": float(path.residual[-1]),
            "final_residual_per_repeat": final_res,
            "final_inner_radius": float(path.inner_radius[-1]),
            "final_inner_radius_theory": float(path.inner_radius_theory[-1]),
        },
        "memory": {
            "maxrss_before_path_mib": rss_before,
            "maxrss_after_path_mib": maxrss_mib(),
            "live_jax_arrays_after_path_mib": live_jax_bytes() / 2**20,
        },
    }


def state_at(path, g):
    i = int(np.argmin(np.abs(np.asarray(path.g) - g)))
    assert abs(path.g[i] - g) < 1e-9 and i >= 2
    return i


def first_iterate(tube, path, i):
    """The first iterate of the load step to path.g[i], built as grow() builds it (secant
    extrapolation of the two previous states, pulled back inside the feasible set)."""
    y1, y2 = path.u[i - 2].ravel(), path.u[i - 1].ravel()
    dy = jnp.asarray((y2 - y1) * (path.g[i] - path.g[i - 1]) / (path.g[i - 1] - path.g[i - 2]))
    a = float(tube.max_step(jnp.asarray(y2), dy, tube.params))
    return jnp.asarray(y2) + min(1.0, 0.9 * a) * dy


def bench_iteration(tube, path, reps, mmd_reps, tube_pardiso=None):
    """Items 2-4 (and 6 with ``tube_pardiso``): one Newton iteration, its parts, the splu floor
    and the scikit-fem peer iteration, all on the same state and matrix, timed in interleaved
    rounds."""
    import klujax

    params, growth = tube.params, tube.growth(G_STATE)
    args = (params, growth)
    i = state_at(path, G_STATE)
    y = jnp.asarray(path.u[i].ravel())  # converged state at g = 1.1
    y_pred = first_iterate(tube, path, i)

    vg = jax.jit(jax.value_and_grad(tube.energy))
    hess_vals = jax.jit(lambda y, a: tube.hessian(y, *a).values)
    solve = jax.jit(sparse_solve)
    step = jax.jit(lambda s, a: newton_step(tube.problem, s, a, tube.options))

    H = SparseMatrix(jnp.asarray(tube.pattern.rows), jnp.asarray(tube.pattern.cols),
                     jax.block_until_ready(hess_vals(y, args)))
    # Right-hand side for the bare solves: fixed random (the cost does not depend on it).
    rhs = jnp.asarray(np.random.default_rng(0).standard_normal(tube.pattern.n_dofs))
    A = tube.pattern.to_scipy(H.values)  # the same matrix, CSC
    b = np.asarray(rhs)
    s_conv = jax.block_until_ready(newton_init(tube.problem, y, args, tube.options))
    s_pred = jax.block_until_ready(newton_init(tube.problem, y_pred, args, tube.options))
    peer = SkfemPeer(tube, G_STATE)
    peer_default = SkfemPeer(tube, G_STATE, quadrature="default")
    y_np = np.asarray(y)
    peer_asm = []
    extra = []
    if tube_pardiso is not None:
        from jaxgrow.solvers.backends import linear_solver  # noqa: PLC0415

        psolve = jax.jit(linear_solver("pardiso").solve)
        pstep = jax.jit(lambda s, a: newton_step(tube_pardiso.problem, s, a, tube_pardiso.options))
        ps_pred = jax.block_until_ready(
            newton_init(tube_pardiso.problem, y_pred, args, tube_pardiso.options))
        extra = [
            ("pardiso_solve", lambda: jax.block_until_ready(psolve(H, rhs)), reps),
            ("newton_step_first_iterate_pardiso",
             lambda: jax.block_until_ready(pstep(ps_pred, args)), reps),
        ]

    def peer_iteration():
        _, t_asm, _ = peer.iteration(y_np)
        peer_asm.append(t_asm)

    # (name, callable that blocks, number of rounds it takes part in)
    pieces = [
        ("value_and_grad", lambda: jax.block_until_ready(vg(y, *args)), reps),
        ("hessian_values", lambda: jax.block_until_ready(hess_vals(y, args)), reps),
        ("klu_sparse_solve", lambda: jax.block_until_ready(solve(H, rhs)), reps),
        ("klu_analyze_only", lambda: klujax.analyze(H.rows, H.cols, tube.pattern.n_dofs), reps),
        ("newton_step_first_iterate", lambda: jax.block_until_ready(step(s_pred, args)), reps),
        ("newton_step_converged", lambda: jax.block_until_ready(step(s_conv, args)), reps),
        ("splu_factor_solve", lambda: spla.splu(A).solve(b), reps),
        ("splu_mmd_factor_solve", lambda: spla.splu(A, permc_spec="MMD_AT_PLUS_A").solve(b),
         mmd_reps),
        ("skfem_iteration", peer_iteration, reps),
        ("skfem_default_quadrature_iteration", lambda: peer_default.iteration(y_np),
         max(3, reps // 3)),
    ] + extra
    for _, fn, _ in pieces:  # compile / warm up (skfem's eager JAX ops compile on first use)
        fn()
    peer_asm.clear()
    samples = {name: [] for name, _, _ in pieces}
    for r in range(max(n for _, _, n in pieces)):
        for name, fn, n in pieces:
            if r < n:
                samples[name].append(timed(fn))
    out = {k: stats(v) for k, v in samples.items()}
    out["skfem_assembly"] = stats(peer_asm)

    # Sanity: both solvers give the same solution; and what each Newton step did.
    x_klu = np.asarray(solve(H, rhs))
    lu = spla.splu(A)
    x_splu = lu.solve(b)
    st_pred, st_conv = step(s_pred, args), step(s_conv, args)

    def step_info(s0, s1):
        return {"residual_before": float(s0.residual), "residual_after": float(s1.residual),
                "backtracks": int(s1.n_backtracks), "alpha": float(s1.last_alpha)}

    m = lambda k: out[k]["median_s"]  # noqa: E731
    out["info"] = {
        "n_dofs": tube.pattern.n_dofs,
        "nnz": tube.pattern.nnz,
        "splu_nnz_L_plus_U": int(lu.L.nnz + lu.U.nnz),
        "klu_vs_splu_solution_rel_diff": float(np.linalg.norm(x_klu - x_splu)
                                               / np.linalg.norm(x_splu)),
        "first_iterate_step": step_info(s_pred, st_pred),
        "converged_step": step_info(s_conv, st_conv),
        "jaxgrow_assembly_s": m("value_and_grad") + m("hessian_values"),
        "skfem_assembly_over_jaxgrow_assembly": m("skfem_assembly")
        / (m("value_and_grad") + m("hessian_values")),
    }
    if tube_pardiso is not None:
        x_par = np.asarray(psolve(H, rhs))
        st_par = pstep(ps_pred, args)
        out["info"]["pardiso_vs_splu_solution_rel_diff"] = float(
            np.linalg.norm(x_par - x_splu) / np.linalg.norm(x_splu))
        out["info"]["first_iterate_step_pardiso"] = step_info(ps_pred, st_par)
    out["same_energy_check"] = same_energy_check(tube, peer, y, y_pred)
    return out


def same_energy_check(tube, peer, y, y_pred):
    """Relative differences between the scikit-fem and jaxgrow Hessians and gradients."""
    args = (tube.params, tube.growth(G_STATE))
    hess_vals = jax.jit(lambda y, a: tube.hessian(y, *a).values)
    grad_fn = jax.jit(jax.grad(tube.energy))
    check = {}
    for name, yy in (("converged_state", y), ("first_iterate_state", y_pred)):
        K, grad = peer.assemble(np.asarray(yy))
        Hj = tube.pattern.to_scipy(hess_vals(yy, args))
        gj = np.asarray(grad_fn(yy, *args))
        check[name] = {
            "hessian_rel_frobenius": float(spla.norm(K - Hj) / spla.norm(Hj)),
            "gradient_rel_2norm": float(np.linalg.norm(grad - gj) / np.linalg.norm(gj)),
            "gradient_norm": float(np.linalg.norm(gj)),
        }
    check["note"] = ("the gradient check is meaningful at first_iterate_state; at the converged "
                     "state the gradient is ~0 (round-off of cancelling element forces)")
    return check


# --------------------------------------------------------------------------- scikit-fem peer
class SkfemPeer:
    """The same energy assembled by scikit-fem's JAX autodiff NonlinearForm (see module doc).

    Elastic part: ∫ det(G) W(F G⁻¹) dA with G = g·I, F = I + ∇u, on P1 vector elements with a
    one-point (centroid) rule. Wall barrier κ_b Σ_i w_i b(Rc − |x_i|; d̂) on the outer nodes
    and the diagonal shift 1e-10·κ are added in closed form (NumPy, a few hundred 2×2
    blocks), with the same parameters as jaxgrow's tube.
    """

    def __init__(self, tube, g, quadrature="centroid"):
        from skfem import Basis, ElementTriP1, ElementVector, MeshTri
        from skfem.autodiff import NonlinearForm
        from skfem.autodiff.helpers import det, grad

        mesh = tube.mesh
        self.n_dofs = mesh.n_dofs
        skmesh = MeshTri(np.ascontiguousarray(mesh.nodes.T),
                         np.ascontiguousarray(mesh.triangles.T))
        centroid_rule = (np.array([[1.0 / 3.0], [1.0 / 3.0]]), np.array([0.5]))
        if quadrature == "centroid":
            self.basis = Basis(skmesh, ElementVector(ElementTriP1()), quadrature=centroid_rule)
        else:  # scikit-fem's default rule for P1 (what a user gets without tuning; also exact)
            self.basis = Basis(skmesh, ElementVector(ElementTriP1()))
        # skfem numbers the two components of node k as dofs 2k, 2k+1, like jaxgrow.
        k = np.arange(mesh.n_nodes)
        assert np.array_equal(self.basis.nodal_dofs, np.stack([2 * k, 2 * k + 1]))

        p = tube.params
        mu, kappa = float(p.mu), float(p.kappa)
        g = float(g)

        @NonlinearForm(hessian=True)
        def energy(u, w):
            F = jnp.eye(2)[:, :, None, None] + grad(u)
            Fe = F / g
            J = det(Fe)
            lnJ = jnp.log(J)
            I1 = jnp.einsum("ij...,ij...", Fe, Fe) + 1.0
            return g**2 * (0.5 * mu * (I1 - 3.0 - 2.0 * lnJ) + 0.5 * kappa * lnJ**2)

        self.form = energy
        self.X = np.asarray(p.X)
        self.outer = np.asarray(mesh.outer_nodes)
        self.w = np.asarray(p.wall_weights)
        self.Rc, self.dhat, self.kb = float(p.wall_radius), float(p.dhat), float(p.wall_stiffness)
        self.shift = 1e-10 * kappa
        o = self.outer
        dofs = np.stack([2 * o, 2 * o + 1], 1)  # (n, 2)
        self._rows = np.repeat(dofs, 2, axis=1).ravel()  # block (a, b) → (dofs[a], dofs[b])
        self._cols = np.tile(dofs, (1, 2)).ravel()

    def barrier(self, y):
        """Gradient (n_dofs,) and Hessian (2×2 blocks on outer nodes) of the wall term."""
        x = self.X[self.outer] + y.reshape(-1, 2)[self.outer]
        r = np.linalg.norm(x, axis=1)
        n = x / r[:, None]
        d, dh = self.Rc - r, self.dhat
        act = (d > 0) & (d < dh)
        ds = np.where(act, d, dh)
        L = np.log(ds / dh)
        b1 = np.where(act, -2 * (ds - dh) * L - (ds - dh) ** 2 / ds, 0.0)  # b'(d)
        b2 = np.where(act, -2 * L - 4 * (ds - dh) / ds + (ds - dh) ** 2 / ds**2, 0.0)  # b''(d)
        c = self.kb * self.w
        grad = np.zeros(self.n_dofs)
        gx = -(c * b1)[:, None] * n  # ∇d = −n
        grad[2 * self.outer], grad[2 * self.outer + 1] = gx[:, 0], gx[:, 1]
        nn = n[:, :, None] * n[:, None, :]
        hb = (c * b2)[:, None, None] * nn - (c * b1 / r)[:, None, None] * (np.eye(2) - nn)
        return grad, hb

    def assemble(self, y):
        """(K (CSC), gradient) of the total energy at dofs y, as one peer iteration needs."""
        K, rhs = self.form.assemble(self.basis, x=y)  # rhs = −∇E_elastic
        gb, hb = self.barrier(y)
        Kb = sp.coo_matrix((hb.ravel(), (self._rows, self._cols)), shape=K.shape)
        K = (K + Kb + self.shift * sp.identity(self.n_dofs, format="csr")).tocsc()
        return K, gb - rhs

    def iteration(self, y):
        """One Newton iteration of the peer: assemble, then p = −K⁻¹∇E by splu. Returns
        (p, seconds in assembly, seconds in total)."""
        t0 = time.perf_counter()
        K, grad = self.assemble(y)
        t1 = time.perf_counter()
        p = spla.splu(K).solve(-grad)
        return p, t1 - t0, time.perf_counter() - t0


# --------------------------------------------------------------------------- report
def print_table(res):
    rows = []
    c, it = res["compile_and_path"], res["iteration"]
    check = it["same_energy_check"]["first_iterate_state"]
    p, ratios = c["path"], res["ratios"]

    def ms(x):
        return f"{1e3 * x:9.1f} ms"

    rows += [
        ("problem", f"{res['problem']['n_dofs']} DOFs, nnz {res['problem']['nnz']}"),
        ("compile time (first − warm solve)", f"{c['compile_s']:9.2f} s"),
        ("whole path grow(1.2, dg=0.01)", f"{p['median_s']:9.2f} s"),
        ("  steps / mean Newton its per step",
         f"{p['n_steps']} / {p['mean_newton_iterations_per_step']:.2f}"),
        ("  path time / total Newton its", ms(p["path_time_per_newton_iteration_s"])),
        ("  final residual", f"{p['final_residual']:.2e}"),
        ("assembly: value_and_grad", ms(it["value_and_grad"]["median_s"])),
        ("assembly: Hessian values", ms(it["hessian_values"]["median_s"])),
        ("linear solve: klujax (jaxgrow)", ms(it["klu_sparse_solve"]["median_s"])),
        ("  klujax.analyze alone (analysis upper bound)", ms(it["klu_analyze_only"]["median_s"])),
        ("Newton iteration (newton_step)", ms(it["newton_step_first_iterate"]["median_s"])),
        ("  same, at the converged state", ms(it["newton_step_converged"]["median_s"])),
    ]
    if "pardiso" in c:
        pp = c["pardiso"]["path"]
        rows += [
            ("linear solve: PARDISO (linear_solver='pardiso')", ms(it["pardiso_solve"]["median_s"])),
            ("Newton iteration with PARDISO",
             ms(it["newton_step_first_iterate_pardiso"]["median_s"])),
            ("whole path with PARDISO", f"{pp['median_s']:9.2f} s"),
            ("  steps / mean Newton its per step",
             f"{pp['n_steps']} / {pp['mean_newton_iterations_per_step']:.2f}"),
        ]
    rows += [
        ("splu factor+solve (COLAMD)", ms(it["splu_factor_solve"]["median_s"])),
        ("splu factor+solve (MMD_AT_PLUS_A)", ms(it["splu_mmd_factor_solve"]["median_s"])),
        ("scikit-fem assembly (K, residual)", ms(it["skfem_assembly"]["median_s"])),
        ("scikit-fem iteration (assembly + splu)", ms(it["skfem_iteration"]["median_s"])),
        ("  same, scikit-fem's default quadrature", ms(it["skfem_default_quadrature_iteration"]["median_s"])),
        ("skfem vs jaxgrow Hessian (rel Frobenius)", f"{check['hessian_rel_frobenius']:.1e}"),
        ("skfem vs jaxgrow gradient (rel 2-norm)", f"{check['gradient_rel_2norm']:.1e}"),
        ("peak RSS after path", f"{c['memory']['maxrss_after_path_mib']:9.0f} MiB"),
        ("live JAX arrays after path", f"{c['memory']['live_jax_arrays_after_path_mib']:9.1f} MiB"),
    ]
    for name, r in ratios.items():
        rows.append((f"target {name}", f"{r['value']:.2f} ({r['op']} {r['target']}: "
                                        f"{'met' if r['met'] else 'NOT met'})"))
    w = max(len(r[0]) for r in rows)
    print()
    for name, val in rows:
        print(f"{name:<{w}}  {val}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="~2k-DOF mesh and few repeats (smoke test, < 1 min)")
    ap.add_argument("--no-pardiso", action="store_true",
                    help="skip the PARDISO backend even when it is installed")
    ap.add_argument("--out", type=Path, default=None,
                    help="output JSON (default benchmarks/results/core.json, core_quick.json "
                         "with --quick)")
    opts = ap.parse_args(argv)
    if opts.quick:
        n_theta, n_r, reps, mmd_reps, path_reps = 64, 8, 5, 2, 1
    else:
        n_theta, n_r, reps, mmd_reps, path_reps = 384, 26, 15, 3, 3
    out_path = opts.out or HERE / "results" / ("core_quick.json" if opts.quick else "core.json")

    info = machine_info()
    mesh = jaxgrow.annulus_mesh(AB, n_theta=n_theta, n_r=n_r)
    tube = jaxgrow.ConfinedTube(mesh, linear_solver="klu")
    print(f"mesh n_theta={n_theta} n_r={n_r}: {mesh.n_dofs} DOFs, {mesh.n_elements} triangles",
          file=sys.stderr)

    from jaxgrow.solvers.pardiso import mkl_problem  # noqa: PLC0415

    tube_pardiso = None
    if not opts.no_pardiso and not mkl_problem():
        tube_pardiso = jaxgrow.ConfinedTube(mesh, linear_solver="pardiso")
    elif not opts.no_pardiso:
        print("PARDISO (pardiso-mkl-jax) does not load here: its rows are skipped", file=sys.stderr)

    print("[1/3] compile time and growth path ...", file=sys.stderr)
    path, comp = bench_compile_and_path(tube, path_reps)
    if tube_pardiso is not None:
        path_p, comp["pardiso"] = bench_compile_and_path(tube_pardiso, path_reps)
        comp["pardiso"]["max_abs_displacement_difference_to_klu_path"] = float(max(
            np.abs(np.asarray(a) - np.asarray(b)).max() for a, b in zip(path.u, path_p.u)))
    print("[2/3] Newton iteration, assembly, KLU, splu, scikit-fem peer ...", file=sys.stderr)
    it = bench_iteration(tube, path, reps, mmd_reps, tube_pardiso)
    print("[3/3] writing results", file=sys.stderr)

    # Ratios: median over rounds of (numerator / denominator) timed in the same round (the
    # pieces are interleaved, so a burst of load from other processes hits both); the ratio
    # of the medians and of the minima are kept as checks.
    def ratio(num, den, op, target):
        a, b = it[num]["samples_s"], it[den]["samples_s"]
        return {"value": float(np.median([x / y for x, y in zip(a, b)])), "op": op,
                "target": target, "numerator": num, "denominator": den,
                "ratio_of_medians": float(np.median(a) / np.median(b)),
                "ratio_of_minima": float(min(a) / min(b))}

    ratios = {
        "newton_iteration_over_splu": ratio(
            "newton_step_first_iterate", "splu_factor_solve", "<=",
            TARGETS["newton_iteration_over_splu"]),
        "skfem_iteration_over_newton_iteration": ratio(
            "skfem_iteration", "newton_step_first_iterate", ">=",
            TARGETS["skfem_iteration_over_newton_iteration"]),
        "path_time_s": {
            "value": comp["path"]["median_s"], "op": "<=", "target": TARGETS["path_time_s"]},
        # information: the same peer with scikit-fem's default quadrature (no target)
        "skfem_default_quadrature_iteration_over_newton_iteration": ratio(
            "skfem_default_quadrature_iteration", "newton_step_first_iterate", ">=",
            TARGETS["skfem_iteration_over_newton_iteration"]),
    }
    if tube_pardiso is not None:
        ratios.update({
            "newton_iteration_over_splu_pardiso": ratio(
                "newton_step_first_iterate_pardiso", "splu_factor_solve", "<=",
                TARGETS["newton_iteration_over_splu"]),
            "skfem_iteration_over_newton_iteration_pardiso": ratio(
                "skfem_iteration", "newton_step_first_iterate_pardiso", ">=",
                TARGETS["skfem_iteration_over_newton_iteration"]),
            "path_time_s_pardiso": {"value": comp["pardiso"]["path"]["median_s"], "op": "<=",
                                    "target": TARGETS["path_time_s"]},
            "skfem_default_quadrature_iteration_over_newton_iteration_pardiso": ratio(
                "skfem_default_quadrature_iteration", "newton_step_first_iterate_pardiso", ">=",
                TARGETS["skfem_iteration_over_newton_iteration"]),
        })
    for r in ratios.values():
        r["met"] = bool(r["value"] <= r["target"] if r["op"] == "<=" else r["value"] >= r["target"])
    res = {
        "benchmark": "jaxgrow core",
        "quick": opts.quick,
        "machine": info,
        "problem": {
            "ab": AB, "gap": 0.0, "g_max": G_MAX, "dg": DG, "g_state": G_STATE,
            "mesh": {"n_theta": n_theta, "n_r": n_r, "pattern": mesh.pattern,
                     "grading": mesh.grading},
            "n_nodes": mesh.n_nodes, "n_dofs": mesh.n_dofs, "n_elements": mesh.n_elements,
            "nnz": tube.pattern.nnz, "kappa": tube.kappa_rel, "mu": tube.mu,
            "newton_options": tube.options._asdict(),
        },
        "repeats": {"iteration_rounds": reps, "splu_mmd": mmd_reps, "path": path_reps},
        "compile_and_path": comp,
        "iteration": it,
        "ratios": ratios,
        "memory_end_of_run": {"maxrss_mib": maxrss_mib()},
        "load_average_at_end": list(os.getloadavg()),
        "notes": [
            "newton_step_first_iterate (the first Newton iteration of the load step 1.09 → 1.1, "
            "started from grow()'s secant predictor) is the Newton iteration the ratios use",
            "all pieces of 'iteration' are timed in interleaved rounds; all but "
            "newton_step_first_iterate use the converged state at g = 1.1 and its matrix; "
            "medians are used",
            "memory: maxrss_after_path_mib covers imports, compilation and the path; "
            "memory_end_of_run also includes the scikit-fem peer (eager JAX)",
            "klu_sparse_solve is what jaxgrow runs (symbolic analysis + factor + solve each "
            "call); klu_analyze_only is the symbolic-analysis share of it (extra information)",
            "the skfem iteration (assembly of K and residual + splu) omits the line search "
            "and feasibility bound that newton_step performs, which favours the peer",
        ],
    }
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(res, indent=2) + "\n")
    print_table(res)
    print(f"\nwrote {out_path}")


if __name__ == "__main__":
    main()
