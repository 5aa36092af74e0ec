"""P1 triangle energy: kinematics, one-element energy, and sparse block assembly.

A P1 triangle has a constant deformation gradient F = Ds·Dm⁻¹, where Dm = [X1−X0, X2−X0]
and Ds = [x1−x0, x2−x0] (2×2, columns are edge vectors). One-point quadrature is exact:

    E_e = |T_e| · det(G_e) · W(F_e G_e⁻¹),

with |T_e| the reference area and G_e evaluated in the local polar frame of the element's
reference centroid. The one-element energy is written for a single triangle and ``vmap``-ped
over elements; its 6×6 Hessian comes from ``jax.hessian`` and is scattered into a sparse
matrix with a pattern fixed at set-up (:class:`BlockPattern`).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .material import grown_energy_density, grown_energy_density_near_identity

__all__ = [
    "ElementGeometry",
    "element_geometry",
    "deformation_gradients",
    "element_energy",
    "element_energies",
    "BlockPattern",
    "block_pattern",
    "pair_triangles",
    "mean_dilatation",
    "quad_energies_u",
    "quad_hessians_u",
]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ElementGeometry:
    """Reference geometry of P1 triangles (a pytree of arrays).

    Attributes:
        dm_inv: (E, 2, 2) inverse reference edge matrices Dm⁻¹.
        area: (E,) reference areas |T_e| (units of B²).
        e_r: (E, 2) unit radial direction at each reference centroid (growth frame).
        radius: (E,) reference radius of each centroid.
    """

    dm_inv: jax.Array
    area: jax.Array
    e_r: jax.Array
    radius: jax.Array


def element_geometry(X, triangles) -> ElementGeometry:
    """Geometry of the triangles ``triangles`` (E, 3) over reference nodes ``X`` (N, 2)."""
    Xe = X[triangles]
    dm = jnp.stack([Xe[:, 1] - Xe[:, 0], Xe[:, 2] - Xe[:, 0]], axis=-1)
    det = dm[:, 0, 0] * dm[:, 1, 1] - dm[:, 0, 1] * dm[:, 1, 0]
    dm_inv = jnp.stack(
        [jnp.stack([dm[:, 1, 1], -dm[:, 0, 1]], -1), jnp.stack([-dm[:, 1, 0], dm[:, 0, 0]], -1)],
        -2,
    ) / det[:, None, None]
    centroid = Xe.mean(axis=1)
    radius = jnp.linalg.norm(centroid, axis=1)
    return ElementGeometry(dm_inv=dm_inv, area=0.5 * det, e_r=centroid / radius[:, None], radius=radius)


def nodal_areas(area, triangles, n_nodes: int):
    """(N,) lumped nodal areas w_i = Σ_{e ∋ i} |T_e|/3 from the (E,) element areas."""
    return jax.ops.segment_sum(jnp.repeat(area / 3.0, 3), jnp.asarray(triangles).reshape(-1),
                               n_nodes)


def deformation_gradients(x, triangles, geom: ElementGeometry):
    """(E, 2, 2) deformation gradients of the current nodes ``x`` (N, 2)."""
    xe = x[triangles]
    ds = jnp.stack([xe[:, 1] - xe[:, 0], xe[:, 2] - xe[:, 0]], axis=-1)
    return ds @ geom.dm_inv


def element_energy(xe, dm_inv, area, e_r, g_r, g_theta, mu, kappa):
    """Energy of one triangle (scalar), xe (3, 2) current node positions."""
    ds = jnp.stack([xe[1] - xe[0], xe[2] - xe[0]], axis=-1)
    F = ds @ dm_inv
    return area * grown_energy_density(F, g_r, g_theta, e_r, mu, kappa)


def element_energy_u(ue, dm_inv, area, e_r, g_r, g_theta, mu, kappa):
    """Energy of one triangle from its nodal displacements ue (3, 2).

    F = I + Du·Dm⁻¹ with Du = [u1 − u0, u2 − u0]. This equals Ds·Dm⁻¹ exactly, but its round-off
    is ε|u|/ℓ instead of ε|x|/ℓ (ℓ the element size): with |x| ~ B and ℓ ~ 1e-3 B that is what
    lets the residual reach 1e-9 on thin, finely meshed walls.
    """
    du = jnp.stack([ue[1] - ue[0], ue[2] - ue[0]], axis=-1)
    F = jnp.eye(2, dtype=ue.dtype) + du @ dm_inv
    return area * grown_energy_density(F, g_r, g_theta, e_r, mu, kappa)


def element_energy_u_near_identity(ue, dm_inv, area, e_r, g_r, g_theta, mu, kappa):
    """:func:`element_energy_u` through the displacement gradient D = Du·Dm⁻¹ without forming
    F = I + D (:func:`jaxgrow.material.grown_energy_density_near_identity`): the same energy,
    with round-off relative to the strain instead of to 1."""
    du = jnp.stack([ue[1] - ue[0], ue[2] - ue[0]], axis=-1)
    return area * grown_energy_density_near_identity(du @ dm_inv, g_r, g_theta, e_r, mu, kappa)


_PER_ELEMENT = (0, 0, 0, 0, 0, 0, 0, 0)


def _per_element(mu, kappa, n_elements):
    """Moduli as (E,) arrays: scalars (one material) are broadcast."""
    full = lambda v: jnp.broadcast_to(jnp.asarray(v), (n_elements,))  # noqa: E731
    return full(mu), full(kappa)


def _energies(one, v, triangles, geom, g_r, g_theta, mu, kappa):
    """vmap the one-element energy ``one`` over elements; v (N, 2) nodal values; mu, kappa
    scalars or (E,)."""
    mu, kappa = _per_element(mu, kappa, geom.area.shape[0])
    return jax.vmap(one, in_axes=_PER_ELEMENT)(
        v[triangles], geom.dm_inv, geom.area, geom.e_r, g_r, g_theta, mu, kappa)


def _hessians(one, v, triangles, geom, g_r, g_theta, mu, kappa):
    """vmap jax.hessian of ``one`` (flattened to 6 dofs, local order 2a + d) over elements."""
    mu, kappa = _per_element(mu, kappa, geom.area.shape[0])
    flat = lambda ve, *args: one(ve.reshape(3, 2), *args)  # noqa: E731
    return jax.vmap(jax.hessian(flat), in_axes=_PER_ELEMENT)(
        v[triangles].reshape(-1, 6), geom.dm_inv, geom.area, geom.e_r, g_r, g_theta, mu, kappa)


def element_energies_u(u, triangles, geom: ElementGeometry, g_r, g_theta, mu, kappa,
                       near_identity: bool = False):
    """(E,) element energies from nodal displacements u (N, 2); g_r, g_theta (E,);
    ``near_identity``: through :func:`element_energy_u_near_identity`."""
    one = element_energy_u_near_identity if near_identity else element_energy_u
    return _energies(one, u, triangles, geom, g_r, g_theta, mu, kappa)


def element_hessians_u(u, triangles, geom: ElementGeometry, g_r, g_theta, mu, kappa,
                       near_identity: bool = False):
    """(E, 6, 6) element Hessians (autodiff) from displacements; local dof 2a + d."""
    one = element_energy_u_near_identity if near_identity else element_energy_u
    return _hessians(one, u, triangles, geom, g_r, g_theta, mu, kappa)


def element_energies(x, triangles, geom: ElementGeometry, g_r, g_theta, mu, kappa):
    """(E,) element energies from current positions x (N, 2) (reference form for tests)."""
    return _energies(element_energy, x, triangles, geom, g_r, g_theta, mu, kappa)


def element_hessians(x, triangles, geom: ElementGeometry, g_r, g_theta, mu, kappa):
    """(E, 6, 6) element Hessians from current positions (reference form for tests)."""
    return _hessians(element_energy, x, triangles, geom, g_r, g_theta, mu, kappa)


def pair_triangles(triangles):
    """Quads of two triangles for the mean-dilatation volumetric term (NumPy, at set-up).

    Triangle q and triangle q + E/2 must share an edge (the layout of
    :func:`jaxgrow.mesh.annulus_mesh`'s "alternating" and "one-way" patterns: all first
    triangles of the quads, then all second ones).

    Returns:
        quads: (Q, 4) node indices of each quad (the first triangle's three, then the
            second's node off the shared edge); local: (Q, 2, 3) each triangle's nodes as
            indices into its quad's four; elements: (Q, 2) the two triangles' indices.

    Raises:
        ValueError: where the triangles do not pair that way (odd count, or a pair without a
            shared edge).
    """
    tri = np.asarray(triangles)
    n = tri.shape[0]
    if n % 2:
        raise ValueError(f"the triangles do not pair into quads: {n} triangles")
    t1, t2 = tri[: n // 2], tri[n // 2:]
    shared = (t2[:, :, None] == t1[:, None, :])  # (Q, 3 of t2, 3 of t1)
    in_t1 = shared.any(axis=2)
    if not np.all(in_t1.sum(axis=1) == 2):
        raise ValueError("the triangles do not pair into quads: triangle q and q + E/2 "
                         "share no edge (a mesh of the 'alternating' or 'one-way' pattern "
                         "is needed)")
    extra = t2[np.arange(n // 2), np.argmin(in_t1, axis=1)]
    quads = np.concatenate([t1, extra[:, None]], axis=1)
    local = np.stack([np.broadcast_to(np.arange(3), t1.shape),
                      np.argmax(t2[:, :, None] == quads[:, None, :], axis=2)], axis=1)
    elements = np.stack([np.arange(n // 2), np.arange(n // 2, n)], axis=1)
    return quads, local, elements


def quad_energy_u(uq, local, dm_inv, area, e_r, g_r, g_theta, mu, kappa,
                  near_identity: bool = False):
    """Energy of one quad of two triangles with a mean dilatation (scalar), uq (4, 2) its
    nodal displacements, the other arguments the two triangles' values ((2, ...) each):

        E_q = Σ_{k=1,2} |T_k| det(G_k) μ_k/2 (I1,k − 3 − 2 ln J_k)  +  κ_q/2 V_q (ln J̄_q)²,

        J̄_q = v_q / V_q,  v_q = Σ_k |T_k| det F_k,  V_q = Σ_k |T_k| det G_k,
        κ_q = Σ_k |T_k| det G_k κ_k / V_q:

    the shear part per triangle, the volumetric part on the quad's current over grown area
    (Nagtegaal, Parks & Rice 1974): one incompressibility constraint per quad instead of one
    per triangle, so that nearly incompressible P1 triangles do not lock. +inf if a triangle
    is inverted."""
    ue = uq[local]  # (2, 3, 2)
    du = jnp.stack([ue[:, 1] - ue[:, 0], ue[:, 2] - ue[:, 0]], axis=-1)
    D = du @ dm_inv
    zero = jnp.zeros_like(kappa)
    if near_identity:
        w = grown_energy_density_near_identity(D, g_r, g_theta, e_r, mu, zero)
    else:
        w = grown_energy_density(jnp.eye(2, dtype=D.dtype) + D, g_r, g_theta, e_r, mu, zero)
    det_f_minus_1 = D[:, 0, 0] + D[:, 1, 1] + D[:, 0, 0] * D[:, 1, 1] - D[:, 0, 1] * D[:, 1, 0]
    log_j, big_v, kappa_q, ok = mean_dilatation(area, g_r * g_theta, det_f_minus_1, kappa)
    return jnp.where(ok, jnp.sum(area * w) + 0.5 * kappa_q * big_v * log_j**2, jnp.inf)


def mean_dilatation(area, det_g, det_f_minus_1, kappa):
    """ln J̄, V, κ_q and v > 0 of quads from their triangles' values along the last axis
    (|T_k|, det G_k, det F_k − 1, κ_k; (..., 2) each): J̄ = v/V with v = Σ|T_k| det F_k,
    V = Σ|T_k| det G_k, κ_q = Σ|T_k| det G_k κ_k / V (:func:`quad_energy_u`). ln J̄ is taken
    of 1 + (v − V)/V, whose round-off is relative to the strain; 0 where v ≤ 0."""
    big_v = jnp.sum(area * det_g, axis=-1)
    dv = jnp.sum(area * (det_f_minus_1 + (1.0 - det_g)), axis=-1)  # v − V
    ok = dv / big_v > -1.0  # v > 0, as it is wherever both triangles are un-inverted
    log_j = jnp.log1p(jnp.where(ok, dv / big_v, 0.0))  # NaN-safe: finite masked gradient
    kappa_q = jnp.sum(area * det_g * kappa, axis=-1) / big_v
    return log_j, big_v, kappa_q, ok


def _quad_args(quads, local, elements, geom, g_r, g_theta, mu, kappa):
    mu, kappa = _per_element(mu, kappa, geom.area.shape[0])
    e = elements
    return (local, geom.dm_inv[e], geom.area[e], geom.e_r[e], g_r[e], g_theta[e], mu[e],
            kappa[e])


def quad_energies_u(u, quads, local, elements, geom: ElementGeometry, g_r, g_theta, mu,
                    kappa, near_identity: bool = False):
    """(Q,) quad energies (:func:`quad_energy_u`) from nodal displacements u (N, 2);
    g_r, g_theta (E,); mu, kappa scalars or (E,); quads, local, elements from
    :func:`pair_triangles`."""
    one = lambda uq, *a: quad_energy_u(uq, *a, near_identity=near_identity)  # noqa: E731
    return jax.vmap(one)(u[quads], *_quad_args(quads, local, elements, geom, g_r, g_theta,
                                               mu, kappa))


def quad_hessians_u(u, quads, local, elements, geom: ElementGeometry, g_r, g_theta, mu,
                    kappa, near_identity: bool = False):
    """(Q, 8, 8) quad Hessians (autodiff) of :func:`quad_energy_u`; local dof 2a + d over the
    quad's four nodes."""
    def flat(uq, *a):
        return quad_energy_u(uq.reshape(4, 2), *a, near_identity=near_identity)

    return jax.vmap(jax.hessian(flat))(
        u[quads].reshape(-1, 8), *_quad_args(quads, local, elements, geom, g_r, g_theta, mu,
                                             kappa))


@dataclasses.dataclass(frozen=True)
class BlockPattern:
    """Fixed sparsity pattern of a sum of dense nodal blocks (static NumPy data).

    Attributes:
        rows, cols: (nnz,) int32 unique COO coordinates (row-major sorted), 2 dofs per node.
        block_maps: one (n_b, 2k, 2k) int array per block family, mapping each local
            Hessian entry to its position in ``rows``/``cols``.
        diag: (n_dofs,) position of each diagonal entry.
        n_dofs: matrix size.
    """

    rows: np.ndarray
    cols: np.ndarray
    block_maps: tuple
    diag: np.ndarray
    n_dofs: int

    @property
    def nnz(self) -> int:
        return int(self.rows.shape[0])

    def assemble(self, blocks, diagonal_shift=0.0):
        """Sum local blocks (list of (n_b, 2k, 2k) arrays) into (nnz,) values."""
        vals = [b.reshape(-1) for b in blocks]
        idx = [jnp.asarray(m.reshape(-1)) for m in self.block_maps]
        out = jax.ops.segment_sum(jnp.concatenate(vals), jnp.concatenate(idx), self.nnz)
        return out.at[jnp.asarray(self.diag)].add(diagonal_shift)

    def to_scipy(self, values):
        """The assembled matrix as a ``scipy.sparse.csc_matrix`` (for tests and benchmarks)."""
        import scipy.sparse as sp

        return sp.csc_matrix(
            (np.asarray(values), (self.rows, self.cols)), shape=(self.n_dofs, self.n_dofs)
        )


def block_pattern(connectivities, n_nodes: int) -> BlockPattern:
    """Build the pattern for block families given as (n_b, k) node-index arrays."""
    all_r, all_c, sizes = [], [], []
    for conn in connectivities:
        conn = np.asarray(conn)
        dofs = (2 * conn[:, :, None] + np.arange(2)).reshape(conn.shape[0], -1)  # (n_b, 2k)
        r = np.broadcast_to(dofs[:, :, None], dofs.shape + dofs.shape[-1:])
        c = np.broadcast_to(dofs[:, None, :], dofs.shape + dofs.shape[-1:])
        all_r.append(r.reshape(-1))
        all_c.append(c.reshape(-1))
        sizes.append(r.shape)
    n_dofs = 2 * n_nodes
    diag_dofs = np.arange(n_dofs)
    keys = np.concatenate(all_r + [diag_dofs]).astype(np.int64) * n_dofs + np.concatenate(
        all_c + [diag_dofs]
    )
    uniq, inverse = np.unique(keys, return_inverse=True)
    maps, start = [], 0
    for shape in sizes:
        n = int(np.prod(shape))
        maps.append(inverse[start : start + n].reshape(shape).astype(np.int32))
        start += n
    diag = inverse[start:].astype(np.int32)
    return BlockPattern(
        rows=(uniq // n_dofs).astype(np.int32),
        cols=(uniq % n_dofs).astype(np.int32),
        block_maps=tuple(maps),
        diag=diag,
        n_dofs=n_dofs,
    )
