"""Growth estimation from observed shapes: losses, optax fitting, Gauss–Newton uncertainty.

Forward model. θ (n_params,) → Growth (:mod:`jaxgrow.growth_fields`, log-parametrised so growth
is positive for every θ) → equilibrium y*(θ) (:func:`jaxgrow.equilibrium.make_equilibrium`,
gradients by the implicit function theorem) → deformed inner contour c_i = X_i + y*_i
(i over the inner-surface nodes, counter-clockwise).

Observations (:class:`Observation`, lengths in units of B) and their whitened residuals r̃:

- ``contour`` (M, 2) points on the deformed inner surface, no correspondence, any order:
  r_m = signed distance from p_m to the model curve (> 0 on the wall side), the polygon of the
  trigonometric interpolant of c sampled ``contour_refine`` (default 4) times more finely:
  (p − a)·n on the closest segment [a, b] (outward unit normal n), or ±|p − vertex| when the
  closest point is a vertex; r̃_m = r_m / σ (σ = ``noise``, per-coordinate std of the points).
- ``lumen_area`` (B²): shoelace area of that model curve; r̃ = (area − obs)/σ_area.
- ``inner_radius`` (B): mean |c_i|; r̃ = (a − obs)/σ_radius.
- ``thickness`` (angles Θ_t (T,), values h_t (T,)): |x| of the outer minus the inner surface at
  lab angle Θ_t (periodic linear interpolation in the current polar angle); r̃ = (h − obs)/σ_h.

Loss L(θ) = ½ Σ r̃² / n_r  +  ½ λ |θ − θ_prior|² (optional regularisation λ = ``reg``).
Optimisers: optax L-BFGS (zoom line search; default) or Adam. A failed equilibrium solve makes
L = +inf (the line search backs off); an accepted failed state raises ``SolveFailed``.

Uncertainty and identifiability (:mod:`jaxgrow.identifiability`): the Gauss–Newton matrix
F = J̃ᵀJ̃ (+ λI) at the estimate gives Cov(θ̂) = F⁻¹ and names the directions the data do not
determine (σ = ∞ for the parameters loading on them, a ``NonIdentifiableWarning``). The same
report at the start θ₀ fixes those directions for the whole fit (``freeze_non_identifiable``):
for a confined axisymmetric tube only g_r·g_θ shapes the lumen, so an anisotropic fit holds
ln g_r − ln g_θ at its start instead of letting model error push the tube off its wall.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .equilibrium import check_converged, make_equilibrium, tube_params
from .contours import polygon_area, signed_distances, trig_refine
from .growth_fields import GrowthField
from .identifiability import (NonIdentifiableWarning, gauss_newton_report, held_directions,
                              wall_contact)
from .model import ConfinedTube, SolveFailed
from .solvers.newton import NewtonStatus

__all__ = ["Observation", "validate_contour", "InverseProblem", "FitResult",
           "NonIdentifiableWarning", "signed_distances", "polygon_area", "fit",
           "MIN_CONTOUR_POINTS", "MAX_ANGULAR_GAP_DEG", "synthesize", "trig_refine"]

#: Fewest contour points accepted, and the largest angular gap (about their centroid) that
#: still counts as a closed contour.
MIN_CONTOUR_POINTS = 8
MAX_ANGULAR_GAP_DEG = 45.0


def validate_contour(points) -> np.ndarray:
    """Check an observed contour; return it as (M, 2) float64 or raise ``ValueError`` naming
    the problem (empty, wrong columns, non-finite, too few points, not closed)."""
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("contour: values are not numbers") from None
    if p.size == 0:
        raise ValueError("contour: no points (the observation is empty)")
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"contour: need 2 columns (x, y); got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        bad = int(np.argmax(~np.all(np.isfinite(p), axis=1)))
        raise ValueError(f"contour: non-finite value (NaN or inf) in point {bad}")
    if p.shape[0] < MIN_CONTOUR_POINTS:
        raise ValueError(f"contour: too few points: {p.shape[0]} < {MIN_CONTOUR_POINTS}")
    c = p.mean(axis=0)
    ang = np.sort(np.arctan2(p[:, 1] - c[1], p[:, 0] - c[0]))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    if np.degrees(gaps.max()) > MAX_ANGULAR_GAP_DEG:
        raise ValueError(f"contour: not closed: the points leave an angular gap of "
                         f"{np.degrees(gaps.max()):.0f}° (> {MAX_ANGULAR_GAP_DEG:.0f}°) around "
                         f"their centre")
    return p


@dataclasses.dataclass(frozen=True)
class Observation:
    """What was measured (units of B). Give at least one of contour, lumen_area, inner_radius,
    thickness. ``noise`` is the per-coordinate std σ of the contour points; the σ_* are the
    std of the scalar measurements (defaults: 1e-3 B, 1e-3·area, 1e-3 B)."""

    contour: np.ndarray | None = None
    lumen_area: float | None = None
    inner_radius: float | None = None
    thickness: tuple | None = None  # (angles (T,), values (T,))
    noise: float = 1e-3
    sigma_area: float | None = None
    sigma_radius: float = 1e-3
    sigma_thickness: float = 1e-3

    def __post_init__(self):
        if self.contour is not None:
            object.__setattr__(self, "contour", validate_contour(self.contour))
        if all(v is None for v in (self.contour, self.lumen_area, self.inner_radius, self.thickness)):
            raise ValueError("observation: nothing observed (give a contour, lumen_area, "
                             "inner_radius or thickness)")
        for name in ("lumen_area", "inner_radius"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"observation: {name} must be finite and > 0; got {v}")
        if not (math.isfinite(self.noise) and self.noise > 0):
            raise ValueError(f"observation: noise must be finite and > 0; got {self.noise}")
        if self.thickness is not None:
            a, h = (np.asarray(v, float) for v in self.thickness)
            if a.shape != h.shape or a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)) \
                    or not np.all(np.isfinite(h)) or np.any(h <= 0):
                raise ValueError("observation: thickness needs equal-length finite angles and "
                                 "positive values")
            object.__setattr__(self, "thickness", (a, h))

    def area_estimate(self) -> float:
        """Lumen area from the data (B²): given, or polygon area of the angle-sorted contour,
        or π a²."""
        if self.lumen_area is not None:
            return float(self.lumen_area)
        if self.contour is not None:
            p = self.contour
            c = p.mean(axis=0)
            q = p[np.argsort(np.arctan2(p[:, 1] - c[1], p[:, 0] - c[0]))]
            return float(polygon_area(jnp.asarray(q)))
        if self.inner_radius is not None:
            return math.pi * self.inner_radius**2
        return float("nan")


# ---------------------------------------------------------------------- the problem
class InverseProblem:
    """Forward model + observation for one tube topology.

    Args:
        tube: the model used for fitting (its mesh fixes the topology and A/B).
        field: the parametrised growth field.
        observation: the data.
        reg: Tikhonov weight λ on |θ − prior|² (0: none). prior: (n_params,) θ_prior (default 0).
        contour_refine: the model's inner contour is the trigonometric interpolant of its nodes
            sampled ``contour_refine`` times more finely (:func:`trig_refine`; 1: the polygon
            of the nodes, for contours with creases).
    """

    def __init__(self, tube: ConfinedTube, field: GrowthField, observation: Observation,
                 reg: float = 0.0, prior=None, contour_refine: int = 4):
        self.tube, self.field, self.obs = tube, field, observation
        if int(contour_refine) != contour_refine or not 1 <= contour_refine <= 16:
            raise ValueError(f"contour_refine must be an integer in [1, 16]; got {contour_refine}")
        self.contour_refine = int(contour_refine)
        self.reg = float(reg)
        if not (math.isfinite(self.reg) and self.reg >= 0):
            raise ValueError(f"reg must be finite and ≥ 0; got {reg}")
        self.prior = jnp.zeros(field.n_params) if prior is None else jnp.asarray(prior, jnp.float64)
        self.params = tube_params(tube)
        rc = float(self.params.wall_radius)
        if observation.contour is not None:
            r = np.linalg.norm(observation.contour, axis=1)
            if r.max() >= rc:
                raise ValueError(f"observation: contour point {int(r.argmax())} lies at |x| = "
                                 f"{r.max():.6g} B, on or outside the wall (Rc = {rc:.6g} B): "
                                 "an inner contour lies inside the wall")
        self.equilibrium = make_equilibrium(tube)
        self.y_init = tube.initial_displacement(self.params)
        o = observation
        self._contour = None if o.contour is None else jnp.asarray(o.contour)
        self._sig_area = (o.sigma_area if o.sigma_area is not None
                          else 1e-3 * o.area_estimate())
        self._vg = jax.jit(jax.value_and_grad(self._loss_aux, has_aux=True))
        self._loss_jit = jax.jit(lambda th, y0: self._loss_aux(th, y0)[0])
        self._res_jit = jax.jit(self.residuals)
        self._jac = jax.jit(jax.jacfwd(self.residuals))
        self._steps = {}  # (method, learning_rate) -> (optax optimiser, jitted update step)
        self.n_step_traces = 0  # how often an optimiser step was traced (compiled)

    def optimizer_step(self, method: str = "lbfgs", learning_rate: float = 0.01):
        """(optimiser, jitted step) for :func:`fit`, built once per problem and method.

        The L-BFGS step contains its zoom line search, which calls the whole equilibrium
        solve: compiling it costs far more than a fit's few iterations, so a second
        :func:`fit` of the same problem reuses it instead of tracing it again.
        step(theta, state, y0, value, grad) -> (theta_new, state)."""
        import optax

        key = (method, learning_rate if method == "adam" else None)  # a float or a schedule
        if key in self._steps:
            return self._steps[key]
        if method == "lbfgs":
            opt = optax.lbfgs()

            def step(theta, state, y0, value, grad):
                self.n_step_traces += 1  # runs only while tracing
                updates, state = opt.update(grad, state, theta, value=value, grad=grad,
                                            value_fn=lambda th: self._loss_aux(th, y0)[0])
                return optax.apply_updates(theta, updates), state
        elif method == "adam":
            opt = optax.adam(learning_rate)

            def step(theta, state, y0, value, grad):
                self.n_step_traces += 1
                updates, state = opt.update(grad, state, theta)
                return optax.apply_updates(theta, updates), state
        else:
            raise ValueError(f"method must be 'lbfgs' or 'adam'; got {method!r}")
        self._steps[key] = (opt, jax.jit(step))
        return self._steps[key]

    # forward ----------------------------------------------------------------
    def solve(self, theta, y0=None):
        """EquilibriumResult at θ (differentiable in θ)."""
        mesh = self.tube.mesh
        params = self.field.material_params(theta, self.params, mesh)
        g = self.field.growth(theta, params, mesh)
        return self.equilibrium(params, g, self.y_init if y0 is None else y0)

    def contours(self, y):
        """(inner (n_θ, 2), outer (n_θ, 2)) deformed boundary loops, counter-clockwise."""
        x = self.params.X + y.reshape(-1, 2)
        return x[self.tube.inner_nodes], x[self.tube.outer_nodes]

    def residuals_of_state(self, y):
        """Whitened residual vector r̃ (n_r,) of a state y (see the module doc)."""
        o = self.obs
        inner, outer = self.contours(y)
        parts = []
        model = trig_refine(inner, self.contour_refine)
        if self._contour is not None:
            parts.append(signed_distances(self._contour, model) / o.noise)
        if o.lumen_area is not None:
            parts.append(jnp.atleast_1d((polygon_area(model) - o.lumen_area) / self._sig_area))
        if o.inner_radius is not None:
            a = jnp.mean(jnp.linalg.norm(inner, axis=1))
            parts.append(jnp.atleast_1d((a - o.inner_radius) / o.sigma_radius))
        if o.thickness is not None:
            ang, h = (jnp.asarray(v) for v in o.thickness)
            def r_at(c):
                return jnp.interp(ang, jnp.arctan2(c[:, 1], c[:, 0]), jnp.linalg.norm(c, axis=1),
                                  period=2 * jnp.pi)
            parts.append((r_at(outer) - r_at(inner) - h) / o.sigma_thickness)
        return jnp.concatenate(parts)

    def residuals(self, theta, y0=None):
        return self.residuals_of_state(self.solve(theta, y0).y)

    def _loss_aux(self, theta, y0):
        res = self.solve(theta, y0)
        r = self.residuals_of_state(res.y)
        loss = 0.5 * jnp.mean(r**2) + 0.5 * self.reg * jnp.sum((theta - self.prior) ** 2)
        loss = jnp.where(res.status == NewtonStatus.CONVERGED, loss, jnp.inf)
        return loss, res

    def loss(self, theta, y0=None):
        """L(θ) (scalar; +inf where the equilibrium solve fails)."""
        return self._loss_jit(jnp.asarray(theta, jnp.float64), self.y_init if y0 is None else y0)

    # starting point -------------------------------------------------------------
    def initial_guess(self):
        """θ₀: uniform g from the observed lumen area with the incompressible closed form
        a² = Rc² − g²(B² − A²) (or 1.05 without an area); other coefficients 0 (``layered``:
        both layers at that g, M that of the tube's own layers)."""
        A = self.tube.mesh.ab
        rc = float(self.params.wall_radius)
        area = self.obs.area_estimate()
        g = 1.05
        if math.isfinite(area) and area > 0:
            g2 = (rc**2 - area / math.pi) / (1.0 - A**2)
            if g2 > 0:
                g = max(rc, math.sqrt(g2))
        f = self.field
        th = np.zeros(f.n_params)
        if f.kind == "anisotropic":
            th[:] = math.log(g)
        elif f.kind == "layered":  # both layers at g, M from the tube's own layers
            mu, layer = np.asarray(self.params.stiffness), self.tube.mesh.material_layer()
            th[:] = math.log(g), math.log(g), math.log(float(mu[layer == 0][0] / mu[layer == 1][0]))
        else:
            th[0] = math.log(g)
        return jnp.asarray(th)


@dataclasses.dataclass
class FitResult:
    """theta: (K,) estimate in optimiser coordinates; value: natural parameters (dict);
    sigma: natural std (dict; inf where not identifiable); cov_theta: (K, K) Cov(θ̂);
    loss_history: L per accepted iteration; eigenvalues/eigenvectors of F (ascending);
    identifiable: bool; non_identifiable: list of {combination, eigenvalue, sigma} dicts;
    y: converged state at θ̂; iterations; wall_time_s; message; frozen: the directions not
    identifiable at the start, along which θ was held (``freeze_non_identifiable``);
    wall_contact: :func:`wall_contact` of the estimate."""

    theta: np.ndarray
    value: dict
    sigma: dict
    cov_theta: np.ndarray
    loss_history: list
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    identifiable: bool
    non_identifiable: list
    y: np.ndarray
    iterations: int
    wall_time_s: float
    noise: float
    message: str = ""
    residual_rms: float = float("nan")
    frozen: list = dataclasses.field(default_factory=list)
    wall_contact: dict = dataclasses.field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "value": self.value, "sigma": self.sigma, "theta": self.theta.tolist(),
            "cov_theta": self.cov_theta.tolist(),
            "identifiability": {"identifiable": self.identifiable,
                                "gauss_newton_eigenvalues": self.eigenvalues.tolist(),
                                "eigenvectors_theta": self.eigenvectors.T.tolist(),
                                "non_identifiable": self.non_identifiable,
                                "frozen_at_start": self.frozen},
            "wall_contact": self.wall_contact,
            "loss_history": self.loss_history, "iterations": self.iterations,
            "noise": self.noise, "residual_rms": self.residual_rms,
            "wall_time_s": self.wall_time_s, "message": self.message,
        }


def fit(problem: InverseProblem, theta0=None, method: str = "lbfgs", max_steps: int = 60,
        learning_rate: float = 0.01, gtol: float = 1e-7, ftol: float = 1e-12, noise=None,
        rcond: float = 1e-6, max_sigma: float = 0.05, warn: bool = True,
        freeze_non_identifiable: bool = True, progress=None) -> FitResult:
    """Minimise L(θ) with optax and report estimate, σ and identifiability.

    Args:
        method: "lbfgs" (``optax.lbfgs``, zoom line search) or "adam" (``optax.adam``).
        max_steps, gtol, ftol: stop at max_steps, ‖∇L‖∞ ≤ gtol, or |ΔL| ≤ ftol·(|L| + ftol).
        noise: σ used for the covariance (contour residual units, B). None: the observation's
            ``noise``. Cov scales as (σ/σ_obs)²: the fit itself does not depend on it.
        rcond, max_sigma: identifiability thresholds (see the module doc).
        freeze_non_identifiable: judge identifiability at the start θ₀ too, and move θ only
            in θ₀ + span(identifiable directions of F(θ₀)) (gradient and iterate projected):
            along a direction the data cannot see, the estimate stays at the start rather
            than drifting with model error (e.g. a fit mesh coarser than the data's) into
            another regime, such as a tube pulled off its wall.
        progress: None, or a callable given one line per iteration, ``[k/max_steps] loss=…``.
    """
    t0 = time.perf_counter()
    theta = problem.initial_guess() if theta0 is None else jnp.asarray(theta0, jnp.float64)
    opt, opt_step = problem.optimizer_step(method, learning_rate)
    # optax's initial state holds weakly typed scalars and its updates return strong ones:
    # make them strong now, so that the jitted step is traced once, not twice
    state = jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype=a.dtype), opt.init(theta))
    vg = problem._vg

    y0 = problem.y_init
    history = []
    (value, res), grad = vg(theta, y0)
    if int(res.status) != NewtonStatus.CONVERGED:
        (value, res), grad = vg(theta, problem.y_init)
    check_converged(res, "equilibrium at the initial guess")
    history.append(float(value))
    theta_start, contact0 = theta, wall_contact(problem, res.y)
    P, frozen = held_directions(problem, theta, res.y, noise, rcond, max_sigma,
                                freeze_non_identifiable)
    grad = jnp.asarray(P @ np.asarray(grad))
    message = f"reached max_steps={max_steps}"
    it = 0
    for it in range(1, max_steps + 1):
        if float(jnp.max(jnp.abs(grad))) <= gtol:
            message = f"gradient below gtol={gtol:g}"
            break
        y0 = res.y
        theta_new, state = opt_step(theta, state, y0, value, grad)
        if frozen:  # stay on θ₀ + span(identifiable directions)
            theta_new = theta_start + jnp.asarray(P @ np.asarray(theta_new - theta_start))
        (v_new, res_new), g_new = vg(theta_new, y0)
        if int(res_new.status) != NewtonStatus.CONVERGED:  # retry from the reference start
            (v_new, res_new), g_new = vg(theta_new, problem.y_init)
        g_new = jnp.asarray(P @ np.asarray(g_new))
        if not bool(jnp.isfinite(v_new)):
            raise SolveFailed(f"fit step {it}: the equilibrium solve failed at θ = "
                              f"{np.asarray(theta_new).tolist()}")
        dv = float(value - v_new)
        theta, value, res, grad = theta_new, v_new, res_new, g_new
        history.append(float(value))
        if progress is not None:
            progress(f"[{it}/{max_steps}] loss={float(value):.6e}  Newton={int(res.iterations)}")
        if method == "lbfgs" and abs(dv) <= ftol * (abs(float(value)) + ftol):
            message = f"loss change below ftol={ftol:g}"
            break
    check_converged(res, "equilibrium at the estimate")

    # Gauss–Newton uncertainty and identifiability ---------------------------------------
    field, r = problem.field, np.asarray(problem._res_jit(theta, res.y))
    sigma_obs = problem.obs.noise
    s = 1.0 if noise is None else float(noise) / sigma_obs
    rep = gauss_newton_report(problem, theta, res.y, noise, rcond, max_sigma)
    contact = wall_contact(problem, res.y)
    if warn and contact["n_in_contact"] < contact["n_outer"] == contact0["n_in_contact"]:
        warnings.warn(f"the fit started on the wall but its estimate is not on it everywhere "
                      f"({contact['n_in_contact']} of {contact['n_outer']} outer nodes within "
                      "the barrier distance): the confined tube's identifiability (only "
                      "g_r·g_θ seen) does not apply to it", NonIdentifiableWarning, stacklevel=2)
    for d in rep["non_identifiable"] if warn else ():
        warnings.warn(f"not identifiable from this observation: {d['combination']} "
                      f"(Gauss–Newton eigenvalue {d['relative_eigenvalue']:.1e} of the largest); "
                      f"the value along it is set by the start point/regulariser, not the data",
                      NonIdentifiableWarning, stacklevel=2)
    nat = np.asarray(field.natural(theta))
    sig_nat = np.asarray(field.natural_jacobian(theta)) * rep["sigma_theta"]
    n_obs = r.size
    return FitResult(
        theta=np.asarray(theta), value=dict(zip(field.names, nat.tolist())),
        sigma=dict(zip(field.names, sig_nat.tolist())), cov_theta=rep["cov"],
        loss_history=history, eigenvalues=rep["eigenvalues"], eigenvectors=rep["eigenvectors"],
        identifiable=not rep["non_identifiable"], non_identifiable=rep["non_identifiable"],
        y=np.asarray(res.y), iterations=it, wall_time_s=time.perf_counter() - t0,
        noise=sigma_obs * s, message=message,
        residual_rms=float(np.sqrt(np.mean(r**2))) * sigma_obs if n_obs else float("nan"),
        frozen=frozen, wall_contact=contact,
    )



def synthesize(tube: ConfinedTube, field: GrowthField, theta, n_points: int | None = None,
               noise: float = 0.0, seed: int = 0, grow_steps: int = 0) -> np.ndarray:
    """A synthetic observed contour (M, 2): the deformed inner surface of ``tube`` (use a finer
    mesh than the fit) at θ, sampled at ``n_points`` points equally spaced in arclength
    (default: its inner nodes), plus i.i.d. N(0, noise²) on each coordinate (seeded).
    ``grow_steps`` > 0 reaches θ through a path θ_k = θ₀ + (k/n)(θ − θ₀) from uniform g = 1."""
    params = tube_params(tube)
    eq = jax.jit(make_equilibrium(tube))
    theta = jnp.asarray(theta, jnp.float64)
    y = tube.initial_displacement(params)
    path = [theta] if grow_steps <= 0 else [
        theta * (k / grow_steps) for k in range(1, grow_steps + 1)]
    for th in path:
        p = field.material_params(th, params, tube.mesh)
        res = eq(p, field.growth(th, p, tube.mesh), y)
        check_converged(res, "synthetic observation")
        y = res.y
    c = np.asarray((params.X + y.reshape(-1, 2))[tube.inner_nodes])
    if n_points is not None:
        seg = np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        cc = np.concatenate([c, c[:1]])
        u = np.linspace(0.0, s[-1], int(n_points), endpoint=False)
        c = np.stack([np.interp(u, s, cc[:, 0]), np.interp(u, s, cc[:, 1])], axis=1)
    if noise > 0:
        c = c + np.random.default_rng(seed).normal(0.0, noise, size=c.shape)
    return c
