"""The tube's energy and its sparse Hessian (units μB² per unit depth).

    E(u) = Σ_e |T_e| det(G_e) W(F_e G_e⁻¹)  +  κ_b Σ_{i ∈ outer} w_i b(Rc − |X_i + u_i|; d̂),

with u = y.reshape(N, 2): the neo-Hookean elements of :mod:`jaxgrow.energy` and the wall
log-barrier of :mod:`jaxgrow.contact`. Every function is pure; ``topo`` is the static
:class:`~jaxgrow.tube.params.TubeTopology`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..contact import wall_energy
from ..energy import (element_energies_u, element_hessians_u, quad_energies_u,
                      quad_hessians_u)
from ..solvers.linear import SparseMatrix
from ..solvers.psd import project_psd_blocks
from .params import DIAGONAL_SHIFT, Growth, TubeParams, TubeTopology, uniform_growth

__all__ = ["tube_energy", "hessian_blocks", "assemble", "tube_hessian", "tube_hessian_psd",
           "bilateral_hessian", "growth_rate_of_gradient"]


def _elastic(topo: TubeTopology, u, params: TubeParams, growth: Growth, hessians: bool):
    """The elastic blocks' energies (or their Hessians): per triangle, or per quad where
    ``topo.volumetric`` is "quad"."""
    if topo.quads is None:
        fn = element_hessians_u if hessians else element_energies_u
        conn = (topo.triangles,)
    else:
        fn = quad_hessians_u if hessians else quad_energies_u
        conn = (topo.quads, topo.quad_local, topo.quad_elements)
    return fn(u, *conn, params.geom, growth.g_r, growth.g_theta, params.element_mu,
              params.element_kappa, topo.near_identity)


def tube_energy(topo: TubeTopology, y, params: TubeParams, growth: Growth):
    """E(y) (scalar) for y (2N,); +inf for an inverted element or a node beyond the wall."""
    u = y.reshape(-1, 2)
    x = params.X + u
    e_el = _elastic(topo, u, params, growth, hessians=False)
    e_wall = wall_energy(x[topo.outer_nodes], params.wall_weights, params.wall_radius,
                         params.dhat, params.wall_stiffness)
    return jnp.sum(e_el) + e_wall


def hessian_blocks(topo: TubeTopology, y, params: TubeParams, growth: Growth):
    """Dense local Hessians of :func:`tube_energy`: elements (E, 6, 6) (quads (Q, 8, 8) with
    ``topo.volumetric`` "quad"), wall nodes (n, 2, 2)."""
    u = y.reshape(-1, 2)
    x = params.X + u
    h_el = _elastic(topo, u, params, growth, hessians=True)

    def node_wall(xi, wi):
        return wall_energy(xi[None], wi[None], params.wall_radius, params.dhat,
                           params.wall_stiffness)

    h_wall = jax.vmap(jax.hessian(node_wall))(x[topo.outer_nodes], params.wall_weights)
    return h_el, h_wall


def assemble(topo: TubeTopology, h_el, h_wall, params: TubeParams) -> SparseMatrix:
    """Sparse matrix of the element and wall blocks, plus the diagonal shift ε = 1e-10 κ."""
    vals = topo.pattern.assemble([h_el, h_wall], diagonal_shift=DIAGONAL_SHIFT * params.kappa)
    return SparseMatrix(topo.rows, topo.cols, vals)


def tube_hessian(topo: TubeTopology, y, params: TubeParams, growth: Growth) -> SparseMatrix:
    """Sparse Hessian of :func:`tube_energy` (plus the diagonal shift)."""
    return assemble(topo, *hessian_blocks(topo, y, params, growth), params)


def tube_hessian_psd(topo: TubeTopology, y, params: TubeParams, growth: Growth) -> SparseMatrix:
    """:func:`tube_hessian` with every element and wall block projected onto the PSD cone (a
    convex model for projected Newton). Where growth does not match the current shape, the
    volumetric stress κ(J − 1) ≫ μ makes the element Hessians strongly indefinite (the
    geometric term κ(J − 1)∇²J), and the plain Newton direction is then often not downhill."""
    return assemble(topo, *project_psd_blocks(*hessian_blocks(topo, y, params, growth)), params)


def bilateral_hessian(topo: TubeTopology, y, params: TubeParams, growth: Growth,
                      stiffness_rel: float = 1e8) -> SparseMatrix:
    """Hessian with the outer surface held on the wall bilaterally (frictionless): the wall
    blocks gain a radial penalty k·n nᵀ (n = x/|x| at each outer node, k = stiffness_rel·μ),
    so an outer node can slide along the wall but not leave it. The barrier's own blocks stay:
    at a wall-supported state they carry the contact pressure's curvature term (tangential
    stiffness p/|x|) that a bilateral wall has too."""
    h_el, h_wall = hessian_blocks(topo, y, params, growth)
    x = (params.X + y.reshape(-1, 2))[topo.outer_nodes]
    nrm = x / jnp.linalg.norm(x, axis=1, keepdims=True)
    h_wall = h_wall + stiffness_rel * params.mu * nrm[:, :, None] * nrm[:, None, :]
    return assemble(topo, h_el, h_wall, params)


def growth_rate_of_gradient(topo: TubeTopology, y, params: TubeParams, g):
    """∂²E/∂y∂g (2N,): how the internal force changes with the isotropic load parameter g
    (each element's share of it from ``topo.growth_share``)."""
    def grad_at(gg):
        energy = lambda yy, p, gr: tube_energy(topo, yy, p, gr)  # noqa: E731
        return jax.grad(energy)(y, params, uniform_growth(topo.n_elements, gg,
                                                          share=topo.growth_share))

    return jax.jvp(grad_at, (jnp.asarray(g, jnp.float64),), (jnp.ones((), jnp.float64),))[1]
