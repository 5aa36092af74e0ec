"""A grown tube in a rigid circular confinement: mesh + material + wall contact → one energy.

The unknown is the nodal displacement u (N, 2), flattened to y = u.ravel() (dof 2n + d).
The total energy (per unit depth, units μ·B²) is

    E(u) = Σ_e |T_e| det(G_e) W(F_e G_e⁻¹)  +  κ_b Σ_{i ∈ outer} w_i b(Rc − |X_i + u_i|; d̂),

minimised by :mod:`jaxgrow.solvers.newton` with the sparse autodiff Hessian.

Rigid motions. Rotation about the wall centre is an exact symmetry (frictionless circular
wall, frame-invariant material); before contact translations are too. The Hessian is then
singular. Each Newton step (i) is solved with a tiny diagonal shift ε = 1e-10·κ (it changes
the step, never the equations ∇E = 0 being solved, so the equilibrium is unbiased) and
(ii) has its component along the current rotation generator (−y_i, x_i) removed. Because E
is rotation invariant, ∇E is orthogonal to that generator, so the projection does not change
the first-order decrease either: the iterates simply stay on the un-rotated member of the
orbit of solutions.

Parameters are split as the house style asks: :class:`ConfinedTube` holds what is static
(topology, sparsity pattern, solver options); :class:`TubeParams` and :class:`Growth` are
pytrees of arrays that may be batched with ``jax.vmap`` (a geometry sweep) or differentiated.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import theory
from .contact import (clip_to_wall, inversion_max_step, polar_step, wall_barrier_parameters,
                      wall_energy, wall_max_step, wall_max_step_polar)
from .energy import (
    ElementGeometry,
    block_pattern,
    deformation_gradients,
    element_energies_u,
    element_geometry,
    element_hessians_u,
)
from .material import cauchy_stress, von_mises
from .mesh import AnnulusMesh
from .solvers.continuation import (ContinuationOptions, ContinuationProblem, continue_path,
                                   initial_point, switch_branch)
from .solvers.continuation import step as continuation_step
from .solvers.eigen import EigenResult, smallest_eigenpairs
from .solvers.psd import project_psd_blocks
from .solvers.linear import SparseMatrix, factorize, require_float64, sparse_matvec
from .solvers.linear import linear_solver as get_linear_solver
from .solvers.newton import (
    NewtonOptions,
    NewtonProblem,
    NewtonState,
    NewtonStatus,
    newton_solve,
    status_message,
)

__all__ = ["TubeParams", "Growth", "ConfinedTube", "GrowthPath", "SolveFailed"]

DEFAULT_KAPPA = 3.0e4  # κ/μ; see README "Model choices": error from compressibility ≲ 1e-3
#: Largest fraction of its gap to the wall an outer node may close in one Newton step
#: (ConfinedTube.retract_clipped).
WALL_CLOSE_FRACTION = 0.9

#: Diagonal shift of every assembled Newton Hessian, relative to κ (see the module doc: it
#: changes the step, never the equations ∇E = 0).
DIAGONAL_SHIFT = 1e-10


def rotation_generator(y, X):
    """t = (−x₂, x₁) flattened (2N,), x = X + y: the infinitesimal rotation about the origin."""
    x = X + y.reshape(-1, 2)
    return jnp.stack([-x[:, 1], x[:, 0]], axis=1).ravel()


def project_out(v, t):
    """v with its component along t removed."""
    return v - (jnp.vdot(v, t) / jnp.vdot(t, t)) * t


class SolveFailed(RuntimeError):
    """Raised when a growth path cannot continue; ``.path`` holds what was accepted so far."""

    def __init__(self, message, path=None):
        super().__init__(message)
        self.path = path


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
        mu, kappa: () shear modulus and bulk-like modulus (units of μ, so mu = 1 by default).
        force_scale: () μ·sqrt(|Ω₀|), the scale of the relative residual.
    """

    X: jax.Array
    geom: ElementGeometry
    wall_radius: jax.Array
    wall_weights: jax.Array
    dhat: jax.Array
    wall_stiffness: jax.Array
    mu: jax.Array
    kappa: jax.Array
    force_scale: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Growth:
    """Per-element growth ratios in the local polar frame: g_r (E,), g_theta (E,)."""

    g_r: jax.Array
    g_theta: jax.Array


@dataclasses.dataclass
class GrowthPath:
    """Accepted states of a growth path (NumPy), one entry per accepted step.

    ``u`` holds the (N, 2) displacement of every accepted state; the other lists are
    per-step scalars: see :meth:`ConfinedTube.observables` for their definitions.
    """

    g: list = dataclasses.field(default_factory=list)
    u: list = dataclasses.field(default_factory=list)
    inner_radius: list = dataclasses.field(default_factory=list)
    outer_radius: list = dataclasses.field(default_factory=list)
    inner_radius_theory: list = dataclasses.field(default_factory=list)
    min_J: list = dataclasses.field(default_factory=list)
    min_Je: list = dataclasses.field(default_factory=list)
    max_Je: list = dataclasses.field(default_factory=list)
    min_wall_gap: list = dataclasses.field(default_factory=list)
    newton_iterations: list = dataclasses.field(default_factory=list)
    residual: list = dataclasses.field(default_factory=list)
    backtracks: list = dataclasses.field(default_factory=list)
    projected: list = dataclasses.field(default_factory=list)
    extra: dict = dataclasses.field(default_factory=dict)
    folds: list = dataclasses.field(default_factory=list)
    critical_modes: list = dataclasses.field(default_factory=list)  # (N, 2) per fold/bifurcation
    fold_states: list = dataclasses.field(default_factory=list)  # (N, 2) displacement per fold
    last_point: object = None  # the last accepted PathPoint of an arc-length run (to resume)
    cutbacks: int = 0
    status: str = "running"
    message: str = ""
    wall_time_s: float = 0.0

    def as_dict(self) -> dict:
        d = {k: v for k, v in dataclasses.asdict(self).items()
             if k not in ("u", "extra", "critical_modes", "fold_states", "last_point")}
        d.update(self.extra)
        return d


@dataclasses.dataclass
class _StartRecord:
    """Iteration count and residual recorded for a resumed run's first point."""

    iteration: int
    residual: float


class ConfinedTube:
    """The confined growing tube on one mesh topology.

    Args:
        mesh: the reference mesh (fixes topology and the default geometry).
        gap: δ/h, initial gap between tube and wall (≥ 0).
        kappa: κ/μ of the nearly incompressible neo-Hookean model (default 3e4).
        mu: shear modulus (default 1: stresses are then in units of μ).
        dhat_rel, stiffness_rel: wall barrier scaling, see :mod:`jaxgrow.contact`.
        options: Newton options (tolerance, iteration caps).
        linear_solver: the sparse direct solver of every Newton and tangent solve: ``"klu"``
            (default; KLU through klujax) or ``"pardiso"`` (Intel MKL PARDISO's symmetric
            LDLᵀ, the optional ``pardiso`` extra; faster on large meshes, see
            ``benchmarks/README.md``). Paths agree to round-off, not bit for bit; past a crease or a
            snap, where round-off steers the path, the two can part.
    """

    def __init__(self, mesh: AnnulusMesh, gap: float = 0.0, kappa: float = DEFAULT_KAPPA,
                 mu: float = 1.0, dhat_rel: float = 1e-3, stiffness_rel: float = 0.1,
                 options: NewtonOptions = NewtonOptions(), linear_solver: str = "klu"):
        require_float64()
        self.linear_solver = linear_solver
        self._sparse_solve = get_linear_solver(linear_solver)
        theory.validate_geometry(mesh.ab, gap)
        if not (math.isfinite(kappa) and kappa > 0):
            raise ValueError(f"kappa (κ/μ) must be finite and > 0; got {kappa}")
        if not (math.isfinite(mu) and mu > 0):
            raise ValueError(f"mu must be finite and > 0; got {mu}")
        self.mesh = mesh
        self.gap = float(gap)
        self.kappa_rel = float(kappa)
        self.mu = float(mu)
        self.dhat_rel = float(dhat_rel)
        self.stiffness_rel = float(stiffness_rel)
        self.options = options
        self.triangles = jnp.asarray(mesh.triangles, dtype=jnp.int32)
        self.outer_nodes = jnp.asarray(mesh.outer_nodes, dtype=jnp.int32)
        self.inner_nodes = jnp.asarray(mesh.inner_nodes, dtype=jnp.int32)
        self.pattern = block_pattern([mesh.triangles, mesh.outer_nodes[:, None]], mesh.n_nodes)
        self._rows = jnp.asarray(self.pattern.rows)
        self._cols = jnp.asarray(self.pattern.cols)
        self.params = self.make_params(mesh)
        self.problem = self._newton_problem()
        self._solve = jax.jit(self._solve_impl)
        self._tangent = jax.jit(self._tangent_impl)
        self._lowest_jit = jax.jit(self._lowest_impl, static_argnums=4)
        self._bilateral_jit = jax.jit(self._bilateral_impl, static_argnums=(3,))
        # host-side helpers, jitted: run eagerly, each jnp operation would compile on its own
        # (tens of milliseconds apiece on a CPU, hundreds of them per new mesh size)
        self._observables_jit = jax.jit(self._observables_impl)
        self._element_fields_jit = jax.jit(self._element_fields_impl)
        self._initial_displacement_jit = jax.jit(self._initial_displacement_impl)

    # ------------------------------------------------------------------ parameters
    def make_params(self, mesh: AnnulusMesh | None = None, gap: float | None = None) -> TubeParams:
        """Parameters for ``mesh`` (same topology as this tube's mesh) and gap δ/h."""
        mesh = self.mesh if mesh is None else mesh
        gap = self.gap if gap is None else float(gap)
        if mesh.triangles.shape != self.mesh.triangles.shape or not np.array_equal(
            mesh.triangles, self.mesh.triangles
        ):
            raise ValueError("make_params needs a mesh with the same topology as the tube's mesh")
        theory.validate_geometry(mesh.ab, gap)
        X = jnp.asarray(mesh.nodes)
        geom = element_geometry(X, self.triangles)  # eager on purpose: see _predictor_max_step
        R = mesh.layer_radii()
        layer_size = float(R[-1] - R[-2])
        dhat, k_b = wall_barrier_parameters(self.mu, layer_size, self.dhat_rel, self.stiffness_rel)
        xo = mesh.nodes[mesh.outer_nodes]
        seg = np.linalg.norm(xo - np.roll(xo, -1, axis=0), axis=1)
        weights = 0.5 * (seg + np.roll(seg, 1))
        f = lambda v: jnp.asarray(v, dtype=jnp.float64)  # noqa: E731
        return TubeParams(
            X=X, geom=geom, wall_radius=f(theory.confinement_radius(mesh.ab, gap)),
            wall_weights=f(weights), dhat=f(dhat), wall_stiffness=f(k_b), mu=f(self.mu),
            kappa=f(self.kappa_rel * self.mu),
            force_scale=f(self.mu * math.sqrt(float(np.sum(mesh.element_areas())))),
        )

    def growth(self, g_r, g_theta=None) -> Growth:
        """Growth field: scalars (uniform) or (E,) arrays; isotropic when g_theta is None."""
        g_theta = g_r if g_theta is None else g_theta
        n = self.mesh.n_elements
        return Growth(g_r=jnp.broadcast_to(jnp.asarray(g_r, jnp.float64), (n,)),
                      g_theta=jnp.broadcast_to(jnp.asarray(g_theta, jnp.float64), (n,)))

    # ------------------------------------------------------------------ energy
    def energy(self, y, params: TubeParams, growth: Growth):
        """Total energy E(y) (scalar); +inf for an inverted element or a node beyond the wall."""
        u = y.reshape(-1, 2)
        x = params.X + u
        e_el = element_energies_u(u, self.triangles, params.geom, growth.g_r, growth.g_theta,
                                  params.mu, params.kappa)
        e_wall = wall_energy(x[self.outer_nodes], params.wall_weights, params.wall_radius,
                             params.dhat, params.wall_stiffness)
        return jnp.sum(e_el) + e_wall

    def hessian_blocks(self, y, params: TubeParams, growth: Growth):
        """Dense local Hessians of :meth:`energy`: elements (E, 6, 6), wall nodes (n, 2, 2)."""
        u = y.reshape(-1, 2)
        x = params.X + u
        h_el = element_hessians_u(u, self.triangles, params.geom, growth.g_r, growth.g_theta,
                                  params.mu, params.kappa)

        def node_wall(xi, wi):
            return wall_energy(xi[None], wi[None], params.wall_radius, params.dhat,
                               params.wall_stiffness)

        h_wall = jax.vmap(jax.hessian(node_wall))(x[self.outer_nodes], params.wall_weights)
        return h_el, h_wall

    def hessian(self, y, params: TubeParams, growth: Growth) -> SparseMatrix:
        """Sparse Hessian of :meth:`energy` (plus the diagonal shift ε = 1e-10 κ)."""
        h_el, h_wall = self.hessian_blocks(y, params, growth)
        vals = self.pattern.assemble([h_el, h_wall], diagonal_shift=DIAGONAL_SHIFT * params.kappa)
        return SparseMatrix(self._rows, self._cols, vals)

    def hessian_psd(self, y, params: TubeParams, growth: Growth) -> SparseMatrix:
        """:meth:`hessian` with every element and wall block projected onto the PSD cone (a
        convex model for projected Newton). Where growth does not match the current shape,
        the volumetric stress κ(J − 1) ≫ μ makes the element Hessians strongly indefinite
        (the geometric term κ(J − 1)∇²J), and the plain Newton direction is then often not a
        descent direction."""
        h_el, h_wall = project_psd_blocks(*self.hessian_blocks(y, params, growth))
        vals = self.pattern.assemble([h_el, h_wall], diagonal_shift=DIAGONAL_SHIFT * params.kappa)
        return SparseMatrix(self._rows, self._cols, vals)

    def max_step(self, y, p, params: TubeParams):
        """Largest step along p that keeps every element un-inverted and every node inside."""
        x = params.X + y.reshape(-1, 2)
        dx = p.reshape(-1, 2)
        a_wall = wall_max_step(x[self.outer_nodes], dx[self.outer_nodes], params.wall_radius)
        a_inv = inversion_max_step(x, dx, self.triangles)
        return jnp.minimum(a_wall, a_inv)

    def retract(self, y, p, alpha, params: TubeParams):
        """Newton's line-search path: y + αp, except that outer nodes move on polar paths
        about the wall centre (:func:`jaxgrow.contact.polar_step`), so that a node pressed
        onto the wall can slide along it; the tangent at α = 0 is p."""
        x = params.X + y.reshape(-1, 2)
        d = p.reshape(-1, 2)
        on = self.outer_nodes
        x_new = (x + alpha * d).at[on].set(polar_step(x[on], d[on], alpha))
        return (x_new - params.X).ravel()

    def retract_clipped(self, y, p, alpha, params: TubeParams):
        """:meth:`retract`, except that an outer node closes at most a fraction
        ``WALL_CLOSE_FRACTION`` of its gap to the wall in one step: its radius is capped at
        r + f·(Rc − r) (a projected path; the Newton line search then uses the projected
        Armijo rule, ``NewtonProblem.clipped``).

        Why. The quadratic model of the log barrier misses its singularity, so where the bulk
        pushes nodes onto the wall (e.g. the first iterates after a change of a non-uniform
        growth field, whose volumetric stresses are O(κ)) the Newton step drives them past
        it; bounding the whole step by the first node to reach the wall then gives steps of
        α ~ 1e-2 for hundreds of iterations, while clipping only those nodes lets every
        other node take its full step."""
        x = params.X + y.reshape(-1, 2)
        d = p.reshape(-1, 2)
        on = self.outer_nodes
        xo = polar_step(x[on], d[on], alpha)
        xo = x[on] + clip_to_wall(x[on], xo - x[on], params.wall_radius, WALL_CLOSE_FRACTION)
        x_new = (x + alpha * d).at[on].set(xo)
        return (x_new - params.X).ravel()

    def newton_max_step_clipped(self, y, p, params: TubeParams):
        """Step bound along :meth:`retract_clipped`'s path: the inversion bound only (the
        path never reaches the wall)."""
        x = params.X + y.reshape(-1, 2)
        return inversion_max_step(x, p.reshape(-1, 2), self.triangles)

    def newton_max_step(self, y, p, params: TubeParams):
        """Step bound along :meth:`retract`'s path: exact for the wall; the inversion bound
        is that of the straight step (the energy is +inf for an inverted element, so a
        trial point past it is rejected by the line search anyway)."""
        x = params.X + y.reshape(-1, 2)
        dx = p.reshape(-1, 2)
        a_wall = wall_max_step_polar(x[self.outer_nodes], dx[self.outer_nodes], params.wall_radius)
        return jnp.minimum(a_wall, inversion_max_step(x, dx, self.triangles))

    def _project_rotation(self, y, p, params: TubeParams):
        return project_out(p, rotation_generator(y, params.X))

    def _newton_problem(self) -> NewtonProblem:
        return NewtonProblem(
            value=lambda y, a: self.energy(y, *a),
            value_and_grad=lambda y, a: jax.value_and_grad(self.energy)(y, *a),
            hessian=lambda y, a: self.hessian(y, *a),
            linear_solve=self._sparse_solve,
            residual_scale=lambda a: a[0].force_scale,
            max_step=lambda y, p, a: self.newton_max_step_clipped(y, p, a[0]),
            retract=lambda y, p, alpha, a: self.retract_clipped(y, p, alpha, a[0]),
            clipped=True,
            project=lambda y, p, a: self._project_rotation(y, p, a[0]),
        )

    def _solve_impl(self, y0, params, growth) -> NewtonState:
        return newton_solve(self.problem, y0, (params, growth), self.options)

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
        """Start point at g = 1: u = 0, shrunk uniformly if needed so that every outer node
        lies at least d̂/2 inside the wall (the barrier is infinite on the wall itself)."""
        params = self.params if params is None else params
        return self._initial_displacement_jit(params)

    def _initial_displacement_impl(self, params):
        r_out = jnp.max(jnp.linalg.norm(params.X[self.outer_nodes], axis=1))
        target = params.wall_radius - 0.5 * params.dhat
        s = jnp.minimum(1.0, target / r_out)
        return ((s - 1.0) * params.X).ravel()

    # ------------------------------------------------------------------ post-processing
    def observables(self, y, params: TubeParams | None = None, growth: Growth | None = None):
        """Scalars of a state (floats):

        inner_radius / outer_radius: mean |x| of the inner / outer surface nodes (units of B);
        min_J: smallest det F (total, must stay > 0); min_Je / max_Je: extreme elastic volume
        ratios det Fe (≈ 1 for a nearly incompressible solid); min_wall_gap: smallest
        Rc − |x_i| over the outer nodes (> 0 always).
        """
        params = self.params if params is None else params
        growth = self.growth(1.0) if growth is None else growth
        out = self._observables_jit(jnp.asarray(y, jnp.float64), params, growth)
        return {k: float(v) for k, v in out.items()}

    def _observables_impl(self, y, params, growth):
        x = params.X + y.reshape(-1, 2)
        F = deformation_gradients(x, self.triangles, params.geom)
        J = F[:, 0, 0] * F[:, 1, 1] - F[:, 0, 1] * F[:, 1, 0]
        Je = J / (growth.g_r * growth.g_theta)
        r_in = jnp.linalg.norm(x[self.inner_nodes], axis=1)
        r_out = jnp.linalg.norm(x[self.outer_nodes], axis=1)
        return {
            "inner_radius": jnp.mean(r_in),
            "outer_radius": jnp.mean(r_out),
            "min_J": jnp.min(J),
            "min_Je": jnp.min(Je),
            "max_Je": jnp.max(Je),
            "min_wall_gap": jnp.min(params.wall_radius - r_out),
        }

    def element_fields(self, y, params: TubeParams | None = None, growth: Growth | None = None):
        """Per-element fields (NumPy, (E,)): J, Je, sigma_rr, sigma_tt, sigma_rt, sigma_zz,
        von_mises (units of μ; polar components in the frame of the current centroid), and
        r (current centroid radius)."""
        params = self.params if params is None else params
        growth = self.growth(1.0) if growth is None else growth
        out = self._element_fields_jit(jnp.asarray(y, jnp.float64), params, growth)
        return {k: np.asarray(v) for k, v in out.items()}

    def _element_fields_impl(self, y, params, growth):
        x = params.X + y.reshape(-1, 2)
        F = deformation_gradients(x, self.triangles, params.geom)
        sig, szz = cauchy_stress(F, growth.g_r, growth.g_theta, params.geom.e_r, params.mu,
                                 params.kappa)
        xc = x[self.triangles].mean(axis=1)
        r = jnp.linalg.norm(xc, axis=1)
        er = xc / r[:, None]
        et = jnp.stack([-er[:, 1], er[:, 0]], 1)
        srr = jnp.einsum("ei,eij,ej->e", er, sig, er)
        stt = jnp.einsum("ei,eij,ej->e", et, sig, et)
        srt = jnp.einsum("ei,eij,ej->e", er, sig, et)
        J = F[:, 0, 0] * F[:, 1, 1] - F[:, 0, 1] * F[:, 1, 0]
        out = dict(J=J, Je=J / (growth.g_r * growth.g_theta), sigma_rr=srr, sigma_tt=stt,
                   sigma_rt=srt, sigma_zz=szz, von_mises=von_mises(sig, szz), r=r)
        return out

    def ring_averages(self, y, params: TubeParams | None = None, growth: Growth | None = None):
        """Area-weighted averages of the element fields over each radial element layer.

        Returns a dict of (n_r,) arrays, including ``r`` (mean current centroid radius).
        Averaging over a layer also removes the pressure mode that alternates inside a quad.
        """
        params = self.params if params is None else params
        fields = self.element_fields(y, params, growth)
        w = np.asarray(params.geom.area)
        layer = self.mesh.element_layer
        n = self.mesh.n_r
        tot = np.bincount(layer, weights=w, minlength=n)
        return {k: np.bincount(layer, weights=w * v, minlength=n) / tot for k, v in fields.items()}

    # ------------------------------------------------------------------ growth path
    def grow(self, g_max: float, dg: float = 0.01, g_start: float = 1.0,
             params: TubeParams | None = None, min_dg: float = 1e-5,
             progress: Callable[[str], None] | None = None, raise_on_failure: bool = False,
             keep_states: bool = True, g_stops=(), y_start=None,
             stop: Callable[["GrowthPath"], str | None] | None = None) -> GrowthPath:
        """Increase uniform isotropic g from g_start to g_max in steps dg (cut back on failure).

        Each step starts from the tangent predictor y + Δg·dy/dg (see :meth:`tangent`),
        pulled back inside the feasible set if needed, and is solved by Newton; where the
        tangent is not finite (singular Hessian) the secant of the last two states is used. A failed step is
        retried with half the increment (``cutbacks`` counts these); once the increment
        would fall below ``min_dg`` the path stops with ``status`` "failed" and a message.
        The increment grows back (×2, up to dg) after each success.

        ``progress`` receives one line per accepted step (the CLI passes a stderr printer).
        ``g_stops``: growth ratios the path must land on exactly (e.g. snapshots).
        ``y_start``: the first Newton solve (at g_start) starts from this (2N,) state instead
        of the stress-free one (e.g. a state computed elsewhere at g_start).
        ``stop(path)``: called after each accepted step; a returned string ends the path
        with ``status`` "stopped" and that string as the message.
        """
        params = self.params if params is None else params
        if not (math.isfinite(g_max) and g_max > g_start):
            raise ValueError(f"g_max must be finite and > g_start={g_start}; got {g_max}")
        if not (math.isfinite(dg) and dg > 0):
            raise ValueError(f"dg must be finite and > 0; got {dg}")
        t0 = time.perf_counter()
        path = GrowthPath()

        def record(g, state, extra):
            self._record_state(path, g, state.y, params, extra, progress, keep_states,
                               iterations=int(state.iteration), residual=float(state.residual),
                               backtracks=int(state.n_backtracks),
                               projected=int(state.n_projected))

        def fail(msg):
            path.status, path.message = "failed", msg
            path.wall_time_s = time.perf_counter() - t0
            if raise_on_failure:
                raise SolveFailed(msg, path)
            return path

        y0 = self.initial_displacement(params) if y_start is None else jnp.asarray(
            y_start, jnp.float64)
        state, extra = self._step_solve(y0, params, g_start)
        if int(state.status) != NewtonStatus.CONVERGED:
            return fail(f"initial solve at g={g_start}: {status_message(state.status)}")
        record(g_start, state, extra)
        g, step = g_start, dg
        y_prev, g_prev = None, None
        y_cur = state.y
        while g < g_max - 1e-12:
            stops = [s for s in g_stops if g + 1e-12 < s < g_max]
            g_try = min([g + step, g_max, *stops])
            y_pred = self._predict(y_cur, g, g_try, params, extra, y_prev, g_prev)
            state, extra_new = self._step_solve(y_pred, params, g_try)
            if int(state.status) == NewtonStatus.CONVERGED:
                extra = extra_new
                y_prev, g_prev, y_cur, g = y_cur, g, state.y, g_try
                record(g, state, extra_new)
                step = min(dg, 2.0 * step)
                reason = None if stop is None else stop(path)
                if reason:
                    path.status, path.message = "stopped", str(reason)
                    path.wall_time_s = time.perf_counter() - t0
                    return path
                continue
            path.cutbacks += 1
            step *= 0.5
            if step < min_dg:
                return fail(f"step to g={g_try:.6f} failed and the increment fell below "
                            f"min_dg={min_dg}: {status_message(state.status)}")
        path.status, path.message = "converged", "reached g_max"
        path.wall_time_s = time.perf_counter() - t0
        return path

    def _record_state(self, path, g, y, params, extra, progress, keep_states, *, iterations,
                      residual, backtracks=0, projected=0, suffix=""):
        """Append the accepted state y at growth g (observables, closed form, hooks) to path."""
        y = np.asarray(y)
        obs = self.observables(y, params, self.growth(g))
        path.g.append(float(g))
        if keep_states or not path.u:
            path.u.append(y.reshape(-1, 2))
        else:
            path.u[-1] = y.reshape(-1, 2)
        for k, v in obs.items():
            getattr(path, k).append(v)
        ab, rc = self.mesh.ab, float(params.wall_radius)
        gap_now = (rc - 1.0) / (1.0 - ab)
        path.inner_radius_theory.append(float(theory.inner_radius(g, ab, gap_now)))
        path.newton_iterations.append(int(iterations))
        path.residual.append(float(residual))
        path.backtracks.append(int(backtracks))
        path.projected.append(int(projected))
        for k, v in self._step_record(y, params, g, extra).items():
            path.extra.setdefault(k, []).append(v)
        if progress is not None:
            progress(
                f"g={g:.5f}  newton={int(iterations):2d}  residual={float(residual):.1e}"
                f"  a/B={obs['inner_radius']:.6f} (closed form {path.inner_radius_theory[-1]:.6f})"
                + suffix + self._progress_suffix(path)
            )

    # ------------------------------------------------------------------ arc-length path
    def continuation_problem(self) -> ContinuationProblem:
        """R(y, g) = ∇E(y; g) for uniform isotropic g, as a generic continuation problem;
        args = (params,). The Jacobian is the exact Hessian (no PSD projection: unstable
        branches are followed too)."""
        return ContinuationProblem(
            residual=lambda y, g, a: jax.grad(self.energy)(y, a[0], self.growth(g)),
            jacobian=lambda y, g, a: self.hessian(y, a[0], self.growth(g)),
            residual_lam=lambda y, g, a: self.growth_rate_of_gradient(y, a[0], g),
            linear_solve=self._sparse_solve,
            residual_scale=lambda a: a[0].force_scale,
            max_step=lambda y, p, a: self.max_step(y, p, a[0]),
            project=lambda y, p, a: self._project_rotation(y, p, a[0]),
        )

    def _continuation_args(self, y, params):
        return (params,)

    def _refresh_continuation_args(self, y, args):
        return args

    def _continuation_extra(self, args):
        return None

    def default_y_weight(self) -> float:
        """w = 1/√N (N nodes): w·|Δy| is the RMS nodal displacement (units of B), so the
        arc length ds² = w²|Δy|² + Δg² weighs shape change and growth alike."""
        return 1.0 / math.sqrt(self.mesh.n_nodes)

    def follow(self, g_max: float, ds: float = 0.01, ds_min: float = 1e-6, ds_max: float = 0.05,
               g_start: float = 1.0, y_start=None, params: TubeParams | None = None,
               direction: float = 1.0, g_min: float | None = None, max_steps: int = 5000,
               y_weight: float | None = None, options: ContinuationOptions | None = None,
               stop: Callable | None = None, progress: Callable[[str], None] | None = None,
               keep_states: bool = True, locate_folds: bool = True,
               stability: int = 0, branch: tuple | None = None,
               start=None) -> GrowthPath:
        """Pseudo-arc-length continuation of the equilibrium path in (u, g) (uniform g).

        Unlike :meth:`grow`, g may decrease along the path: a snap-through or snap-back is
        followed along its unstable part instead of jumped over, and each fold of g (a limit
        point, t_g = 0) is located by bisection and listed in ``path.folds``. The start is the
        Newton equilibrium at g_start (from ``y_start`` or the stress-free state). The run
        stops when g ≥ g_max, g ≤ g_min (default: below g_start − 0.5), ``stop(point)``
        returns a reason, or after max_steps. Per point ``path.extra`` holds ``arclength``,
        ``tangent_g`` (dg/ds) and ``step_jump`` (metric distance from the previous point; a
        step is rejected when it exceeds 3 ds, see
        :func:`jaxgrow.solvers.continuation.continue_path`). Algorithm and metric:
        :mod:`jaxgrow.solvers.continuation`.

        ``stability`` = k > 0: at every accepted point the k eigenvalues of smallest |λ| of
        the Hessian (:meth:`lowest_modes`) go to ``extra["lowest_eigenvalues"]`` and the
        number of negative ones to ``extra["n_negative"]``. Where that number changes over a
        step with no fold, a bifurcation is listed in ``path.folds`` (kind "bifurcation", g
        located by bisection of the step, ``mode``: the circumferential wavenumber of the
        crossing eigenvector, :meth:`mode_number`); a change whose bisected eigenvalue is not
        ≈ 0 (|λ| > 10⁻³ × the largest of the k at the step's start: a negative eigenvalue left
        or entered the k computed) is only counted in ``extra["ignored_count_changes"]``. The
        k values are those of smallest |λ|, not all negative ones, so ``n_negative`` is the
        inertia only while it is small. The eigenvector of every fold and bifurcation is in
        ``path.critical_modes``.

        ``branch = (y_b, g_b, mode, eps)`` starts instead on the branch bifurcating from the
        state y_b at g_b along ``mode`` (e.g. a bifurcation's entries of ``path.fold_states``
        and ``path.critical_modes``), at metric distance eps from it (the sign picks the half
        of a pitchfork); see :func:`jaxgrow.solvers.continuation.switch_branch`.

        ``start``: resume from a :class:`~jaxgrow.solvers.continuation.PathPoint` (e.g.
        ``path.last_point`` of an earlier run, or one read back with
        :func:`~jaxgrow.solvers.continuation.load_point`); the arc length restarts at 0.
        """
        params = self.params if params is None else params
        if not (math.isfinite(g_max) and g_max > 0):
            raise ValueError(f"g_max must be finite and > 0; got {g_max}")
        g_min = g_start - 0.5 if g_min is None else g_min
        w = self.default_y_weight() if y_weight is None else float(y_weight)
        opts = (ContinuationOptions(rtol=self.options.rtol, y_weight=w) if options is None
                else options._replace(y_weight=w))
        t0 = time.perf_counter()
        path = GrowthPath()
        problem = self.continuation_problem()
        step_fn = jax.jit(lambda pt, h, a, st: continuation_step(problem, pt, h, a, opts, st))
        if start is not None:
            start = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float64), start)
            args = self._continuation_args(start.y, params)
            state = _StartRecord(iteration=0, residual=float("nan"))
        elif branch is None:
            y0 = self.initial_displacement(params) if y_start is None else jnp.asarray(y_start)
            state, _ = self._step_solve(jnp.asarray(y0, jnp.float64), params, g_start)
            if int(state.status) != NewtonStatus.CONVERGED:
                path.status = "failed"
                path.message = f"initial solve at g={g_start}: {status_message(state.status)}"
                return path
            args = self._continuation_args(state.y, params)
            start = initial_point(problem, state.y, g_start, args, direction, opts)
        else:
            y_b, g_b, mode, eps = branch
            y_b = jnp.asarray(np.asarray(y_b).ravel(), jnp.float64)
            args = self._continuation_args(y_b, params)
            start, state = switch_branch(problem, y_b, g_b, jnp.asarray(np.asarray(mode).ravel()),
                                         float(eps), args, opts, step_fn=step_fn)
            if int(state.status) != NewtonStatus.CONVERGED:
                path.status = "failed"
                path.message = "branch switch: the corrector did not converge"
                return path
            g_min = min(g_min, float(g_b) - 0.5)

        def on_accept(pt, a, cp):
            first = len(cp.lam) == 1
            g, tg = float(pt.lam), float(pt.tlam)
            self._record_state(path, g, pt.y, params, self._continuation_extra(a), progress,
                               keep_states, iterations=int(state.iteration) if first
                               else cp.iterations[-1],
                               residual=float(state.residual) if first else cp.residual[-1],
                               suffix=f"  s={cp.s[-1]:.4f}  dg/ds={tg:+.3f}")
            path.extra.setdefault("arclength", []).append(cp.s[-1])
            path.extra.setdefault("tangent_g", []).append(tg)
            path.extra.setdefault("step_jump", []).append(cp.jump[-1])
            if stability > 0:
                r = self.lowest_modes(pt.y, g, params, stability, args=a)
                lam = np.asarray(r.values)
                n_neg = int(np.sum(lam < 0))
                path.extra.setdefault("lowest_eigenvalues", []).append(lam.tolist())
                path.extra.setdefault("n_negative", []).append(n_neg)
                # a fold found in this step is listed before its first point past it (this one):
                # its critical mode is this point's eigenvector of smallest |λ|
                for f in cp.folds[len(fold_modes):]:
                    j = int(np.argmin(np.abs(lam)))
                    vec = np.asarray(r.vectors)[:, j]
                    fold_modes.append((self.mode_number(vec, params), vec.reshape(-1, 2)))
                last = prev.get("pt")
                if (last is not None and n_neg != prev["n_neg"]
                        and np.sign(float(last.tlam)) == np.sign(tg)):
                    found = self._bisect_bifurcation(
                        step_fn, last, cp.ds[-1], a, prev["n_neg"], n_neg, cp.s[-1] - cp.ds[-1],
                        params, stability)
                    # a genuine crossing has |λ| ≈ 0 at the bisected point; a change in the count
                    # of negatives among the k smallest-|λ| can also mean that a negative one
                    # left (or entered) that set: such changes are counted, not listed
                    if abs(found[0]["eigenvalue"]) <= 1e-3 * prev["scale"]:
                        bifurcations.append(found)
                    else:
                        path.extra["ignored_count_changes"] = (
                            path.extra.get("ignored_count_changes", 0) + 1)
                prev.update(pt=pt, n_neg=n_neg, scale=float(np.max(np.abs(lam))))

        fold_modes, bifurcations, prev = [], [], {}

        def stop_rule(pt):
            g = float(pt.lam)
            if g >= g_max - 1e-12:
                return f"reached g_max={g_max}"
            if g <= g_min:
                return f"g fell below g_min={g_min}"
            return stop(pt) if stop is not None else None

        def fold_progress(line):
            if progress is not None and not line.startswith("s="):
                progress(line)

        cpath = continue_path(problem, start, args, ds=ds, ds_min=ds_min, ds_max=ds_max,
                              max_steps=max_steps, stop=stop_rule, options=opts, step_fn=step_fn,
                              refresh_args=self._refresh_continuation_args, on_accept=on_accept,
                              locate_folds=locate_folds, keep_states=False,
                              progress=fold_progress)
        path.folds = [{"g": f.lam, "arclength": f.s, "kind": f.kind} for f in cpath.folds]
        path.fold_states = [np.asarray(f.y).reshape(-1, 2) for f in cpath.folds]
        if stability > 0:
            for f, (mode, vec) in zip(path.folds, fold_modes):
                f["mode"] = mode
                path.critical_modes.append(vec)
            for rec, y_b, vec in bifurcations:
                path.folds.append(rec)
                path.fold_states.append(y_b)
                path.critical_modes.append(vec)
            order = np.argsort([f["arclength"] for f in path.folds], kind="stable")
            path.folds = [path.folds[i] for i in order]
            path.fold_states = [path.fold_states[i] for i in order]
            path.critical_modes = [path.critical_modes[i] for i in order]
        path.cutbacks = cpath.rejected
        path.last_point = cpath.last
        path.status = ("failed" if cpath.status == "failed" else
                       "stopped" if cpath.message.startswith("max_steps") else "converged")
        path.message = cpath.message
        path.wall_time_s = time.perf_counter() - t0
        return path

    # ------------------------------------------------------------------ stability
    def _stability_operators(self, y, params, g, args):
        """(H, n_total): the Hessian the stability analysis uses and its size (real dofs
        first, then any decoupled padding unknowns)."""
        return self.hessian(y, params, self.growth(g)), y.shape[0]

    def _eigen(self, H, n_total, y, params, k, oversample=4, max_iterations=60):
        """Smallest-|λ| eigenpairs of H (one factorisation reused by every iteration), the
        diagonal shift removed and the rigid rotation deflated."""
        n = y.shape[0]
        solve_f, free = factorize(H, n_total)
        pad = lambda X: jnp.concatenate([X, jnp.zeros((n_total - n,) + X.shape[1:])])  # noqa: E731
        rot = rotation_generator(y, params.X)
        null = (rot / jnp.linalg.norm(rot))[:, None]
        res = smallest_eigenpairs(lambda X: sparse_matvec(H, pad(X))[:n],
                                  lambda X: solve_f(pad(X))[:n], n, k=k, null=null,
                                  oversample=oversample, max_iterations=max_iterations)
        status = free(res)  # releases the factors after every solve that produced res
        # make the outputs depend on the release so that it is never pruned or reordered
        res = jax.tree_util.tree_map(lambda a: a + 0 * status.astype(a.dtype).sum(), res)
        return res._replace(values=res.values - DIAGONAL_SHIFT * params.kappa)

    def _lowest_impl(self, y, params, g, args, k):
        H, n_total = self._stability_operators(y, params, g, args)
        return self._eigen(H, n_total, y, params, k)

    def lowest_modes(self, y, g: float, params: TubeParams | None = None, k: int = 4,
                     args=None) -> EigenResult:
        """The k eigenpairs of smallest |λ| of the Hessian at state y, growth g (units of μ:
        energy μB² per unit depth over squared displacement B²).

        The exact Hessian (no PSD projection) with its diagonal shift ε = 1e-10 κ removed
        from the eigenvalues, and the rigid rotation (an exact zero mode) projected out; block
        inverse iteration with Rayleigh–Ritz, see :mod:`jaxgrow.solvers.eigen`. A negative
        value means the state is unstable along that eigenvector."""
        params = self.params if params is None else params
        y = jnp.asarray(y, jnp.float64)
        args = self._continuation_args(y, params) if args is None else args
        return self._lowest_jit(y, params, jnp.asarray(g, jnp.float64), args, int(k))

    def mode_number(self, vector, params: TubeParams | None = None) -> int:
        """Dominant circumferential wavenumber n of a mode: the largest |FFT| coefficient
        (n ≥ 1) of the radial component of ``vector`` at the inner-surface nodes, ordered by
        reference angle."""
        params = self.params if params is None else params
        X = np.asarray(params.X)[np.asarray(self.mesh.inner_nodes)]
        v = np.asarray(vector).reshape(-1, 2)[np.asarray(self.mesh.inner_nodes)]
        theta = np.arctan2(X[:, 1], X[:, 0])
        order = np.argsort(theta)
        radial = np.sum(v * X, axis=1)[order] / np.linalg.norm(X, axis=1)[order]
        spec = np.abs(np.fft.rfft(radial))
        return int(np.argmax(spec[1:]) + 1)

    def bilateral_hessian(self, y, params: TubeParams, growth: Growth,
                          stiffness_rel: float = 1e8) -> SparseMatrix:
        """Hessian with the outer surface held on the wall bilaterally (frictionless): the
        wall blocks gain a radial penalty k·n nᵀ (n = x/|x| at each outer node, k =
        ``stiffness_rel``·μ), so an outer node can slide along the wall but not leave it.
        The barrier's own blocks stay: at a wall-supported state they carry the contact
        pressure's curvature term (tangential stiffness p/|x|) that a bilateral wall has too."""
        h_el, h_wall = self.hessian_blocks(y, params, growth)
        x = (params.X + y.reshape(-1, 2))[self.outer_nodes]
        nrm = x / jnp.linalg.norm(x, axis=1, keepdims=True)
        h_wall = h_wall + stiffness_rel * params.mu * nrm[:, :, None] * nrm[:, None, :]
        vals = self.pattern.assemble([h_el, h_wall], diagonal_shift=DIAGONAL_SHIFT * params.kappa)
        return SparseMatrix(self._rows, self._cols, vals)

    def _bilateral_impl(self, y, params, g, k, stiffness_rel):
        H = self.bilateral_hessian(y, params, self.growth(g), stiffness_rel)
        return self._eigen(H, y.shape[0], y, params, k, oversample=12, max_iterations=300)

    def bilateral_lowest_modes(self, y, g: float, params: TubeParams | None = None, k: int = 4,
                               stiffness_rel: float = 1e8) -> EigenResult:
        """:meth:`lowest_modes` of :meth:`bilateral_hessian` (linear wrinkling analysis).

        Near a wrinkling onset many modes (pairs cos/sin, neighbouring n) have nearly equal
        eigenvalues, so the block carries 12 extra columns and up to 300 iterations."""
        params = self.params if params is None else params
        return self._bilateral_jit(jnp.asarray(y, jnp.float64), params,
                                   jnp.asarray(g, jnp.float64), int(k),
                                   jnp.asarray(stiffness_rel, jnp.float64))

    def _bisect_bifurcation(self, step_fn, pt, h, args, n0, n1, s0, params, k, halvings=14):
        """Bisect the step (pt, length h) for the first change of the number of negative
        eigenvalues from n0. Returns (record, state (N, 2), eigenvector (N, 2)) at the first
        point found past the change (within h·2⁻ʰᵃˡᵛⁱⁿᵍˢ of it in arc length)."""
        lo, hi = 0.0, h
        best = None
        for _ in range(halvings):
            mid = 0.5 * (lo + hi)
            new, st = step_fn(pt, mid, args, None)
            if int(st.status) != NewtonStatus.CONVERGED:
                break
            r = self.lowest_modes(new.y, float(new.lam), params, k, args=args)
            lam = np.asarray(r.values)
            if int(np.sum(lam < 0)) == n0:
                lo = mid
            else:
                hi = mid
                j = int(np.argmin(np.abs(lam)))
                best = (new, np.asarray(r.vectors)[:, j], float(lam[j]))
        if best is None:  # nothing converged past the change: the step's end point
            new, _ = step_fn(pt, h, args, None)
            r = self.lowest_modes(new.y, float(new.lam), params, k, args=args)
            lam = np.asarray(r.values)
            j = int(np.argmin(np.abs(lam)))
            best = (new, np.asarray(r.vectors)[:, j], float(lam[j]))
        new, vec, lam_b = best
        rec = {"g": float(new.lam), "arclength": float(s0 + hi), "kind": "bifurcation",
               "mode": self.mode_number(vec, params), "negative_before": int(n0),
               "negative_after": int(n1), "eigenvalue": lam_b,
               "arclength_bracket": float(hi - lo)}
        return rec, np.asarray(new.y).reshape(-1, 2), vec.reshape(-1, 2)

    def growth_rate_of_gradient(self, y, params, g):
        """∂²E/∂y∂g (n_dofs,): how the internal force changes with uniform isotropic g."""
        return jax.jvp(lambda gg: jax.grad(self.energy)(y, params, self.growth(gg)),
                       (jnp.asarray(g, jnp.float64),), (jnp.ones((), jnp.float64),))[1]

    def _tangent_impl(self, y, params, g):
        dgrad = self.growth_rate_of_gradient(y, params, g)
        t = self._sparse_solve(self.hessian(y, params, self.growth(g)), -dgrad)
        return self._project_rotation(y, t, params)

    def tangent(self, y, g: float, params: TubeParams | None = None):
        """dy/dg of the equilibrium path at a converged state y(g): solves H·t = −∂²E/∂y∂g
        (one sparse solve with the Hessian of the state), rigid rotation projected out."""
        params = self.params if params is None else params
        return self._tangent(jnp.asarray(y, jnp.float64), params, jnp.asarray(g, jnp.float64))

    def _predict(self, y_cur, g, g_try, params, extra, y_prev, g_prev):
        dy = np.asarray(self._step_tangent(y_cur, params, g, extra)) * (g_try - g)
        if not np.all(np.isfinite(dy)):
            if y_prev is None:
                return y_cur
            dy = (y_cur - y_prev) * ((g_try - g) / (g - g_prev))
        dy = self._clip_predictor_at_wall(np.asarray(y_cur), dy, params)
        a = float(self._predictor_max_step(y_cur, jnp.asarray(dy), params))
        return y_cur + min(1.0, 0.9 * a) * jnp.asarray(dy)

    def _clip_predictor_at_wall(self, y, dy, params):
        """Pull predicted outer nodes back radially so that none closes more than half of its
        gap to the wall (NumPy). A tangent taken where contact is not yet engaged (g = 1, or
        after a gap closes) pushes outer nodes through the wall; scaling the whole predictor
        down instead would undo the relaxation of the interior, and Newton then spends
        hundreds of wall-capped iterations restoring it."""
        on = np.asarray(self.mesh.outer_nodes)
        x = (np.asarray(params.X) + y.reshape(-1, 2))[on]
        dy = dy.reshape(-1, 2).copy()
        dy[on] = np.asarray(clip_to_wall(jnp.asarray(x), jnp.asarray(dy[on]), params.wall_radius))
        return dy.ravel()

    # hooks for subclasses (self-contact): one load step's solve, the predictor's step bound,
    # extra per-step records and progress text
    def _step_solve(self, y0, params, g):
        return self._solve(y0, params, self.growth(g)), None

    def _predictor_max_step(self, y, dy, params):
        # eager, like the mesh geometry and the wall clip: jitted, XLA's fused arithmetic
        # differs in the last bits, and past a bifurcation the path follows those bits
        return self.max_step(y, dy, params)

    def _step_tangent(self, y, params, g, extra):
        return self.tangent(y, g, params)

    def _step_record(self, y, params, g, extra) -> dict:
        return {}

    def _progress_suffix(self, path) -> str:
        return ""
