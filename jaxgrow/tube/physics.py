"""The pure physics of :mod:`jaxgrow.tube` bound to one mesh topology.

:class:`TubePhysics` holds the static part of a tube (mesh, connectivity, sparsity pattern) and
exposes the energy, its Hessians, the step bounds and retractions of one topology as methods;
it solves nothing (:class:`jaxgrow.model.ConfinedTube` adds the solvers and path drivers).
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from ..energy import nodal_areas
from ..mesh import AnnulusMesh
from ..resources import check_memory
from ..solvers.linear import SparseMatrix
from . import energy as te
from . import feasibility as tf
from . import observables as tobs
from .params import Growth, TubeParams, TubeTopology, uniform_growth

__all__ = ["TubePhysics"]


class TubePhysics:
    """Energy, Hessians and step bounds on one mesh topology (y (2N,) flat displacements,
    units of B; energies μB² per unit depth)."""

    #: True for a body that no wall holds (its outer surface traction free): rigid
    #: translations are then zero modes as well as the rotation, and steps and tangents lose
    #: them (:func:`jaxgrow.tube.feasibility.project_rigid`).
    free_body: bool = False
    #: element energies through the displacement gradient (``TubeTopology.near_identity``)
    near_identity: bool = False

    def turning_bodies(self) -> tuple | None:
        """Node-index arrays of bodies that turn freely against one another about the centre
        (each is turned on its own when two states are compared,
        :func:`jaxgrow.onset.branch_distance`); None: the mesh is one body."""
        return None

    def __init__(self, mesh: AnnulusMesh, growth_share=None, volumetric: str = "element"):
        check_memory(mesh.n_dofs, what="mesh")  # ValueError before anything is compiled
        self.mesh = mesh
        self.topo = TubeTopology.of(mesh, growth_share, self.near_identity, volumetric)
        self.volumetric = self.topo.volumetric
        self.triangles, self.pattern = self.topo.triangles, self.topo.pattern
        self.outer_nodes, self.inner_nodes = self.topo.outer_nodes, self.topo.inner_nodes

    def growth(self, g_r, g_theta=None) -> Growth:
        """Growth field: scalars or (E,) arrays of the load parameter; isotropic when g_theta is
        None; each element takes its share of it (a layered tube, ``topo.growth_share``)."""
        return uniform_growth(self.mesh.n_elements, g_r, g_theta, share=self.topo.growth_share)

    def energy(self, y, params: TubeParams, growth: Growth):
        """Total energy E(y) (scalar); +inf for an inverted element or a node beyond the wall."""
        return te.tube_energy(self.topo, y, params, growth)

    def hessian_blocks(self, y, params: TubeParams, growth: Growth):
        """Dense local Hessians of :meth:`energy`: elements (E, 6, 6), wall nodes (n, 2, 2)."""
        return te.hessian_blocks(self.topo, y, params, growth)

    def hessian(self, y, params: TubeParams, growth: Growth) -> SparseMatrix:
        """Sparse Hessian of :meth:`energy` (plus the diagonal shift ε = 1e-10 κ)."""
        return te.tube_hessian(self.topo, y, params, growth)

    def hessian_psd(self, y, params: TubeParams, growth: Growth) -> SparseMatrix:
        """:meth:`hessian` with every block projected onto the PSD cone
        (:func:`jaxgrow.tube.energy.tube_hessian_psd`)."""
        return te.tube_hessian_psd(self.topo, y, params, growth)

    def bilateral_hessian(self, y, params: TubeParams, growth: Growth,
                          stiffness_rel: float = 1e8) -> SparseMatrix:
        """Hessian with the outer surface held on the wall bilaterally
        (:func:`jaxgrow.tube.energy.bilateral_hessian`)."""
        return te.bilateral_hessian(self.topo, y, params, growth, stiffness_rel)

    def growth_rate_of_gradient(self, y, params, g):
        """∂²E/∂y∂g (n_dofs,): how the internal force changes with uniform isotropic g."""
        return te.growth_rate_of_gradient(self.topo, y, params, g)

    def max_step(self, y, p, params: TubeParams):
        """Largest step along p that keeps every element un-inverted and every node inside."""
        return tf.max_step(self.topo, y, p, params)

    def retract(self, y, p, alpha, params: TubeParams):
        """Newton's line-search path (:func:`jaxgrow.tube.feasibility.retract`)."""
        return tf.retract(self.topo, y, p, alpha, params)

    def retract_clipped(self, y, p, alpha, params: TubeParams):
        """The wall-clipped line-search path (:func:`jaxgrow.tube.feasibility.retract_clipped`)."""
        return tf.retract_clipped(self.topo, y, p, alpha, params)

    def newton_max_step(self, y, p, params: TubeParams):
        """Step bound along :meth:`retract`'s path."""
        return tf.newton_max_step(self.topo, y, p, params)

    def newton_max_step_clipped(self, y, p, params: TubeParams):
        """Step bound along :meth:`retract_clipped`'s path (the inversion bound only)."""
        return tf.newton_max_step_clipped(self.topo, y, p, params)

    def lumped_mass(self, params: TubeParams):
        """(2N,) lumped reference nodal areas Σ_{e ∋ i} |T_e|/3 of each unknown (units B²)."""
        return jnp.repeat(nodal_areas(params.geom.area, self.triangles, self.mesh.n_nodes), 2)

    def mode_number(self, vector, params: TubeParams | None = None) -> int:
        """Dominant circumferential wavenumber n of a mode at the inner surface."""
        X = self.mesh.nodes if params is None else params.X
        return tobs.mode_number(self.mesh, X, vector)

    def default_y_weight(self) -> float:
        """w = 1/√N (N nodes): w·|Δy| is the RMS nodal displacement (units of B), so the arc
        length ds² = w²|Δy|² + Δg² weighs shape change and growth alike."""
        return 1.0 / math.sqrt(self.mesh.n_nodes)
