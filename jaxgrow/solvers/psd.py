"""Projection of small symmetric blocks onto positive semi-definite matrices.

Used to build a convex model of an energy past an instability (projected Newton): each
element, wall or contact Hessian block H = V diag(w) Vᵀ is replaced by V diag(max(w, 0)) Vᵀ,
the nearest PSD matrix in the Frobenius norm.

All blocks, of whatever size, go through **one** batched ``eigh`` call: they are embedded
in k×k blocks (k the largest size) padded with zeros, which leaves the projection of each
unchanged (the padding adds zero eigenvalues only). One call is not only tidier: on the CPU
the LAPACK eigensolver of jaxlib splits its batch over XLA's intra-op thread pool and waits
for it; two such calls that XLA schedules concurrently (inside a ``lax.while_loop``) can
occupy every worker of a 2-thread pool while each waits for the other's tasks — the
process then hangs at 0 % CPU. ``tests/test_psd.py`` reproduces that case in a subprocess.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["project_psd", "project_psd_blocks"]


def project_psd(blocks):
    """(..., k, k) symmetric blocks → nearest PSD blocks (eigenvalues clamped at 0)."""
    sym = 0.5 * (blocks + jnp.swapaxes(blocks, -1, -2))
    w, v = jnp.linalg.eigh(sym)
    return jnp.einsum("...ik,...k,...jk->...ij", v, jnp.maximum(w, 0.0), v)


def project_psd_blocks(*groups):
    """Project several groups of square blocks, (n_i, k_i, k_i) each, with a single eigh.

    Returns the projected groups with their original shapes. Non-finite blocks give
    non-finite output (the caller's descent test then rejects the direction).
    """
    k = max(b.shape[-1] for b in groups)
    padded = [jnp.pad(b, ((0, 0), (0, k - b.shape[-1]), (0, k - b.shape[-1]))) for b in groups]
    sizes = [b.shape[0] for b in groups]
    out = project_psd(jnp.concatenate(padded, axis=0))
    result, start = [], 0
    for b, n in zip(groups, sizes):
        kb = b.shape[-1]
        result.append(out[start:start + n, :kb, :kb])
        start += n
    return tuple(result)
