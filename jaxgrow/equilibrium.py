"""Differentiable equilibrium: the Newton solve wrapped with the implicit function theorem.

The equilibrium y*(p) of a :class:`~jaxgrow.model.ConfinedTube` solves r(y*, p) = ∇_y E(y*, p) = 0
for parameters p = (TubeParams, Growth). Differentiating that identity gives the tangent

    H dy = −∂_p r · dp,        H = ∇²_y E(y*, p)   (the converged sparse Hessian),

so derivatives never pass through the Newton iterations: :func:`make_equilibrium` returns a
``jax.custom_jvp`` function whose tangent rule is one sparse solve with H (the tube's linear
solver), written as
``lax.custom_linear_solve(..., symmetric=True)`` (the same mechanism as ``lax.custom_root``).
JAX transposes that linear rule for reverse mode, so a gradient (``jax.grad``/``jax.vjp``) costs
one *adjoint* solve H λ = ∂L/∂y (Hᵀ = H) plus one VJP of ∇_y E with respect to p; forward mode
(``jax.jvp``/``jax.jacfwd``, used for Gauss–Newton Jacobians with few parameters) costs one solve
per direction. Both work under ``jax.jit`` and ``jax.vmap``. (The factorization from the last
Newton iteration is not exposed by ``NewtonState``, so the adjoint solve refactorises H once.)

Rotation gauge. Rotation about the origin is an exact symmetry of E (frictionless circular
wall, growth attached to the material), so H has the near-null vector t = (−x₂, x₁) (x = X + y*;
the assembled H carries only a 1e-10·κ shift). The tangent solve projects t out of the right-hand
side and of the solution: dy = P H⁻¹ P b with P = I − t tᵀ/tᵀt. The returned state is then made
unique by :func:`gauge_fix`: the rigid rotation Q(φ) that maximises Σ_i w_i X_i·Q x_i
(w_i = lumped reference nodal areas; equivalently Σ_i w_i X_i × Q x_i = 0, the Tisserand frame)
is applied. Because ``gauge_fix`` is itself rotation invariant its derivative removes whatever
rotation component a tangent has, so the derivative of the gauge-fixed map is exact whatever
rotation the Newton path picked. For an axisymmetric state φ = 0.

Differentiable geometry. :func:`tube_params` rebuilds the :class:`~jaxgrow.model.TubeParams` of
the tube's mesh topology from (A/B, δ/h, κ/μ) with ``jnp``: ring radii R_j = A + (1 − A) s_j with
s_j = (j/n_r)^grading (affine in A/B), the crossed-pattern centre nodes at the diagonal crossing,
element geometry, wall radius Rc = 1 + (δ/h)(1 − A/B), and barrier d̂, κ_b from the outer layer.

Failure. A failed Newton solve is flagged, never hidden: the equilibrium returns its status and
:func:`check_converged` raises :class:`~jaxgrow.model.SolveFailed` outside ``jit``.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .contact import wall_barrier_parameters
from .energy import element_geometry, nodal_areas
from .mesh import angular_positions
from .model import DIAGONAL_SHIFT, ConfinedTube, Growth, SolveFailed, TubeParams
from .tube.feasibility import project_out as _project_out
from .tube.feasibility import rotation_generator
from .solvers.linear import sparse_matvec
from .solvers.newton import NewtonStatus, status_message

__all__ = ["EquilibriumResult", "make_equilibrium", "gauge_fix", "nodal_weights", "tube_params",
           "reference_nodes", "rotation_generator", "check_converged"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class EquilibriumResult:
    """y: (2N,) gauge-fixed equilibrium displacement (units of B, dof 2n + d);
    status: () int32 :class:`~jaxgrow.solvers.newton.NewtonStatus` (0 = converged);
    iterations: () int32 Newton iterations."""

    y: jax.Array
    status: jax.Array
    iterations: jax.Array


def nodal_weights(X, triangles):
    """(N,) lumped reference nodal areas w_i = Σ_{e ∋ i} |T_e|/3 (units of B²)."""
    return nodal_areas(element_geometry(X, triangles).area, triangles, X.shape[0])


def gauge_fix(y, X, weights):
    """Rotate the deformed state x = X + y rigidly about the origin into the Tisserand frame.

    φ = atan2(−C, D), C = Σ w_i X_i × x_i, D = Σ w_i X_i·x_i, maximises Σ w_i X_i·Q(φ)x_i.
    Returns Q(φ)x − X flattened (2N,). Invariant under rotations of the input state.
    """
    x = X + y.reshape(-1, 2)
    C = jnp.sum(weights * (X[:, 0] * x[:, 1] - X[:, 1] * x[:, 0]))
    D = jnp.sum(weights * (X[:, 0] * x[:, 0] + X[:, 1] * x[:, 1]))
    phi = jnp.arctan2(-C, D)
    c, s = jnp.cos(phi), jnp.sin(phi)
    xr = jnp.stack([c * x[:, 0] - s * x[:, 1], s * x[:, 0] + c * x[:, 1]], axis=1)
    return (xr - X).ravel()


def reference_nodes(tube: ConfinedTube, ab):
    """(N, 2) reference nodes of ``tube.mesh``'s topology at inner radius A/B = ``ab`` (jnp,
    differentiable in ab). Matches :func:`jaxgrow.mesh.annulus_mesh` (no imperfection)."""
    return _reference_nodes_of(tube.mesh, ab)


def _reference_nodes_of(mesh, ab):
    if mesh.is_banded:
        raise ValueError("reference_nodes rebuilds annulus_mesh geometry; a banded mesh "
                         "(banded_annulus_mesh) is not supported here")
    if mesh.interface_rings:
        raise ValueError("reference_nodes rebuilds a single-layer annulus_mesh; a layered mesh "
                         "(interfaces=...) is not supported here")
    n_t, n_r = mesh.n_theta, mesh.n_r
    s = jnp.asarray((np.arange(n_r + 1) / n_r) ** mesh.grading)
    R = ab + (1.0 - ab) * s
    th = angular_positions(n_t, mesh.clustering)
    ring = jnp.stack([jnp.outer(R, np.cos(th)).ravel(), jnp.outer(R, np.sin(th)).ravel()], axis=1)
    if mesh.pattern != "crossed":
        return ring
    j, i = np.meshgrid(np.arange(n_r), np.arange(n_t), indexing="ij")
    j, i = j.ravel(), i.ravel()
    ip = (i + 1) % n_t
    p00, p10 = ring[j * n_t + i], ring[j * n_t + ip]
    p11, p01 = ring[(j + 1) * n_t + ip], ring[(j + 1) * n_t + i]
    d1, d2, rhs = p11 - p00, p01 - p10, p10 - p00
    det = -d1[:, 0] * d2[:, 1] + d1[:, 1] * d2[:, 0]
    s_cross = (-rhs[:, 0] * d2[:, 1] + rhs[:, 1] * d2[:, 0]) / det
    return jnp.concatenate([ring, p00 + s_cross[:, None] * d1])


def tube_params(tube: ConfinedTube, ab=None, gap=None, kappa=None) -> TubeParams:
    """Differentiable :class:`TubeParams` for A/B = ab, δ/h = gap, κ/μ = kappa (jnp scalars;
    defaults: the tube's). Equal to ``tube.make_params()`` at the defaults (to round-off).

    A layered mesh (``interfaces=``) or one with an imperfection keeps its own reference nodes:
    its parameters are then differentiable in δ/h and κ/μ but not in A/B (``ValueError`` for
    a given ``ab``)."""
    fixed = not _rebuildable(tube.mesh)
    if fixed and ab is not None:
        raise ValueError("tube_params: a layered or imperfect mesh keeps its own reference "
                         "nodes, so its parameters are not differentiable in A/B: leave ab out")
    ab = tube.mesh.ab if ab is None else ab
    gap = tube.gap if gap is None else gap
    kappa = tube.kappa_rel if kappa is None else kappa
    ab, gap, kappa = (jnp.asarray(v, jnp.float64) for v in (ab, gap, kappa))
    mu = tube.mu
    if fixed:  # a layered or imperfect mesh: its own nodes (not differentiable in A/B)
        X = jnp.asarray(tube.mesh.nodes)
        R = tube.mesh.layer_radii()
        layer = float(R[-1] - R[-2])
    else:
        X = reference_nodes(tube, ab)
        s = (np.arange(tube.mesh.n_r + 1) / tube.mesh.n_r) ** tube.mesh.grading
        layer = (1.0 - ab) * float(s[-1] - s[-2])
    geom = element_geometry(X, tube.triangles)
    dhat, k_b = wall_barrier_parameters(mu, layer, tube.dhat_rel, tube.stiffness_rel)
    xo = X[tube.outer_nodes]
    seg = jnp.linalg.norm(xo - jnp.roll(xo, -1, axis=0), axis=1)
    f = lambda v: jnp.asarray(v, jnp.float64)  # noqa: E731
    return TubeParams(
        X=X, geom=geom, wall_radius=1.0 + gap * (1.0 - ab), wall_weights=0.5 * (seg + jnp.roll(seg, 1)),
        dhat=f(dhat), wall_stiffness=f(k_b), mu=f(mu), kappa=kappa * mu,
        stiffness=tube.params.stiffness, force_scale=mu * jnp.sqrt(jnp.sum(geom.area)),
    )


def _rebuildable(mesh) -> bool:
    """True when :func:`reference_nodes` rebuilds ``mesh``'s nodes (a single-layer
    annulus_mesh without imperfection)."""
    if mesh.is_banded or mesh.interface_rings:
        return False
    with jax.ensure_compile_time_eval():  # concrete inputs: evaluated even under jit
        rebuilt = np.asarray(_reference_nodes_of(mesh, mesh.ab))
    return bool(np.allclose(rebuilt, mesh.nodes, rtol=0.0, atol=1e-12))


PIN_STIFFNESS = 1.0  # k/μ of the rotation pin (any k > 0 gives the same equilibrium)
#: Scaled residual above which the equilibrium solve takes projected-Newton steps (per-element
#: PSD Hessians), below which exact Newton. A growth field that does not match the start shape
#: (every non-uniform field from an axisymmetric start) leaves elements with volumetric stress
#: κ(J − 1) ≫ μ whose Hessians are strongly indefinite; measured on 64×8, A/B 0.6, g 1.1, a
#: Fourier field with amplitudes 0.02 from the uniform state: 589 → 24 iterations (single modes
#: 3000 (failed) / 1108 / 418 → 11 / 9 / 14); exact-only gradient-fallback runs went to
#: thousands. Projected Newton alone converges linearly (rate ≈ 0.9 below 1e-3), hence the switch.
EQUILIBRIUM_PSD_RTOL = 1e-2


#: Diagonal shift (relative to κ) of the Hessian in the tangent (IFT) solve. The Newton steps'
#: 1e-10 κ biases the tangent by ~ε/λ_soft: measured on 48×6, fourier:2 at amplitudes ~0.01,
#: a contour-misfit gradient 4e-5 off its central FD. With the rotation pinned, H is
#: non-singular while the tube touches the wall, but a tube that has come off it (an
#: optimiser's trial step) also has its two translations free, and a direct solver refuses the
#: exact H;
#: 1e-14 κ keeps that solve defined and the bias at ~1e-9.
TANGENT_SHIFT = 1e-14


def pinned_problem(tube: ConfinedTube, node: int | None = None, k: float = PIN_STIFFNESS):
    """NewtonProblem for E_pin(y) = E(y) + ½ k μ (e_θ·u_j)², j = ``node`` (default: outer node 0).

    Why. Rotation is an exact symmetry, and away from an equilibrium the rotation generator t is
    *not* a null vector of ∇²E (differentiating E(Q y) = E(y) twice gives ∇²E t = −J∇E, J the
    90° rotation of each nodal vector), so the shifted-and-projected Newton step of
    :class:`~jaxgrow.model.ConfinedTube` is only safe when J∇E ∥ t, i.e. for axisymmetric
    states; for a g(θ) field it stalls. The pin removes the symmetry with a sparse 2×2 block and
    leaves the equilibrium unbiased: at a stationary point of E_pin, t·∇E = 0 (invariance) forces
    k (e_θ·u_j)(t_j·e_θ) = 0, so e_θ·u_j = 0 and ∇E = 0 exactly (the member of the rotation
    orbit whose node j has no tangential displacement). Its Hessian is non-singular, so the
    tangent solve needs no projection.
    """
    from .solvers.newton import NewtonProblem

    j = int(tube.mesh.outer_nodes[0] if node is None else node)
    X0 = np.asarray(tube.mesh.nodes[j])
    e = np.array([-X0[1], X0[0]]) / np.linalg.norm(X0)
    rows, cols = np.asarray(tube.pattern.rows), np.asarray(tube.pattern.cols)
    key = rows.astype(np.int64) * tube.pattern.n_dofs + cols
    pos = np.array([[np.searchsorted(key, (2 * j + a) * tube.pattern.n_dofs + 2 * j + b)
                     for b in range(2)] for a in range(2)])
    assert np.all(key[pos] == [[(2 * j + a) * tube.pattern.n_dofs + 2 * j + b for b in range(2)]
                               for a in range(2)])
    e_j = jnp.asarray(e)
    block = jnp.asarray(np.outer(e, e))
    pos = jnp.asarray(pos.ravel())

    def energy(y, params, growth):
        uj = y.reshape(-1, 2)[j]
        return tube.energy(y, params, growth) + 0.5 * k * params.mu * jnp.dot(e_j, uj) ** 2

    def pinned(H, params):  # add the pin's 2×2 block (PSD, so the PSD model stays PSD)
        return type(H)(H.rows, H.cols, H.values.at[pos].add(k * params.mu * block.ravel()))

    def hessian(y, params, growth):
        return pinned(tube.hessian(y, params, growth), params)

    def hessian_psd(y, params, growth):
        return pinned(tube.hessian_psd(y, params, growth), params)

    problem = NewtonProblem(
        value=lambda y, a: energy(y, *a),
        value_and_grad=lambda y, a: jax.value_and_grad(energy)(y, *a),
        hessian=lambda y, a: hessian(y, *a),
        hessian_psd=lambda y, a: hessian_psd(y, *a),
        linear_solve=tube.solver.solve,
        residual_scale=lambda a: a[0].force_scale,
        # the tube's projected line search: outer nodes slide on polar paths along the wall
        # (a straight step cuts the wall's chord and pins a node pressed onto it) and close at
        # most a fraction of their gap to it per step (see ConfinedTube.retract_clipped)
        max_step=lambda y, p, a: tube.newton_max_step_clipped(y, p, a[0]),
        retract=lambda y, p, alpha, a: tube.retract_clipped(y, p, alpha, a[0]),
        clipped=True,
        project=None,
    )
    return problem, energy, hessian


def make_equilibrium(tube: ConfinedTube, gauge: bool = True) -> Callable:
    """The differentiable equilibrium map of ``tube``.

    Returns ``equilibrium(params, growth, y0) -> EquilibriumResult``: Newton on the
    rotation-pinned energy (:func:`pinned_problem`; same equilibria as E) from y0 (2N,)
    (``tube.initial_displacement(params)`` or a nearby converged state), then
    :func:`gauge_fix` (unless ``gauge=False``). Differentiable in ``params`` and ``growth``
    (forward and reverse mode, see the module doc), not in y0; jit- and vmap-able.
    """
    from .solvers.newton import newton_solve

    problem, energy, hessian = pinned_problem(tube)
    diag = jnp.asarray(tube.pattern.diag)
    # projected Newton far from equilibrium (see EQUILIBRIUM_PSD_RTOL)
    options = tube.options._replace(psd_rtol=min(tube.options.psd_rtol, EQUILIBRIUM_PSD_RTOL))
    f0 = jax.dtypes.float0

    @jax.custom_jvp
    def raw(params: TubeParams, growth: Growth, y0):
        state = newton_solve(problem, y0, (params, growth), options)
        return state.y, state.status, state.iteration

    @raw.defjvp
    def raw_jvp(primals, tangents):
        params, growth, y0 = primals
        dparams, dgrowth, _ = tangents
        y, status, it = raw(params, growth, y0)
        gradE = lambda p, g: jax.grad(energy)(y, p, g)  # noqa: E731
        _, db = jax.jvp(gradE, (params, growth), (dparams, dgrowth))
        # the Newton steps' diagonal shift 1e-10 κ replaced by TANGENT_SHIFT κ (see there)
        H = hessian(y, params, growth)
        H = type(H)(H.rows, H.cols,
                    H.values.at[diag].add((TANGENT_SHIFT - DIAGONAL_SHIFT) * params.kappa))
        t = rotation_generator(y, params.X)

        def psolve(_matvec, b):  # P H⁻¹ P b (P removes the rotation generator, see module doc)
            return _project_out(tube.solver.solve(H, _project_out(b, t)), t)

        dy = jax.lax.custom_linear_solve(lambda v: sparse_matvec(H, v), -db, solve=psolve,
                                         symmetric=True)
        return (y, status, it), (dy, np.zeros(status.shape, dtype=f0),
                                 np.zeros(it.shape, dtype=f0))

    def equilibrium(params: TubeParams, growth: Growth, y0) -> EquilibriumResult:
        y, status, it = raw(params, growth, jnp.asarray(y0, jnp.float64))
        if gauge:
            y = gauge_fix(y, params.X, nodal_weights(params.X, tube.triangles))
        return EquilibriumResult(y=y, status=status, iterations=it)

    return equilibrium


def check_converged(result: EquilibriumResult, what: str = "equilibrium solve") -> None:
    """Raise :class:`SolveFailed` (outside jit) unless every status in ``result`` is converged."""
    st = np.atleast_1d(np.asarray(result.status))
    bad = st != NewtonStatus.CONVERGED
    if bad.any():
        first = int(st[bad][0])
        raise SolveFailed(f"{what}: {int(bad.sum())} of {st.size} solve(s) failed: "
                          f"{status_message(first)}")


