"""Parameters of a confined tube: the pytrees that a solve, a sweep or a gradient carries.

:class:`TubeParams` (geometry, material, wall) and :class:`Growth` (per-element growth ratios)
are registered dataclasses of arrays, so they may be batched with ``jax.vmap`` (a geometry
sweep) or differentiated (an inverse fit). The static part of a tube (topology, sparsity
pattern) is :class:`TubeTopology`.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import theory
from ..contact import wall_barrier_parameters
from ..energy import ElementGeometry, block_pattern, element_geometry, pair_triangles
from ..mesh import AnnulusMesh

__all__ = ["DEFAULT_KAPPA", "DIAGONAL_SHIFT", "VOLUMETRIC", "PairParams", "TubeParams", "Growth",
           "TubeTopology", "make_params", "uniform_growth"]

#: κ/μ of the nearly incompressible model: the error from compressibility is ≲ 1e-3.
DEFAULT_KAPPA = 3.0e4
#: Diagonal shift of every assembled Hessian, relative to κ: it changes a Newton step, never
#: the equations ∇E = 0, and keeps the rigid-rotation null space solvable.
DIAGONAL_SHIFT = 1e-10
#: Where the volumetric term κ/2 (ln J)² is evaluated: "element" (each triangle's J) or
#: "quad" (the mean J of the two triangles of each quad, :func:`jaxgrow.energy.quad_energy_u`).
VOLUMETRIC = ("element", "quad")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class PairParams:
    """The self-contact barrier's parameters (:mod:`jaxgrow.self_contact`), carried as data so
    that tubes of one topology share their compiled programs whatever their geometry.

    Attributes:
        node_weight: (N,) reference boundary length per node (units of B; 0 off the boundary).
        dhat: () activation distance d̂ (units of B).
        stiffness: () barrier stiffness κ (units of μ/B³).
        skin: () reach of the candidate lists beyond d̂ (units of B).
    """

    node_weight: jax.Array
    dhat: jax.Array
    stiffness: jax.Array
    skin: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TubeParams:
    """Geometry, material and contact parameters (a pytree of arrays; vmappable).

    Attributes:
        X: (N, 2) reference node coordinates (units of B).
        geom: per-element reference geometry.
        wall_radius: () Rc/B.
        wall_weights: (n_theta,) reference outer boundary length per outer node.
        dhat: () barrier activation distance d̂ (units of B).
        wall_stiffness: () barrier stiffness κ_b (units of μ/B).
        mu, kappa: () shear modulus and bulk-like modulus (units of μ, so mu = 1 by default)
            of the reference material (the outer layer of a layered tube).
        stiffness: (E,) each element's moduli relative to (mu, kappa): element e has
            μ_e = mu·stiffness_e and κ_e = kappa·stiffness_e (ones for a single-layer tube).
        force_scale: () μ·sqrt(|Ω₀|), the scale of the relative residual.
        bulk_stiffness: (E,) or None: each element's κ relative to ``kappa`` where it differs
            from ``stiffness`` (a stiff confinement's capped κ, :mod:`jaxgrow.confinement`).
        pairs: :class:`PairParams` of a tube with self-contact, or None.
    """

    X: jax.Array
    geom: ElementGeometry
    wall_radius: jax.Array
    wall_weights: jax.Array
    dhat: jax.Array
    wall_stiffness: jax.Array
    mu: jax.Array
    kappa: jax.Array
    stiffness: jax.Array
    force_scale: jax.Array
    bulk_stiffness: jax.Array | None = None
    pairs: PairParams | None = None

    @property
    def element_mu(self):
        """(E,) shear modulus of each element."""
        return self.mu * self.stiffness

    @property
    def element_kappa(self):
        """(E,) bulk-like modulus of each element."""
        rel = self.stiffness if self.bulk_stiffness is None else self.bulk_stiffness
        return self.kappa * rel


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Growth:
    """Per-element growth ratios in the local polar frame: g_r (E,), g_theta (E,)."""

    g_r: jax.Array
    g_theta: jax.Array


@dataclasses.dataclass(frozen=True)
class TubeTopology:
    """The static part of a tube: connectivity and the sparsity pattern of its Hessian.

    Attributes:
        triangles: (E, 3) int32 node indices; outer_nodes, inner_nodes: (n_theta,) int32.
        n_elements: E.
        pattern: :class:`~jaxgrow.energy.BlockPattern` of the element and wall blocks.
        rows, cols: the pattern's coordinates as device arrays.
        growth_share: None (every element takes the load parameter g), or (E,) the share
            s_e of each element: g_e = 1 + s_e (g − 1) (:func:`uniform_growth`).
        near_identity: element energies from the displacement gradient without forming F
            (:func:`jaxgrow.energy.element_energy_u_near_identity`; for stiff, barely
            strained materials).
        quads, quad_local, quad_elements: None (the volumetric term per triangle), or for
            the volumetric term per quad (:attr:`volumetric` "quad") the (Q, 4) nodes of the
            quads over which the elastic Hessian blocks (Q, 8, 8) are taken, each quad's
            local node indices of its triangles (Q, 2, 3) and the triangles (Q, 2)
            (:func:`jaxgrow.energy.pair_triangles`).
    """

    triangles: jax.Array
    outer_nodes: jax.Array
    inner_nodes: jax.Array
    n_elements: int
    pattern: object
    rows: jax.Array
    cols: jax.Array
    growth_share: jax.Array | None = None
    near_identity: bool = False
    quads: jax.Array | None = None
    quad_local: jax.Array | None = None
    quad_elements: jax.Array | None = None

    @classmethod
    def of(cls, mesh: AnnulusMesh, growth_share=None, near_identity: bool = False,
           volumetric: str = "element") -> "TubeTopology":
        if volumetric not in VOLUMETRIC:
            raise ValueError(f"volumetric must be one of {VOLUMETRIC}; got {volumetric!r}")
        share = None if growth_share is None else jnp.asarray(growth_share, jnp.float64)
        quad = {}
        blocks = mesh.triangles
        if volumetric == "quad":
            if mesh.pattern == "crossed":
                raise ValueError("volumetric='quad' pairs two triangles per quad; the 'crossed' "
                                 "pattern has four (and does not lock: use 'element')")
            quads, local, elements = pair_triangles(mesh.triangles)
            blocks = quads
            quad = dict(quads=jnp.asarray(quads, jnp.int32),
                        quad_local=jnp.asarray(local, jnp.int32),
                        quad_elements=jnp.asarray(elements, jnp.int32))
        pattern = block_pattern([blocks, mesh.outer_nodes[:, None]], mesh.n_nodes)
        return cls(triangles=jnp.asarray(mesh.triangles, dtype=jnp.int32),
                   outer_nodes=jnp.asarray(mesh.outer_nodes, dtype=jnp.int32),
                   inner_nodes=jnp.asarray(mesh.inner_nodes, dtype=jnp.int32),
                   n_elements=int(mesh.n_elements), pattern=pattern,
                   rows=jnp.asarray(pattern.rows), cols=jnp.asarray(pattern.cols),
                   growth_share=share, near_identity=bool(near_identity), **quad)

    @property
    def volumetric(self) -> str:
        """"element" or "quad" (:data:`VOLUMETRIC`): where the volumetric term lives."""
        return "element" if self.quads is None else "quad"


def _shared(g, share):
    """g_e = 1 + s_e (g − 1), exactly g where s_e = 1 and exactly 1 where s_e = 0."""
    if share is None:
        return g
    return jnp.where(share == 1.0, g, 1.0 + share * (g - 1.0))


def uniform_growth(n_elements: int, g_r, g_theta=None, share=None) -> Growth:
    """Growth field from scalars (uniform) or (E,) arrays; isotropic when g_theta is None.
    ``share`` (E,), optional: element e grows by 1 + s_e (g − 1) instead of g (a layered
    tube whose layers grow differently; :class:`jaxgrow.layers.Layers`)."""
    g_theta = g_r if g_theta is None else g_theta
    full = lambda v: jnp.broadcast_to(jnp.asarray(v, jnp.float64), (n_elements,))  # noqa: E731
    return Growth(g_r=_shared(full(g_r), share), g_theta=_shared(full(g_theta), share))


def make_params(mesh: AnnulusMesh, triangles, gap: float, mu: float, kappa_rel: float,
                dhat_rel: float, stiffness_rel: float, stiffness=None) -> TubeParams:
    """Parameters for ``mesh`` and gap δ/h; ``triangles`` (E, 3) are the tube's connectivity;
    ``stiffness`` (E,) the elements' relative moduli (default ones).

    The wall barrier is scaled on the outer element layer (see
    :func:`jaxgrow.contact.wall_barrier_parameters`); each outer node is weighted by half the
    reference length of its two outer edges; force_scale = μ·sqrt(|Ω₀|)."""
    theory.validate_geometry(mesh.ab, gap)
    X = jnp.asarray(mesh.nodes)
    # eager on purpose: the reference geometry then has the bits of the eager predictor bound
    geom = element_geometry(X, triangles)
    R = mesh.layer_radii()
    layer_size = float(R[-1] - R[-2])
    dhat, k_b = wall_barrier_parameters(mu, layer_size, dhat_rel, stiffness_rel)
    xo = mesh.nodes[mesh.outer_nodes]
    seg = np.linalg.norm(xo - np.roll(xo, -1, axis=0), axis=1)
    weights = 0.5 * (seg + np.roll(seg, 1))
    f = lambda v: jnp.asarray(v, dtype=jnp.float64)  # noqa: E731
    return TubeParams(
        X=X, geom=geom, wall_radius=f(theory.confinement_radius(mesh.ab, gap)),
        wall_weights=f(weights), dhat=f(dhat), wall_stiffness=f(k_b), mu=f(mu),
        kappa=f(kappa_rel * mu),
        stiffness=f(np.ones(mesh.n_elements) if stiffness is None else stiffness),
        force_scale=f(mu * math.sqrt(float(np.sum(mesh.element_areas())))),
    )
