"""A grown tube in a rigid circular confinement: mesh + material + wall contact → one energy.

:class:`ConfinedTube` is a facade: it holds the static part of one mesh topology (connectivity,
sparsity pattern, solver options, compiled programs) and wires the pure physics of
:mod:`jaxgrow.tube` to the generic solvers and to the path drivers of :mod:`jaxgrow.drivers`.
The unknown is the nodal displacement u (N, 2), flattened to y = u.ravel() (dof 2n + d); the
energy (units μB² per unit depth) is that of :mod:`jaxgrow.tube.energy`. Each Newton step is
solved with the Hessian's tiny diagonal shift ε = 1e-10·κ and has its rigid-rotation component
removed (:mod:`jaxgrow.tube.feasibility`); neither changes the equations ∇E = 0.

:class:`TubeParams` and :class:`Growth` are pytrees of arrays that may be batched with
``jax.vmap`` (a geometry sweep) or differentiated; no path state is kept on the tube.
"""

from __future__ import annotations

import math
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import theory
from .drivers import follow as _follow
from .drivers import grow as _grow
from .drivers.path import GrowthPath, PathStatus, SolveFailed
from .drivers.predictor import clip_outer_step
from .drivers.strategy import WallSteps
from .layers import Layers
from .mesh import AnnulusMesh
from .solvers.continuation import ContinuationOptions, ContinuationProblem
from .solvers.eigen import EigenResult
from .solvers.backends import default_linear_solver
from .solvers.backends import linear_solver as get_linear_solver
from .solvers.linear import LinearResult, require_float64
from .solvers.newton import NewtonOptions, NewtonProblem, NewtonState, newton_solve
from .tube import energy as te
from .tube import feasibility as tf
from .tube import observables as tobs
from .tube.modes import lowest_eigenpairs
from .tube.physics import TubePhysics
from .tube.params import DEFAULT_KAPPA, DIAGONAL_SHIFT, Growth, TubeParams, make_params

__all__ = ["TubeParams", "Growth", "ConfinedTube", "GrowthPath", "PathStatus", "SolveFailed",
           "DEFAULT_KAPPA", "DIAGONAL_SHIFT"]


class ConfinedTube(TubePhysics):
    """The confined growing tube on one mesh topology.

    Args:
        mesh: the reference mesh (fixes topology and the default geometry).
        gap: δ/h, initial gap between tube and wall (≥ 0).
        kappa: κ/μ of the nearly incompressible neo-Hookean model (default 3e4).
        mu: shear modulus (default 1: stresses are then in units of μ).
        dhat_rel, stiffness_rel: wall barrier scaling, see :mod:`jaxgrow.contact`.
        options: Newton options (tolerance, iteration caps).
        linear_solver: the sparse direct solver (a name of :data:`jaxgrow.solvers.linear.
            LINEAR_SOLVERS` or a ``LinearSolver``; None: PARDISO on x86-64, else KLU, and
            ``linear_solver_reason`` says why); backends agree to round-off, not bit for bit.
        layers: a layered tube (:class:`jaxgrow.layers.Layers`, ``mesh`` fitted to it) or None.
        volumetric: where κ/2 (ln J)² lives (:data:`jaxgrow.tube.params.VOLUMETRIC`).
    """

    def __init__(self, mesh: AnnulusMesh, gap: float = 0.0, kappa: float = DEFAULT_KAPPA,
                 mu: float = 1.0, dhat_rel: float = 1e-3, stiffness_rel: float = 0.1,
                 options: NewtonOptions = NewtonOptions(), linear_solver=None,
                 layers: Layers | None = None, volumetric: str = "element"):
        require_float64()
        if linear_solver is None:
            linear_solver, self.linear_solver_reason = default_linear_solver()
        else:
            self.linear_solver_reason = "chosen by the caller"
        self.solver = get_linear_solver(linear_solver)
        self.linear_solver = self.solver.name
        self._sparse_solve = self.solver.solve
        theory.validate_geometry(mesh.ab, gap)
        if not (math.isfinite(kappa) and kappa > 0):
            raise ValueError(f"kappa (κ/μ) must be finite and > 0; got {kappa}")
        if not (math.isfinite(mu) and mu > 0):
            raise ValueError(f"mu must be finite and > 0; got {mu}")
        self.gap, self.kappa_rel, self.mu = float(gap), float(kappa), float(mu)
        self.dhat_rel, self.stiffness_rel = float(dhat_rel), float(stiffness_rel)
        self.options = options
        self.layers = layers
        self._stiffness, share = (None, None) if layers is None else layers.tube_arrays(mesh)
        super().__init__(mesh, growth_share=share, volumetric=volumetric)
        self.params = self.make_params(mesh)
        self.problem = self._newton_problem()
        self._solve = jax.jit(lambda y0, p, gr: newton_solve(self.problem, y0, (p, gr),
                                                             self.options))
        self._tangent = jax.jit(self.path_tangent)
        self._lowest_jit = jax.jit(self._lowest_impl, static_argnums=4)
        self._inertia_jit = jax.jit(self._inertia_impl)
        self._bilateral_jit = jax.jit(self._bilateral_impl, static_argnums=(3,))
        # host-side helpers, jitted: run eagerly, each jnp operation would compile on its own
        self._observables_jit = jax.jit(lambda y, p, gr: tobs.observables(self.topo, y, p, gr))
        self._element_fields_jit = jax.jit(
            lambda y, p, gr: tobs.element_fields(self.topo, y, p, gr))
        self._initial_displacement_jit = jax.jit(
            lambda p: tf.initial_displacement(self.topo, p))

    # ------------------------------------------------------------------ parameters
    def make_params(self, mesh: AnnulusMesh | None = None, gap: float | None = None) -> TubeParams:
        """Parameters for ``mesh`` (same topology as this tube's mesh) and gap δ/h."""
        mesh = self.mesh if mesh is None else mesh
        gap = self.gap if gap is None else float(gap)
        if mesh.triangles.shape != self.mesh.triangles.shape or not np.array_equal(
            mesh.triangles, self.mesh.triangles
        ):
            raise ValueError("make_params needs a mesh with the same topology as the tube's mesh")
        return make_params(mesh, self.triangles, gap, self.mu, self.kappa_rel, self.dhat_rel,
                           self.stiffness_rel, self._stiffness)

    def clip_step(self, y, dy, params: TubeParams | None = None):
        """dy (2N,) with its outer nodes pulled back so that none closes more than half its
        gap to the wall (:func:`jaxgrow.drivers.predictor.clip_outer_step`)."""
        params = self.params if params is None else params
        return clip_outer_step(self.outer_nodes, jnp.asarray(y), jnp.asarray(dy), params.X,
                               params.wall_radius)

    def _newton_problem(self) -> NewtonProblem:
        topo = self.topo
        return NewtonProblem(
            value=lambda y, a: te.tube_energy(topo, y, *a),
            value_and_grad=lambda y, a: jax.value_and_grad(self.energy)(y, *a),
            hessian=lambda y, a: te.tube_hessian(topo, y, *a),
            linear_solve=self._sparse_solve,
            residual_scale=lambda a: a[0].force_scale,
            max_step=lambda y, p, a: tf.newton_max_step_clipped(topo, y, p, a[0]),
            retract=lambda y, p, alpha, a: tf.retract_clipped(topo, y, p, alpha, a[0]),
            clipped=True,
            project=lambda y, p, a: tf.project_rigid(y, p, a[0], self.free_body),
        )

    # ------------------------------------------------------------------ solves
    def solve(self, y0, params: TubeParams | None = None, growth: Growth | None = None,
              g: float | None = None) -> NewtonState:
        """Newton solve from y0 (jit-compiled; vmappable via ``jax.vmap(tube.solve_fn)``)."""
        params = self.params if params is None else params
        if growth is None:
            if g is None:
                raise ValueError("solve needs growth= or g=")
            growth = self.growth(g)
        return self._solve(jnp.asarray(y0, jnp.float64), params, growth)

    @property
    def solve_fn(self) -> Callable:
        """The pure, jitted solve (y0, params, growth) -> NewtonState, for jax.vmap/jit."""
        return self._solve

    def initial_displacement(self, params: TubeParams | None = None):
        """Start point at g = 1 (:func:`jaxgrow.tube.feasibility.initial_displacement`)."""
        params = self.params if params is None else params
        return self._initial_displacement_jit(params)

    def path_tangent(self, y, params, g):
        """dy/dg at a converged state (traceable: for use inside jit/vmap): solves
        H·t = −∂²E/∂y∂g, rigid rotation projected out."""
        dgrad = self.growth_rate_of_gradient(y, params, g)
        t = self._sparse_solve(self.hessian(y, params, self.growth(g)), -dgrad)
        return tf.project_rigid(y, t, params, self.free_body)

    def tangent(self, y, g: float, params: TubeParams | None = None):
        """dy/dg of the equilibrium path at a converged state y(g) (jitted
        :meth:`path_tangent`)."""
        params = self.params if params is None else params
        return self._tangent(jnp.asarray(y, jnp.float64), params, jnp.asarray(g, jnp.float64))

    def steps(self, **kwargs) -> WallSteps:
        """The load-step strategy of this tube (:class:`jaxgrow.drivers.strategy.WallSteps`)."""
        return WallSteps(self)

    def predict(self, y_cur, g, g_try, y_prev=None, g_prev=None, params=None, extra=None):
        """The growth path's predictor at g_try from the state y_cur at g
        (:func:`jaxgrow.drivers.grow.predict_step`)."""
        params = self.params if params is None else params
        return _grow.predict_step(self, self.steps(), y_cur, g, g_try, params, extra, y_prev,
                                  g_prev)

    # ------------------------------------------------------------------ post-processing
    def observables(self, y, params: TubeParams | None = None, growth: Growth | None = None):
        """Scalars of a state (floats): see :func:`jaxgrow.tube.observables.observables`."""
        params = self.params if params is None else params
        growth = self.growth(1.0) if growth is None else growth
        out = self._observables_jit(jnp.asarray(y, jnp.float64), params, growth)
        return {k: float(v) for k, v in out.items()}

    def element_fields(self, y, params: TubeParams | None = None, growth: Growth | None = None):
        """Per-element fields (NumPy, (E,)): see :func:`jaxgrow.tube.observables.element_fields`."""
        params = self.params if params is None else params
        growth = self.growth(1.0) if growth is None else growth
        out = self._element_fields_jit(jnp.asarray(y, jnp.float64), params, growth)
        return {k: np.asarray(v) for k, v in out.items()}

    def ring_averages(self, y, params: TubeParams | None = None, growth: Growth | None = None):
        """Area-weighted averages of the element fields over each radial element layer
        ((n_r,) arrays, including ``r``, the mean current centroid radius)."""
        params = self.params if params is None else params
        fields = self.element_fields(y, params, growth)
        return tobs.ring_averages(self.mesh, params.geom.area, fields)

    # ------------------------------------------------------------------ paths
    def grow(self, g_max: float, dg: float = 0.01, g_start: float = 1.0,
             params: TubeParams | None = None, min_dg: float = 1e-5,
             progress: Callable[[str], None] | None = None, raise_on_failure: bool = False,
             keep_states: bool = True, g_stops=(), y_start=None,
             stop: Callable[["GrowthPath"], str | None] | None = None, **steps_kwargs) -> GrowthPath:
        """Increase uniform isotropic g from g_start to g_max in steps dg (cut back on
        failure); :func:`jaxgrow.drivers.grow.grow` with this tube's load-step strategy
        (``raise_on_failure`` is its ``throw``; further keywords go to :meth:`steps`)."""
        return _grow.grow(self, self.steps(**steps_kwargs), g_max, dg=dg, g_start=g_start,
                          params=params, min_dg=min_dg, progress=progress,
                          throw=raise_on_failure, keep_states=keep_states, g_stops=g_stops,
                          y_start=y_start, stop=stop)

    def continuation_problem(self, on_branch: bool = False) -> ContinuationProblem:
        """R(y, g) = ∇E(y; g) for uniform isotropic g, as a generic continuation problem;
        args = (params,). The Jacobian is the exact Hessian (no PSD projection: unstable
        branches are followed too). ``on_branch``: the solver's ``near_bifurcation`` backend."""
        return ContinuationProblem(
            residual=lambda y, g, a: jax.grad(self.energy)(y, a[0], self.growth(g)),
            jacobian=lambda y, g, a: self.hessian(y, a[0], self.growth(g)),
            residual_lam=lambda y, g, a: self.growth_rate_of_gradient(y, a[0], g),
            linear_solve=self.solver.near_bifurcation().solve if on_branch else self._sparse_solve,
            residual_scale=lambda a: a[0].force_scale,
            max_step=lambda y, p, a: self.max_step(y, p, a[0]),
            project=lambda y, p, a: tf.project_rigid(y, p, a[0], self.free_body),
        )

    def follow(self, g_max: float, ds: float = 0.01, ds_min: float = 1e-6, ds_max: float = 0.05,
               g_start: float = 1.0, y_start=None, params: TubeParams | None = None,
               direction: float = 1.0, g_min: float | None = None, max_steps: int = 5000,
               y_weight: float | None = None, options: ContinuationOptions | None = None,
               stop: Callable | None = None, progress: Callable[[str], None] | None = None,
               keep_states: bool = True, locate_folds: bool = True,
               stability: int = 0, branch: tuple | None = None, start=None,
               throw: bool = False) -> GrowthPath:
        """Pseudo-arc-length continuation of the equilibrium path in (u, g) (uniform g):
        :func:`jaxgrow.drivers.follow.follow` with this tube's load-step strategy."""
        return _follow.follow(self, self.steps(), g_max, ds=ds, ds_min=ds_min, ds_max=ds_max,
                              g_start=g_start, y_start=y_start, params=params,
                              direction=direction, g_min=g_min, max_steps=max_steps,
                              y_weight=y_weight, options=options, stop=stop, progress=progress,
                              keep_states=keep_states, locate_folds=locate_folds,
                              stability=stability, branch=branch, start=start, throw=throw)

    # ------------------------------------------------------------------ stability
    def _lowest_impl(self, y, params, g, args, k):
        H, n_total = self.steps().stability_operators(y, params, g, args)
        return lowest_eigenpairs(H, n_total, y, params, k, solver=self.solver)

    def _inertia_impl(self, y, params, g, args):
        H, n_total = self.steps().stability_operators(y, params, g, args)
        return self.solver.inertia(H, n_total)

    def hessian_inertia(self, y, g: float, params: TubeParams | None = None, args=None) -> int:
        """Number of negative eigenvalues of the exact Hessian at state y, growth g, from one
        factorization (no eigen-solve); −1 when the linear solver's factorization does not
        reveal it (``self.solver.provides_inertia``). Raises RuntimeError when the
        factorization fails. The diagonal shift ε = 1e-10 κ is kept, so the rigid rotation
        of a tube off the wall (an exact zero mode) counts as positive."""
        params = self.params if params is None else params
        y = jnp.asarray(y, jnp.float64)
        args = self.steps().continuation_args(y, params) if args is None else args
        n_neg, result = self._inertia_jit(y, params, jnp.asarray(g, jnp.float64), args)
        if int(result) != LinearResult.SUCCESSFUL:
            raise RuntimeError(f"Hessian inertia at g={float(g):.6g}: "
                               f"{LinearResult(int(result)).message}")
        return int(n_neg)

    def lowest_modes(self, y, g: float, params: TubeParams | None = None, k: int = 4,
                     args=None) -> EigenResult:
        """The k eigenpairs of smallest |λ| of the exact Hessian at state y, growth g (units
        of μ), diagonal shift removed and the rigid rotation deflated
        (:func:`jaxgrow.tube.modes.lowest_eigenpairs`). A negative value means the state is
        unstable along that eigenvector."""
        params = self.params if params is None else params
        y = jnp.asarray(y, jnp.float64)
        args = self.steps().continuation_args(y, params) if args is None else args
        return self._lowest_jit(y, params, jnp.asarray(g, jnp.float64), args, int(k))

    def _bilateral_impl(self, y, params, g, k, stiffness_rel):
        H = self.bilateral_hessian(y, params, self.growth(g), stiffness_rel)
        return lowest_eigenpairs(H, y.shape[0], y, params, k, oversample=12, max_iterations=300,
                                 solver=self.solver)

    def bilateral_lowest_modes(self, y, g: float, params: TubeParams | None = None, k: int = 4,
                               stiffness_rel: float = 1e8) -> EigenResult:
        """:meth:`lowest_modes` of :meth:`bilateral_hessian` (linear wrinkling analysis).

        Near a wrinkling onset many modes (pairs cos/sin, neighbouring n) have nearly equal
        eigenvalues, so the block carries 12 extra columns and up to 300 iterations."""
        params = self.params if params is None else params
        return self._bilateral_jit(jnp.asarray(y, jnp.float64), params,
                                   jnp.asarray(g, jnp.float64), int(k),
                                   jnp.asarray(stiffness_rel, jnp.float64))
