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

Two exact savings, both optional per group (the eigensolver is most of a projected
Hessian's cost: ~3.4 µs per 6×6 block, ~1.5 µs per 4×4 one on a 2-core CPU):

* **A reduced basis.** The energy of a triangle or of a point–edge pair does not change when
  its three nodes translate together, so its 6×6 Hessian H vanishes on the two translations
  and H = Q (QᵀHQ) Qᵀ with Q (6, 4) an orthonormal basis of their complement
  (:func:`translation_complement`). The eigenpairs of H off that kernel are those of the
  4×4 QᵀHQ mapped by Q, so projecting QᵀHQ and mapping back gives the same projection.
* **Compaction.** Of a fixed-capacity list of contact pairs, only the few within the barrier's
  reach have a non-zero Hessian. A group given a compaction capacity K has its non-zero
  blocks gathered (at most K, in their order) and only those go to the eigensolver; a zero
  block is its own projection. When more than K are non-zero, a ``lax.cond`` takes the
  branch that projects the whole group (the same single eigh call, with every block).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["project_psd", "project_psd_blocks", "translation_complement"]


def project_psd(blocks):
    """(..., k, k) symmetric blocks → nearest PSD blocks (eigenvalues clamped at 0)."""
    sym = 0.5 * (blocks + jnp.swapaxes(blocks, -1, -2))
    w, v = jnp.linalg.eigh(sym)
    return jnp.einsum("...ik,...k,...jk->...ij", v, jnp.maximum(w, 0.0), v)


def translation_complement(n_points: int, dim: int = 2) -> np.ndarray:
    """(n_points·dim, (n_points − 1)·dim) orthonormal basis of the vectors orthogonal to the
    rigid translations of n_points points in ``dim`` dimensions (unknowns ordered point by
    point: x0, y0, x1, y1, …)."""
    t = np.kron(np.ones((n_points, 1)), np.eye(dim)) / np.sqrt(n_points)  # the translations
    q, _ = np.linalg.qr(np.concatenate([t, np.eye(n_points * dim)], axis=1))
    return q[:, dim:n_points * dim]


def project_psd_blocks(*groups, bases=None, compact=None):
    """Project several groups of square blocks, (n_i, k_i, k_i) each, with a single eigh.

    Args:
        groups: (n_i, k_i, k_i) symmetric blocks.
        bases: None, or one entry per group: None or Q_i (k_i, r_i) with orthonormal columns
            such that the blocks vanish on the complement of span(Q_i) (for element and pair
            Hessians, :func:`translation_complement`); the group is projected through its
            r_i×r_i blocks QᵢᵀHQᵢ (exact under that assumption; see the module docstring).
        compact: None, or one entry per group: None or K_i, a capacity for the group's
            non-zero blocks (only those reach the eigensolver; all of them do if there are
            more than K_i).

    Returns the projected groups with their original shapes. Non-finite blocks give
    non-finite output (the caller's descent test then rejects the direction).
    """
    n_groups = len(groups)
    bases = [None] * n_groups if bases is None else list(bases)
    compact = [None] * n_groups if compact is None else list(compact)
    if len(bases) != n_groups or len(compact) != n_groups:
        raise ValueError("bases and compact need one entry per group")
    reduced = []
    for b, q in zip(groups, bases):
        if q is not None:
            q = jnp.asarray(q, b.dtype)
            b = jnp.einsum("ia,nij,jb->nab", q, b, q)
        reduced.append(b)
    k = max(b.shape[-1] for b in reduced)

    def eig_all(blocks):
        padded = [jnp.pad(b, ((0, 0), (0, k - b.shape[-1]), (0, k - b.shape[-1])))
                  for b in blocks]
        out = project_psd(jnp.concatenate(padded, axis=0))
        result, start = [], 0
        for b in blocks:
            n, kb = b.shape[0], b.shape[-1]
            result.append(out[start:start + n, :kb, :kb])
            start += n
        return result

    slots = [i for i, c in enumerate(compact) if c is not None and c < reduced[i].shape[0]]
    if not slots:
        projected = eig_all(reduced)
    else:
        index, overflow = {}, jnp.asarray(False)
        for i in slots:
            b = reduced[i]
            nonzero = jnp.any(b != 0.0, axis=(1, 2))
            overflow = overflow | (jnp.sum(nonzero) > compact[i])
            index[i] = jnp.nonzero(nonzero, size=compact[i], fill_value=b.shape[0])[0]

        def gathered(blocks):
            out = list(blocks)
            for i in slots:
                out[i] = blocks[i].at[index[i]].get(mode="fill", fill_value=0.0)
            res = eig_all(out)
            for i in slots:
                res[i] = jnp.zeros_like(blocks[i]).at[index[i]].set(res[i], mode="drop")
            return res

        projected = jax.lax.cond(overflow, eig_all, gathered, reduced)
    result = []
    for p, q in zip(projected, bases):
        if q is not None:
            q = jnp.asarray(q, p.dtype)
            p = jnp.einsum("ia,nab,jb->nij", q, p, q)
        result.append(p)
    return tuple(result)
