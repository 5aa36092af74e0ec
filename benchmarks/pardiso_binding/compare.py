"""Does ``pardiso-mkl-jax`` (XLA FFI binding of oneMKL PARDISO) measure up to jaxgrow's own ctypes
PARDISO binding (:mod:`jaxgrow.solvers.pardiso`)?

Backends, each a factor + solve of a *new* matrix with a fixed sparsity pattern (the Newton use),
each called inside ``jax.jit``:

- ``klu``:          :func:`jaxgrow.solvers.linear.sparse_solve` (klujax; analysis + factor + solve
                    every call, KLU's only jit path)
- ``jg_pardiso``:   :func:`jaxgrow.solvers.pardiso.pardiso_solve` (pure_callback; analysis cached
                    per pattern; phase 23 per call; iparm[7] = 0, CNR with MKL_Get_Max_Threads)
- ``pmj``:          pardiso-mkl-jax, analysis once (``primitive.analyze``, eager), then
                    ``primitive.factor_and_solve_stateful`` (phase 23) per call, with the same
                    iparm as jg_pardiso (overlay {7: 0, 33: threads})
- ``pmj_default``:  the same with the package's own iparm defaults (iparm[7] = 2, no CNR)
- ``pmj_oneshot``:  ``pardiso_mkl_jax.solve`` (phase 13: analysis + factor + solve every call)
- ``splu``:         scipy.sparse.linalg.splu(A_csc).solve(b), the bare reference (CSC built
                    outside the timer)

Matrices: the tube's Hessians along ``tube.grow(1.1, dg=0.02)`` (6 states, g = 1.00 … 1.10): the
SPD case; the same minus σI (σ = 1): the indefinite case. Timing repeats are interleaved (one call
of each backend per round, rotating order), each round with values not seen before.

Run: python benchmarks/pardiso_binding/compare.py [--out benchmarks/results/pardiso_binding.json]
(needs jaxgrow[bench,pardiso] and pardiso-mkl-jax in the same environment).
"""

from __future__ import annotations

import argparse
import ctypes
import glob
import hashlib
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SIGMA_INDEFINITE = 1.0
TIMED = ("klu", "jg_pardiso", "pmj", "pmj_default", "pmj_oneshot", "splu")


# ----------------------------------------------------------------------------------------- helpers
def mkl_threads() -> int:
    libs = sorted(glob.glob(f"{sys.prefix}/lib/libmkl_rt.so*"))
    return int(ctypes.CDLL(libs[0]).MKL_Get_Max_Threads()) if libs else 0


def sha(x) -> str:
    return hashlib.sha256(np.ascontiguousarray(np.asarray(x, np.float64)).tobytes()).hexdigest()[:16]


def upper_csr(rows, cols, n):
    """Upper-triangle CSR of a symmetric COO pattern: (indptr, indices, take) with
    values_csr = values_coo[take] (the same map as jaxgrow.solvers.pardiso)."""
    rows = np.asarray(rows, np.int64)
    cols = np.asarray(cols, np.int64)
    upper = np.nonzero(rows <= cols)[0]
    take = upper[np.lexsort((cols[upper], rows[upper]))]
    indptr = np.zeros(n + 1, np.int32)
    np.cumsum(np.bincount(rows[take], minlength=n), out=indptr[1:])
    return indptr, cols[take].astype(np.int32), take.astype(np.int32)


def diag_index(rows, cols):
    return np.nonzero(np.asarray(rows) == np.asarray(cols))[0]


def rel_residual(A, x, b) -> float:
    return float(np.linalg.norm(A @ np.asarray(x) - b) / np.linalg.norm(b))


def load_avg():
    try:
        return list(os.getloadavg())
    except OSError:
        return None


def busy_processes(window_s: float = 1.0, threshold: float = 0.2):
    """Other processes that used more than `threshold` of a core over `window_s` seconds."""
    def snap():
        d = {}
        for pid in os.listdir("/proc"):
            if not pid.isdigit():
                continue
            try:
                with open(f"/proc/{pid}/stat") as fh:
                    f = fh.read().rsplit(")", 1)[1].split()
                d[int(pid)] = int(f[11]) + int(f[12])
            except (OSError, IndexError, ValueError):
                pass
        return d

    a = snap()
    time.sleep(window_s)
    b = snap()
    hz = os.sysconf("SC_CLK_TCK")
    out = []
    for pid, t in b.items():
        use = (t - a.get(pid, t)) / hz / window_s
        if use > threshold and pid != os.getpid():
            try:
                cmd = open(f"/proc/{pid}/cmdline").read().replace("\0", " ")[:120]
            except OSError:
                cmd = "?"
            out.append({"pid": pid, "cpu_fraction": round(use, 2), "cmd": cmd})
    return out


def wait_for(patterns: str, poll_s: float, max_s: float) -> dict:
    """Wait while `pgrep -f` finds a process (not this one) for any comma-separated pattern."""
    t0 = time.time()
    waited = False
    pattern = patterns
    while True:
        others = []
        for pat in patterns.split(","):
            out = subprocess.run(["pgrep", "-f", "--", pat], capture_output=True,
                                 text=True).stdout.split()
            others += [p for p in out if int(p) != os.getpid()]
        if not others:
            return {"pattern": pattern, "waited_s": round(time.time() - t0, 1),
                    "still_running_at_timing": False, "waited": waited}
        if time.time() - t0 > max_s:
            return {"pattern": pattern, "waited_s": round(time.time() - t0, 1),
                    "still_running_at_timing": True, "pids": others, "waited": waited}
        waited = True
        print(f"  waiting for {pattern} (pids {others}) ...", flush=True)
        time.sleep(poll_s)


# ----------------------------------------------------------------------------------------- backends
def jit_named(fn, name):
    """jax.jit of fn under the name solve_<name> (so its persistent-cache entry is findable)."""
    def solve(*a):
        return fn(*a)

    solve.__name__ = solve.__qualname__ = f"solve_{name}"
    return jax.jit(solve)


def pmj_options(kind: str, threads: int):
    if kind == "matched":  # jaxgrow's iparm: refinement only after perturbed pivots, CNR threads
        return {7: 0, 33: max(1, threads)}
    return None


def make_backend(name: str, rows, cols, n, v_analysis, threads: int):
    """(call(values, rhs) -> x (NumPy), needs_jit_note). The call blocks until ready."""
    rows_j, cols_j = jnp.asarray(rows), jnp.asarray(cols)
    if name == "klu":
        from jaxgrow.solvers.linear import SparseMatrix, sparse_solve

        f = jit_named(lambda r, c, v, b: sparse_solve(SparseMatrix(r, c, v), b), name)
        return lambda v, b: np.asarray(f(rows_j, cols_j, v, b))
    if name == "jg_pardiso":
        from jaxgrow.solvers.linear import SparseMatrix, linear_solver

        solve = linear_solver("pardiso")
        f = jit_named(lambda r, c, v, b: solve(SparseMatrix(r, c, v), b), name)
        return lambda v, b: np.asarray(f(rows_j, cols_j, v, b))
    if name in ("pmj", "pmj_default"):
        import pardiso_mkl_jax as pmj
        from pardiso_mkl_jax import primitive

        mt = pmj.MatrixType.REAL_SYMMETRIC_INDEFINITE
        opts = pmj_options("matched" if name == "pmj" else "default", threads)
        indptr, indices, take = upper_csr(rows, cols, n)
        indptr, indices, take = jnp.asarray(indptr), jnp.asarray(indices), jnp.asarray(take)
        token, _ = primitive.analyze(indptr, indices, jnp.asarray(v_analysis)[take],
                                     matrix_type=mt, options=opts)

        def fs(tok, ip, ix, tk, v, b):
            x, iparm, reason = primitive.factor_and_solve_stateful(
                tok, ip, ix, v[tk], b[None, :], matrix_type=mt, options=opts)
            return x[0], iparm, reason

        f = jit_named(fs, name)
        state = {"iparm": None, "reason": None}

        def call(v, b):
            x, iparm, reason = f(token, indptr, indices, take, v, b)
            x = np.asarray(x)
            state["iparm"], state["reason"] = np.asarray(iparm), int(reason)
            return x

        call.state = state
        return call
    if name in ("pmj_oneshot", "pmj_oneshot_constpattern"):
        import pardiso_mkl_jax as pmj

        mt = pmj.MatrixType.REAL_SYMMETRIC_INDEFINITE
        indptr, indices, take = upper_csr(rows, cols, n)
        indptr, indices, take = jnp.asarray(indptr), jnp.asarray(indices), jnp.asarray(take)
        if name == "pmj_oneshot":  # pattern traced: its upper-triangle check is an eqx.error_if
            f = jit_named(lambda ip, ix, tk, v, b: pmj.solve(ip, ix, v[tk], b, matrix_type=mt),
                          name)
            return lambda v, b: np.asarray(f(indptr, indices, take, v, b))
        # pattern a closure constant: the check runs once, eagerly, at trace time
        f = jit_named(lambda tk, v, b: pmj.solve(indptr, indices, v[tk], b, matrix_type=mt), name)
        return lambda v, b: np.asarray(f(take, v, b))
    if name == "splu":
        import scipy.sparse as sp
        from scipy.sparse.linalg import splu

        def call(v, b, _csc=None):
            return splu(_csc).solve(np.asarray(b))

        call.needs_csc = True
        return call
    raise ValueError(name)


# ----------------------------------------------------------------------------------------- matrices
def build_states(n_theta, n_r, g_max=1.1, dg=0.02):
    import jaxgrow as jg

    t0 = time.perf_counter()
    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, n_theta, n_r), linear_solver="pardiso")
    path = tube.grow(g_max, dg=dg)
    if str(path.status) != "converged" and path.g[-1] < g_max - 1e-12:
        raise RuntimeError(f"grow failed: {path.status} {path.message}")
    hess = jax.jit(lambda y, g: tube.hessian(y, tube.params, tube.growth(g)).values)
    values = [np.asarray(hess(jnp.asarray(np.asarray(u).ravel()), jnp.asarray(g)))
              for g, u in zip(path.g, path.u)]
    rows, cols = np.asarray(tube.topo.rows), np.asarray(tube.topo.cols)
    return {"tube": tube, "rows": rows, "cols": cols, "n": int(tube.mesh.n_dofs),
            "g": [float(g) for g in path.g], "values": values,
            "build_s": time.perf_counter() - t0}


def full_csr(rows, cols, v, n):
    import scipy.sparse as sp

    return sp.csr_matrix((v, (rows, cols)), shape=(n, n))


# ----------------------------------------------------------------------------------------- timing
def time_size(label, st, repeats, threads, backends=TIMED):
    rows, cols, n = st["rows"], st["cols"], st["n"]
    rng = np.random.default_rng(0)
    b = rng.standard_normal(n)
    b_j = jnp.asarray(b)
    dg = diag_index(rows, cols)
    out = {"n_dofs": n, "nnz": int(rows.size), "states_g": st["g"],
           "build_states_s": round(st["build_s"], 2), "cases": {}}
    for case in ("spd", "indefinite"):
        shift = SIGMA_INDEFINITE if case == "indefinite" else 0.0
        vals = []
        for v in st["values"]:
            v = v.copy()
            v[dg] -= shift
            vals.append(v)
        while len(vals) < repeats + 1:  # not expected: the path has 6 states
            vals.append(vals[len(vals) % len(st["values"])] * (1 + 1e-3 * len(vals)))
        warm, timed_vals = vals[0], vals[1:repeats + 1]
        mats = [full_csr(rows, cols, v, n) for v in vals]
        cscs = [m.tocsc() for m in mats]
        calls, compile_s, res = {}, {}, {}
        for name in backends:
            t0 = time.perf_counter()
            calls[name] = make_backend(name, rows, cols, n, warm, threads)
            if name == "splu":
                calls[name](warm, b, _csc=cscs[0])
            else:
                calls[name](jnp.asarray(warm), b_j)
            compile_s[name] = round(time.perf_counter() - t0, 3)
        samples = {name: [] for name in backends}
        last_x = {}
        inertia = {}
        for r in range(repeats):
            order = list(backends[r % len(backends):]) + list(backends[:r % len(backends)])
            v_np = timed_vals[r]
            v_j = jnp.asarray(v_np)
            for name in order:
                if name == "splu":
                    t0 = time.perf_counter()
                    x = calls[name](v_np, b, _csc=cscs[r + 1])
                else:
                    t0 = time.perf_counter()
                    x = calls[name](v_j, b_j)
                samples[name].append(time.perf_counter() - t0)
                res.setdefault(name, []).append(rel_residual(mats[r + 1], x, b))
                if r == repeats - 1:
                    last_x[name] = x
                    if hasattr(calls[name], "state"):
                        ip = calls[name].state["iparm"]
                        inertia[name] = {"positive": int(ip[21]), "negative": int(ip[22]),
                                         "perturbed_pivots": int(ip[13]),
                                         "refinement_steps": int(ip[6]),
                                         "rebuild_reason": calls[name].state["reason"]}
        # jaxgrow's binding keeps MKL's output iparm on its (private) per-pattern object
        if "jg_pardiso" in backends:
            from jaxgrow.solvers import pardiso as jp

            f = jp._factorisation(rows, cols, n)
            inertia["jg_pardiso(private iparm)"] = {
                "positive": int(f.iparm[21]), "negative": int(f.iparm[22]),
                "perturbed_pivots": int(f.iparm[13]), "refinement_steps": int(f.iparm[6])}
        # bitwise: the last timed matrix solved 3 more times, compared with the timed result
        bitwise = {}
        v_np = timed_vals[-1]
        for name in backends:
            xs = [calls[name](v_np, b, _csc=cscs[repeats]) if name == "splu"
                  else calls[name](jnp.asarray(v_np), b_j) for _ in range(3)]
            bitwise[name] = bool(all(np.array_equal(last_x[name], x) for x in xs))
        ref = last_x.get("splu")
        summary = {}
        for name in backends:
            s = samples[name]
            med = statistics.median(s)
            summary[name] = {
                "median_ms": round(1e3 * med, 3), "min_ms": round(1e3 * min(s), 3),
                "max_ms": round(1e3 * max(s), 3),
                "spread_rel": round((max(s) - min(s)) / med, 3),
                "samples_ms": [round(1e3 * t, 3) for t in s],
                "first_call_s(compile+analysis)": compile_s[name],
                "rel_residual_max": max(res[name]),
                "bitwise_repeat_identical": bitwise[name],
                "max_abs_diff_to_splu": (float(np.max(np.abs(last_x[name] - ref)))
                                         if ref is not None else None),
            }
            if "jg_pardiso" in backends:
                summary[name]["ratio_to_jg_pardiso_median_of_rounds"] = round(statistics.median(
                    [a / c for a, c in zip(s, samples["jg_pardiso"])]), 3)
            if "splu" in backends:
                ratios = [a / c for a, c in zip(s, samples["splu"])]
                summary[name]["ratio_to_splu_median_of_rounds"] = round(statistics.median(ratios), 3)
                summary[name]["ratio_to_splu_of_medians"] = round(
                    med / statistics.median(samples["splu"]), 3)
        if "pmj" in last_x and "jg_pardiso" in last_x:
            summary["pmj_vs_jg_pardiso"] = {
                "bitwise_equal": bool(np.array_equal(last_x["pmj"], last_x["jg_pardiso"])),
                "max_abs_diff": float(np.max(np.abs(last_x["pmj"] - last_x["jg_pardiso"])))}
        summary["inertia_reported"] = inertia
        out["cases"][case] = summary
        print(f"  {label} {case}: " + ", ".join(
            f"{k} {summary[k]['median_ms']:.1f} ms" for k in backends), flush=True)
    return out


# ----------------------------------------------------------------------------------------- inertia
def inertia_check(n_theta=48, n_r=6, count=10, threads=2):
    import pardiso_mkl_jax as pmj
    from pardiso_mkl_jax import primitive

    st = build_states(n_theta, n_r, dg=0.02)
    rows, cols, n = st["rows"], st["cols"], st["n"]
    indptr, indices, take = upper_csr(rows, cols, n)
    indptr, indices, take = jnp.asarray(indptr), jnp.asarray(indices), jnp.asarray(take)
    dg = diag_index(rows, cols)
    mt = pmj.MatrixType.REAL_SYMMETRIC_INDEFINITE
    rng = np.random.default_rng(1)
    cases = []
    solver = {}
    for k in range(count):
        v = st["values"][k % len(st["values"])].copy()
        A = np.zeros((n, n))
        A[rows, cols] = v
        ev = np.linalg.eigvalsh(A)
        lo, hi = max(ev[0], 1e-8), ev[-1]
        while True:  # σ log-uniform inside the spectrum, not within 1e-6 σ of an eigenvalue
            sigma = float(np.exp(rng.uniform(np.log(lo * 10), np.log(hi / 2))))
            gap = float(np.min(np.abs(ev - sigma)))
            if gap > 1e-6 * sigma:
                break
        v[dg] -= sigma
        vs = jnp.asarray(v)[take]
        b = jnp.asarray(rng.standard_normal(n))
        # one analysis for the pattern, then phase 23 per matrix (the Newton use)
        for kind in ("default", "matched"):
            opts = pmj_options(kind, threads)
            if kind not in solver:
                solver[kind] = pmj.PardisoSolver(indptr, indices, matrix_type=mt, options=opts)
                solver[kind].analyze(vs)
            x, diag = jax.jit(lambda vv, bb, s=solver[kind]: s.refactor_and_solve(
                vv, bb, return_diagnostics=True))(vs, b)
            if kind == "default":
                d_def = diag
            else:
                d_mat = diag
        # the one-shot functional solve reports the same diagnostics
        _, d_one = pmj.solve(indptr, indices, vs, b, matrix_type=mt, return_diagnostics=True)
        neg_np, pos_np = int(np.sum(ev < sigma)), int(np.sum(ev > sigma))
        row = {"state_g": st["g"][k % len(st["g"])], "sigma": sigma,
               "nearest_eigenvalue_gap_rel": gap / sigma,
               "numpy_eigvalsh": {"negative": neg_np, "positive": pos_np}}
        for tag, d in (("pmj_refactor_and_solve", d_def), ("pmj_matched_iparm", d_mat),
                       ("pmj_solve_oneshot", d_one)):
            row[tag] = {"negative": int(d.negative_eigenvalues),
                        "positive": int(d.positive_eigenvalues),
                        "perturbed_pivots": int(d.perturbed_pivot_count)}
            row[tag]["agrees"] = (row[tag]["negative"] == neg_np and row[tag]["positive"] == pos_np)
        # jaxgrow's own binding: MKL writes the inertia into its private iparm too
        from jaxgrow.solvers import pardiso as jp
        from jaxgrow.solvers.linear import SparseMatrix

        jp.pardiso_solve(SparseMatrix(jnp.asarray(rows), jnp.asarray(cols), jnp.asarray(v)),
                         b).block_until_ready()
        fac = jp._factorisation(rows, cols, n)
        row["jg_pardiso_private_iparm"] = {"negative": int(fac.iparm[22]),
                                           "positive": int(fac.iparm[21])}
        row["jg_pardiso_private_iparm"]["agrees"] = (
            row["jg_pardiso_private_iparm"]["negative"] == neg_np
            and row["jg_pardiso_private_iparm"]["positive"] == pos_np)
        cases.append(row)
    for s in solver.values():
        s.close()
    agree = {tag: sum(c[tag]["agrees"] for c in cases)
             for tag in ("pmj_refactor_and_solve", "pmj_matched_iparm", "pmj_solve_oneshot",
                         "jg_pardiso_private_iparm")}
    return {"mesh": f"{n_theta}x{n_r}", "n_dofs": n, "count": count, "agree_counts": agree,
            "cases": cases}


# ----------------------------------------------------------------------------------------- API facts
def api_checks(threads=2):
    """jit / vmap / grad for each backend on the 48×6 Hessian."""
    import pardiso_mkl_jax as pmj
    from pardiso_mkl_jax import primitive

    from jaxgrow.solvers.linear import SparseMatrix, linear_solver, sparse_solve

    st = build_states(48, 6, g_max=1.04, dg=0.02)
    rows, cols, n = st["rows"], st["cols"], st["n"]
    r_j, c_j = jnp.asarray(rows), jnp.asarray(cols)
    indptr, indices, take = (jnp.asarray(a) for a in upper_csr(rows, cols, n))
    mt = pmj.MatrixType.REAL_SYMMETRIC_INDEFINITE
    V = jnp.stack([jnp.asarray(v) for v in st["values"][:2]])
    rng = np.random.default_rng(2)
    B = jnp.asarray(rng.standard_normal((2, n)))
    token, _ = primitive.analyze(indptr, indices, V[0][take], matrix_type=mt)
    jgp = linear_solver("pardiso")

    fns = {
        "klu": lambda v, b: sparse_solve(SparseMatrix(r_j, c_j, v), b),
        "jg_pardiso": lambda v, b: jgp(SparseMatrix(r_j, c_j, v), b),
        "pmj_stateful": lambda v, b: primitive.factor_and_solve_stateful(
            token, indptr, indices, v[take], b[None], matrix_type=mt)[0][0],
        "pmj_oneshot": lambda v, b: pmj.solve(indptr, indices, v[take], b, matrix_type=mt),
    }
    mats = [full_csr(rows, cols, np.asarray(V[i]), n) for i in range(2)]

    def ok(x, i, j):  # x solves matrix i with rhs j: relative residual below 1e-5 (the
        # Hessians' condition number is ~1e10; every direct solve here reaches 1e-8 .. 1e-7)
        return rel_residual(mats[i], np.asarray(x), np.asarray(B[j])) < 1e-5

    out = {}
    for name, f in fns.items():
        row = {}
        try:
            row["jit"] = bool(ok(jax.jit(f)(V[0], B[0]), 0, 0))
        except Exception as e:  # noqa: BLE001
            row["jit"] = f"error: {type(e).__name__}: {str(e)[:200]}"
        for tag, axes, args, pairs in (
                ("vmap_values_and_rhs", (0, 0), (V, B), ((0, 0), (1, 1))),
                ("vmap_rhs_only", (None, 0), (V[0], B), ((0, 0), (0, 1))),
                ("vmap_values_only", (0, None), (V, B[0]), ((0, 0), (1, 0)))):
            try:
                x = np.asarray(jax.jit(jax.vmap(f, in_axes=axes))(*args))
                row[tag] = bool(all(ok(x[k], i, j) for k, (i, j) in enumerate(pairs)))
            except Exception as e:  # noqa: BLE001
                row[tag] = f"error: {type(e).__name__}: {str(e)[:200]}"
        # reverse mode w.r.t. the values: compared with KLU's gradient (the matrix has
        # condition number ~1e10, so agreement to ~1e-6 relative is what round-off allows)
        try:
            g = jax.jit(jax.grad(lambda v: jnp.sum(f(v, B[0]) ** 2)))(V[0])
            row["grad_values"] = np.asarray(g)
        except Exception as e:  # noqa: BLE001
            row["grad_values"] = f"error: {type(e).__name__}: {str(e)[:200]}"
        try:
            jax.jvp(lambda v: f(v, B[0]), (V[0],), (V[0],))[1].block_until_ready()
            row["jvp"] = True
        except Exception as e:  # noqa: BLE001
            row["jvp"] = f"error: {type(e).__name__}: {str(e)[:200]}"
        out[name] = row
    # a NaN in the matrix (both triangles of one off-diagonal entry): does the solution say so?
    # (jaxgrow's Newton step relies on a non-finite direction to fall back to its PSD model)
    off = int(np.nonzero(rows < cols)[0][0])
    mirror = int(np.nonzero((rows == cols[off]) & (cols == rows[off]))[0][0])
    diag0 = int(np.nonzero(rows == cols)[0][0])
    for tag, where in (("nan_off_diagonal_pair", [off, mirror]), ("nan_on_diagonal", [diag0])):
        v_nan = V[0].at[jnp.array(where)].set(jnp.nan)
        for name, f in fns.items():
            try:
                x = np.asarray(jax.jit(f)(v_nan, B[0]))
                out[name][tag] = ("solution all finite (NaN not reported)"
                                  if np.all(np.isfinite(x)) else "solution non-finite")
            except Exception as e:  # noqa: BLE001
                out[name][tag] = f"raised {type(e).__name__}: {str(e)[:150]}"
    # is the analysis token keyed by the pattern only, or by the values too? (decides whether an
    # analyze inside the jitted Newton step would be reused when only the values change)
    from pardiso_mkl_jax import _ffi

    t_a, _ = primitive.analyze(indptr, indices, V[0][take], matrix_type=mt)
    t_b, _ = primitive.analyze(indptr, indices, V[1][take], matrix_type=mt)
    out["pmj_analysis_token"] = {
        "same_pattern_new_values_same_token": bool(int(t_a.id) == int(t_b.id)),
        "analysis_count_token_a": int(_ffi.analysis_count(t_a.id)),
        "analysis_count_token_b": int(_ffi.analysis_count(t_b.id))}
    primitive.release(t_a)
    primitive.release(t_b)
    g_ref = out["klu"]["grad_values"]
    for name in fns:
        row = out[name]
        if isinstance(row["grad_values"], np.ndarray):
            gv = row["grad_values"]
            row["grad_values"] = ("ok, max rel diff to klu "
                                  f"{float(np.max(np.abs(gv - g_ref)) / np.max(np.abs(g_ref))):.1e}")
    return out


# ----------------------------------------------------------------------------------------- workers
def worker(args):
    """Subprocess: one backend on a saved matrix; optionally with a persistent cache dir."""
    if args.cache_dir:
        jax.config.update("jax_compilation_cache_dir", args.cache_dir)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    events = []
    from jax import monitoring

    monitoring.register_event_listener(lambda e, **kw: events.append(e))
    d = np.load(args.matrix)
    rows, cols, v, b = d["rows"], d["cols"], d["values"], d["b"]
    n = b.size
    name = args.worker
    call = make_backend(name, rows, cols, n, v, int(args.threads))
    before = len(os.listdir(args.cache_dir)) if args.cache_dir else None
    xs = [call(jnp.asarray(v), jnp.asarray(b)) for _ in range(3)]
    after = len(os.listdir(args.cache_dir)) if args.cache_dir else None
    A = full_csr(rows, cols, v, n)
    print(json.dumps({
        "backend": name, "sha": [sha(x) for x in xs], "rel_residual": rel_residual(A, xs[0], b),
        "cache_entries_before": before, "cache_entries_after": after,
        "cache_files": sorted(os.listdir(args.cache_dir)) if args.cache_dir else None,
        "solve_program_entry": (any(f.startswith(f"jit_solve_{name}-")
                                    for f in os.listdir(args.cache_dir))
                                if args.cache_dir else None),
        "cache_hits": sum(e == "/jax/compilation_cache/cache_hits" for e in events),
        "cache_misses": sum(e == "/jax/compilation_cache/cache_misses" for e in events),
        "mkl_threads": mkl_threads(),
        "jaxgrow_pardiso_loaded": "jaxgrow.solvers.pardiso" in sys.modules}))


def run_worker(name, matrix, threads, cache_dir=None):
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", name, "--matrix", matrix,
           "--threads", str(threads)]
    if cache_dir:
        cmd += ["--cache-dir", cache_dir]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        return {"error": p.stderr[-1500:]}
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("{")][-1]
    return json.loads(line)


def subprocess_checks(st, threads):
    """Cross-process bitwise reproducibility and the persistent compilation cache."""
    tmp = tempfile.mkdtemp(prefix="pardiso_binding_")
    matrix = os.path.join(tmp, "matrix.npz")
    b = np.random.default_rng(3).standard_normal(st["n"])
    np.savez(matrix, rows=st["rows"], cols=st["cols"], values=st["values"][-1], b=b)
    out = {"matrix_n_dofs": st["n"], "reproducibility": {}, "compile_cache": {}}
    for name in ("klu", "jg_pardiso", "pmj", "pmj_default", "pmj_oneshot",
                 "pmj_oneshot_constpattern"):
        a, c = run_worker(name, matrix, threads), run_worker(name, matrix, threads)
        out["reproducibility"][name] = {
            "process_1": a, "process_2": c,
            "bitwise_identical_across_processes": bool(
                "sha" in a and "sha" in c and len(set(a["sha"] + c["sha"])) == 1)}
        cache = os.path.join(tmp, f"cache_{name}")
        os.makedirs(cache)
        first, second = (run_worker(name, matrix, threads, cache),
                         run_worker(name, matrix, threads, cache))
        out["compile_cache"][name] = {
            "first_process": first, "second_process": second,
            "solve_program_entry_written": bool(first.get("solve_program_entry")),
            "second_process_hits": second.get("cache_hits"),
            "second_process_misses": second.get("cache_misses"),
            "second_process_compiled_nothing_new": (
                second.get("cache_entries_after") == first.get("cache_entries_after")),
            "second_process_result_same_bits": bool(
                "sha" in first and "sha" in second and first["sha"][0] == second["sha"][0])}
        print(f"  subprocess checks {name}: cross-process bitwise "
              f"{out['reproducibility'][name]['bitwise_identical_across_processes']}, solve program "
              f"cached {out['compile_cache'][name]['solve_program_entry_written']}", flush=True)
    shutil.rmtree(tmp, ignore_errors=True)
    return out


# ----------------------------------------------------------------------------------------- install size
def install_size():
    import importlib.metadata as md

    def dist_bytes(dist):
        files = md.distribution(dist).files or []
        tot = 0
        for f in files:
            p = f.locate()
            if os.path.isfile(p):
                tot += os.path.getsize(p)
        return tot

    sizes = {}
    for d in ("pardiso-mkl-jax", "equinox", "jaxtyping", "wadler-lindig", "mkl", "intel-openmp",
              "tbb", "tcmlib", "umf", "intel-cmplr-lib-ur", "scipy"):
        try:
            sizes[d] = round(dist_bytes(d) / 2**20, 1)
        except Exception:  # noqa: BLE001
            sizes[d] = None
    req = md.requires("pardiso-mkl-jax")
    # mkl (+ intel-openmp, tbb, ...) is what jaxgrow's own `pardiso` extra installs already, and
    # jaxtyping / wadler-lindig come with klujax, scipy with jax: new are pardiso-mkl-jax and
    # equinox
    return {"MiB_per_distribution": sizes, "pardiso_mkl_jax_requires": req,
            "required_by": {d: sorted(x.metadata["Name"] for x in md.distributions()
                                      if any(r.split()[0].split(";")[0].split(">")[0]
                                             .split("<")[0].split("=")[0].split("[")[0].lower()
                                             .replace("_", "-") == d
                                             for r in (x.requires or [])))
                            for d in ("equinox", "jaxtyping", "mkl", "scipy")},
            "new_beyond_jaxgrow_pardiso_extra_MiB": round(sum(
                sizes[d] or 0 for d in ("pardiso-mkl-jax", "equinox")), 1),
            "mkl_stack_MiB(already in jaxgrow[pardiso])": round(sum(
                sizes[d] or 0 for d in ("mkl", "intel-openmp", "tbb", "tcmlib", "umf",
                                        "intel-cmplr-lib-ur")), 1)}


# ----------------------------------------------------------------------------------------- main
def main():
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", default="128x16,256x32,512x64")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", default=os.path.join(ROOT, "benchmarks", "results",
                                                 "pardiso_binding.json"))
    p.add_argument("--wait-for", default="benchmarks/memory.py",
                   help="comma-separated pgrep -f patterns to wait for before starting")
    p.add_argument("--wait-max-s", type=float, default=25 * 60)
    p.add_argument("--no-subprocess", action="store_true")
    p.add_argument("--worker")
    p.add_argument("--matrix")
    p.add_argument("--threads", default="0")
    p.add_argument("--cache-dir")
    args = p.parse_args()
    if args.worker:
        return worker(args)

    import jaxgrow.io

    # another benchmark on this machine: wait for it before any work (poll 30 s, up to 25 min)
    wait = wait_for(args.wait_for, 30, args.wait_max_s) if args.wait_for else None
    t_start = time.time()
    threads = mkl_threads()
    res = {"provenance": jaxgrow.io.provenance(), "mkl_max_threads": threads, "wait": wait,
           "load_avg_start": load_avg()}
    try:
        res["provenance"]["machine"]["cpu_model"] = next(
            ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if "model name" in ln)
    except Exception:  # noqa: BLE001
        pass
    import importlib.metadata as md

    res["provenance"]["versions"]["pardiso-mkl-jax"] = md.version("pardiso-mkl-jax")
    res["provenance"]["versions"]["scipy"] = md.version("scipy")
    print("install size", flush=True)
    res["install_size"] = install_size()
    print("API checks (jit/vmap/grad) on 48x6", flush=True)
    res["api"] = api_checks(threads)
    print("inertia check, 10 shifted 48x6 Hessians", flush=True)
    res["inertia"] = inertia_check(count=10, threads=threads)
    print("  agree:", res["inertia"]["agree_counts"], flush=True)
    sizes = [tuple(int(t) for t in s.split("x")) for s in args.sizes.split(",")]
    states = {}
    for nt, nr in sizes:
        print(f"building states {nt}x{nr}", flush=True)
        states[(nt, nr)] = build_states(nt, nr)
    if not args.no_subprocess:
        big = sizes[-1]
        print(f"subprocess checks on {big[0]}x{big[1]}", flush=True)
        res["subprocess_checks"] = subprocess_checks(states[big], threads)
    res["load_avg_timing_start"] = load_avg()
    res["other_busy_processes"] = {"timing_start": busy_processes()}
    res["sizes"] = {}
    for nt, nr in sizes:
        label = f"{nt}x{nr}"
        print(f"timing {label}", flush=True)
        res["sizes"][label] = time_size(label, states[(nt, nr)], args.repeats, threads)
        res["other_busy_processes"][f"after_{label}"] = busy_processes()
    print("other busy processes during timing:", res["other_busy_processes"], flush=True)
    res["load_avg_end"] = load_avg()
    res["total_wall_s"] = round(time.time() - t_start, 1)  # after the wait
    from jaxgrow.io import write_json

    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    write_json(args.out, res)
    print(f"wrote {args.out} in {res['total_wall_s']} s", flush=True)


if __name__ == "__main__":
    main()
