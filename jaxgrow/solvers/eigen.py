"""The few eigenvalues of smallest magnitude of a large sparse symmetric matrix.

Used for stability along an equilibrium path: an eigenvalue of the Hessian that crosses zero
marks a bifurcation or a fold, and the number of negative ones among those computed is the
inertia of the state (for the modes found: a state with more negative eigenvalues than
``k`` reports ``k``).

Method: block inverse (subspace) iteration with Rayleigh–Ritz, i.e. shift-invert at σ = 0.
Each iteration solves H·Y = X for the whole block with one sparse factorisation (the
solver's multi-column right-hand side), orthonormalises Y (QR), forms T = Qᵀ H Q, and
takes its eigenpairs as the new Ritz pairs. The eigenvalue nearest 0 converges at the rate
|λ₁|/|λ_{m+1}| per iteration (m = k + oversampling), so a crossing eigenvalue — the one
that matters — converges fastest. Known exact null directions (e.g. a rigid rotation) are
projected out of every iterate. Generic: it sees a mat-vec and a solve, never a mesh.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

__all__ = ["EigenResult", "smallest_eigenpairs"]


class EigenResult(NamedTuple):
    """values: (k,) sorted by |λ| (smallest first); vectors: (n, k) orthonormal;
    residuals: (k,) ‖Hv − λv‖ / max(|λ_max of T|, tiny); iterations: () int."""

    values: jax.Array
    vectors: jax.Array
    residuals: jax.Array
    iterations: jax.Array


def _deflate(X, null):
    if null is None:
        return X
    return X - null @ (null.T @ X)


def smallest_eigenpairs(matvec: Callable, solve: Callable, n: int, k: int = 4,
                        null=None, oversample: int = 4, max_iterations: int = 60,
                        tol: float = 1e-8, seed: int = 0) -> EigenResult:
    """k eigenpairs of smallest |λ| of a symmetric nonsingular H (jit-compatible).

    Args:
        matvec: X (n, m) -> H X.
        solve: X (n, m) -> H⁻¹ X (one factorisation per call is fine).
        n: size of H. k: number of pairs wanted.
        null: (n, j) orthonormal columns spanning directions to exclude, or None.
        oversample: extra block columns (faster, more reliable convergence).
        tol: stop when every wanted residual ‖Hv − λv‖ ≤ tol·‖T‖.
    """
    m = k + oversample
    X = jax.random.normal(jax.random.PRNGKey(seed), (n, m), dtype=jnp.float64)
    X, _ = jnp.linalg.qr(_deflate(X, null))

    def ritz(Q):
        HQ = matvec(Q)
        T = 0.5 * (Q.T @ HQ + (Q.T @ HQ).T)
        theta, S = jnp.linalg.eigh(T)
        order = jnp.argsort(jnp.abs(theta))
        theta, S = theta[order], S[:, order]
        V, HV = Q @ S, HQ @ S
        scale = jnp.maximum(jnp.max(jnp.abs(theta)), jnp.finfo(theta.dtype).tiny)
        res = jnp.linalg.norm(HV - V * theta, axis=0) / scale
        return theta, V, res

    def body(c):
        Q, _, _, _, it = c
        Y = _deflate(solve(Q), null)
        Q, _ = jnp.linalg.qr(Y)
        theta, V, res = ritz(Q)
        return V, theta, V, res, it + 1

    def cond(c):
        _, _, _, res, it = c
        return (jnp.max(res[:k]) > tol) & (it < max_iterations)

    theta0, V0, res0 = ritz(X)
    _, theta, V, res, it = jax.lax.while_loop(cond, body, (V0, theta0, V0, res0,
                                                           jnp.zeros((), jnp.int32)))
    return EigenResult(theta[:k], V[:, :k], res[:k], it)
