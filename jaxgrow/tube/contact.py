"""Self-contact of the tube's boundary as data: candidate lists, their sparse pattern, and the
point–edge barrier energy and Hessian over a list.

Candidate pairs (fixed capacity, rebuilt outside jit, as jax-md's neighbour lists): at a
build, at positions x_b, every (node, edge) pair closer than d̂_s + skin is listed in
:class:`ContactData` (capacity C, padded and masked). Newton caps every step so that no
boundary node moves more than skin/2 from x_b: a pair left out was farther than d̂_s + skin,
each of its three nodes has moved at most skin/2, so it is still farther than d̂_s, its
barrier is exactly zero and it cannot have crossed. The list is exact for every state the
solver visits; when a node has used most of its budget the solve stops with NEEDS_REFRESH
and the driver rebuilds the list.

Sparse matrix with a changing pattern but static shapes: pair blocks couple nodes far apart
in the mesh, so the pattern changes with the list. The linear solvers need unique, row-major
sorted coordinates, so each build computes the union pattern (outside jit) and pads it to a
fixed length with the coordinates of m dummy unknowns appended to the system (right-hand side
0, solution 0). The padding's explicit zeros lie inside disjoint ``dummy_block`` ×
``dummy_block`` diagonal blocks of the dummy part, in transposed pairs (i, j), (j, i), so the
padded pattern stays structurally symmetric (a symmetric solver reads its upper triangle) and
a sparse LU's block triangular form splits the blocks off as small independent ones.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import self_contact as sc
from ..mesh import AnnulusMesh
from ..solvers.linear import SparseMatrix
from .params import DIAGONAL_SHIFT, TubeParams

__all__ = ["ContactOptions", "ContactData", "ContactLayout", "Boundary", "ring_nodes",
           "build_contact", "pair_energy", "pair_hessian_blocks", "assemble_contact",
           "skin_max_step", "pair_max_step", "needs_refresh", "pair_distances"]


@dataclasses.dataclass(frozen=True)
class ContactOptions:
    """Tuning of the candidate lists and their sparse pattern.

    Attributes:
        capacity_per_node: starting capacity, in candidate slots per boundary node (the list
            doubles past it, at the cost of one recompile).
        refresh_fraction: a solve stops for a rebuild once a boundary node has moved this
            fraction of the skin from the build (below the skin/2 that keeps the list exact).
        dummy_block: size of the diagonal blocks of the dummy unknowns holding the padding.
        predictor_chunks: most candidate-list rebuilds along one predictor step.
    """

    capacity_per_node: int = 8
    refresh_fraction: float = 0.4
    dummy_block: int = 16
    predictor_chunks: int = 16


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ContactData:
    """Candidate pairs and the matching sparse pattern (a pytree of arrays).

    Attributes:
        pairs: (C, 3) int32 [point, edge start, edge end]; mask: (C,) bool (valid slots).
        x_build: (n_b, 2) boundary node positions at the build.
        rows, cols: (nnz_cap,) int32 sorted unique coordinates (real dofs, then dummies).
        fe_map: (E, 6, 6), wall_map: (n_out, 2, 2), pair_map: (C, 6, 6) int32 positions.
        diag: (n_dofs,) positions of the real diagonal; dummy_diag: (m,) of the dummies.
    """

    pairs: jax.Array
    mask: jax.Array
    x_build: jax.Array
    rows: jax.Array
    cols: jax.Array
    fe_map: jax.Array
    wall_map: jax.Array
    pair_map: jax.Array
    diag: jax.Array
    dummy_diag: jax.Array


@dataclasses.dataclass(frozen=True)
class ContactLayout:
    """Static sizes of a candidate list of capacity C: m dummy unknowns in blocks of s, and
    nnz_cap = nnz(tube pattern) + 36 C + m stored entries (at most 36·C + m padding entries,
    when every pair entry falls on an FE entry; the m/s blocks hold m·s ≥ 36·C + m)."""

    capacity: int
    n_dummy: int
    nnz_cap: int
    dummy_off: np.ndarray  # off-diagonal dummy slots, block after block (flat m×m indices)

    @classmethod
    def of(cls, capacity: int, pattern_nnz: int, dummy_block: int) -> "ContactLayout":
        s = dummy_block
        n_dummy = s * max(1, math.ceil(36 * capacity / (s * (s - 1))))
        m = n_dummy
        bi, bj = np.triu_indices(s, 1)
        # each block's off-diagonal slots as transposed pairs (i, j), (j, i): every padding
        # length is even (nnz_cap − n − m and the symmetric union's nnz − n both are), so a
        # prefix of this list keeps the pattern structurally symmetric
        local = np.stack([bi * m + bj, bj * m + bi], axis=1).ravel()
        base = (np.arange(0, m, s)[:, None] * (m + 1)).astype(np.int64)  # block corners
        dummy_off = (base + local[None, :]).ravel()
        return cls(capacity=int(capacity), n_dummy=n_dummy,
                   nnz_cap=pattern_nnz + 36 * int(capacity) + n_dummy, dummy_off=dummy_off)


def ring_nodes(mesh: AnnulusMesh, j: int) -> np.ndarray:
    """(n_j,) int64: node ring j of ``mesh`` (0 = inner surface) in angular order: nodes
    j·n_theta … (j + 1)·n_theta − 1, or, where the rings differ in count (``ring_counts``),
    the j-th run of ``ring_counts[j]`` nodes."""
    if mesh.ring_counts is None:
        return j * mesh.n_theta + np.arange(mesh.n_theta, dtype=np.int64)
    start = int(sum(mesh.ring_counts[:j]))
    return np.arange(start, start + mesh.ring_counts[j], dtype=np.int64)


@dataclasses.dataclass(frozen=True)
class Boundary:
    """The boundary of the reference mesh, as the pair barrier sees it.

    Attributes:
        nodes: (n_b,) int64 inner then outer surface nodes; edges: (n_e, 2) int64.
        edge_length: shortest reference edge ℓ_b of the inner surface (units of B).
        is_inner: (N,) bool, true on the inner surface.
        node_weight: (N,) reference boundary length per node (half its two edges).
        inner_loop: (n, 3) inner-surface nodes with their neighbours, counter-clockwise.
        bn: ``nodes`` as a device int32 array.
    """

    nodes: np.ndarray
    edges: np.ndarray
    edge_length: float
    is_inner: np.ndarray
    node_weight: jax.Array
    inner_loop: np.ndarray
    bn: jax.Array

    @classmethod
    def of(cls, mesh: AnnulusMesh, rings=None) -> "Boundary":
        """The inner and outer surfaces of ``mesh``; with ``rings`` (node-ring indices after
        ring 0), the inner surface and those rings instead, each a closed loop (e.g. the two
        faces of a split interface)."""
        if rings is None:
            nodes = np.concatenate([mesh.inner_nodes, mesh.outer_nodes]).astype(np.int64)
            edges = np.concatenate([mesh.inner_edges, mesh.outer_edges]).astype(np.int64)
        else:
            loops = [ring_nodes(mesh, j) for j in rings]
            nodes = np.concatenate([mesh.inner_nodes, *loops]).astype(np.int64)
            edges = np.concatenate([mesh.inner_edges] + [
                np.stack([lp, np.roll(lp, -1)], 1) for lp in loops]).astype(np.int64)
        xb = mesh.nodes[edges]
        lengths = np.linalg.norm(xb[:, 1] - xb[:, 0], axis=1)
        n_inner = len(mesh.inner_edges)  # ℓ_b is the lumen's: the other loops may be finer
        is_inner = np.zeros(mesh.n_nodes, bool)
        is_inner[mesh.inner_nodes] = True
        # each pair is weighted by its point's reference boundary length (a traction-like
        # barrier, as for the wall): half the two adjacent boundary edges
        w = np.zeros(mesh.n_nodes)
        np.add.at(w, edges[:, 0], 0.5 * lengths)
        np.add.at(w, edges[:, 1], 0.5 * lengths)
        return cls(nodes=nodes, edges=edges, edge_length=float(np.min(lengths[:n_inner])),
                   is_inner=is_inner, node_weight=jnp.asarray(w), inner_loop=mesh.inner_loop(),
                   bn=jnp.asarray(nodes, jnp.int32))


def build_contact(layout: ContactLayout, boundary: Boundary, pattern, n_dofs: int, x,
                  reach: float):
    """Candidate pairs within ``reach`` (= d̂_s + skin) of positions x (N, 2) and their padded
    pattern (NumPy, outside jit). Returns (ContactData, None), or (None, n_found) when more
    than ``layout.capacity`` pairs were found (the caller enlarges the layout and builds again)."""
    pairs, mask, n_found, overflow = sc.candidate_pairs(
        x, boundary.nodes, boundary.edges, reach, layout.capacity)
    if overflow:
        return None, n_found
    n, m = n_dofs, layout.n_dummy
    width = n + m
    pairs = np.asarray(pairs, np.int64)
    dofs = (2 * pairs[:, :, None] + np.arange(2)).reshape(-1, 6)
    pair_keys = (dofs[:, :, None] * width + dofs[:, None, :]).reshape(-1)
    fe_keys = pattern.rows.astype(np.int64) * width + pattern.cols
    union = np.unique(np.concatenate([fe_keys, pair_keys]))
    n_pad = layout.nnz_cap - union.size
    # dummy coordinates: all m diagonals, then off-diagonals of the first dummy blocks
    dummy = np.concatenate([np.arange(m, dtype=np.int64) * (m + 1),
                            layout.dummy_off[: n_pad - m]])
    if dummy.size != n_pad:
        raise AssertionError("internal error: dummy block too small for the padding")
    dummy = np.sort(dummy)
    d_rows, d_cols = n + dummy // m, n + dummy % m
    keys = np.concatenate([union, d_rows * width + d_cols])
    pos = lambda k: np.searchsorted(keys, k).astype(np.int32)  # noqa: E731
    fe_pos = pos(fe_keys)
    data = ContactData(
        pairs=jnp.asarray(pairs, jnp.int32), mask=jnp.asarray(mask, bool),
        x_build=jnp.asarray(x[boundary.nodes]), rows=jnp.asarray(keys // width, jnp.int32),
        cols=jnp.asarray(keys % width, jnp.int32),
        fe_map=jnp.asarray(fe_pos[pattern.block_maps[0]]),
        wall_map=jnp.asarray(fe_pos[pattern.block_maps[1]]),
        pair_map=jnp.asarray(pos(pair_keys).reshape(-1, 6, 6)),
        diag=jnp.asarray(fe_pos[pattern.diag]),
        dummy_diag=jnp.asarray(pos((n + np.arange(m)) * width + n + np.arange(m))))
    return data, None


def pair_energy(x, contact: ContactData, node_weight, dhat, stiffness):
    """Σ_pairs w_p κ b(d²; d̂²) over the listed pairs (:func:`jaxgrow.self_contact.pair_barrier`),
    w_p the reference boundary length of the pair's point; x (N, 2)."""
    xp = x[contact.pairs]
    e = jax.vmap(sc.pair_barrier, in_axes=(0, 0, 0, None, None))(
        xp[:, 0], xp[:, 1], xp[:, 2], dhat, stiffness)
    e = node_weight[contact.pairs[:, 0]] * e
    return jnp.sum(jnp.where(contact.mask, e, 0.0))


def pair_hessian_blocks(x, contact: ContactData, node_weight, dhat, stiffness):
    """(C, 6, 6) Hessians of the pair barriers (zero in masked slots); x (N, 2)."""
    def pair(x6, w):
        x3 = x6.reshape(3, 2)
        return w * sc.pair_barrier(x3[0], x3[1], x3[2], dhat, stiffness)

    h_pair = jax.vmap(jax.hessian(pair))(x[contact.pairs].reshape(-1, 6),
                                         node_weight[contact.pairs[:, 0]])
    return jnp.where(contact.mask[:, None, None], h_pair, 0.0)


def assemble_contact(nnz_cap: int, blocks, params: TubeParams,
                     contact: ContactData) -> SparseMatrix:
    """Sparse matrix on n_dofs + m unknowns from (element, wall, pair) blocks: the diagonal
    shift ε = 1e-10 κ on the real diagonal, an identity block on the dummies."""
    h_el, h_wall, h_pair = blocks
    vals = jax.ops.segment_sum(
        jnp.concatenate([h_el.ravel(), h_wall.ravel(), h_pair.ravel()]),
        jnp.concatenate([contact.fe_map.ravel(), contact.wall_map.ravel(),
                         contact.pair_map.ravel()]),
        nnz_cap)
    vals = vals.at[contact.diag].add(DIAGONAL_SHIFT * params.kappa)
    vals = vals.at[contact.dummy_diag].set(1.0)
    return SparseMatrix(contact.rows, contact.cols, vals)


def skin_max_step(bn, y, p, params: TubeParams, contact: ContactData, skin: float):
    """Largest α keeping every boundary node within skin/2 of its position at the build."""
    x = (params.X + y.reshape(-1, 2))[bn]
    return sc.skin_max_step(x, p.reshape(-1, 2)[bn], contact.x_build, 0.5 * skin)


def pair_max_step(y, p, params: TubeParams, contact: ContactData):
    """Point–edge CCD bound along the straight step y + αp over the listed pairs."""
    x = params.X + y.reshape(-1, 2)
    return sc.max_step_pairs(x, p.reshape(-1, 2), contact.pairs, contact.mask)


def needs_refresh(bn, y, params: TubeParams, contact: ContactData, skin: float,
                  fraction: float):
    """True once some boundary node has moved more than fraction·skin from the build."""
    x = (params.X + y.reshape(-1, 2))[bn]
    return jnp.max(jnp.linalg.norm(x - contact.x_build, axis=1)) > fraction * skin


# jitted once (run eagerly, each of its operations would compile on its own)
_pair_distance_sq = jax.jit(jax.vmap(sc.point_edge_distance_sq))


def pair_distances(x, contact: ContactData):
    """(C,) point–edge distances of the listed pairs (NaN for masked slots); x (N, 2) NumPy."""
    pr = np.asarray(contact.pairs)
    d2 = _pair_distance_sq(jnp.asarray(x[pr[:, 0]]), jnp.asarray(x[pr[:, 1]]),
                           jnp.asarray(x[pr[:, 2]]))
    return np.where(np.asarray(contact.mask), np.sqrt(np.asarray(d2)), np.nan)
