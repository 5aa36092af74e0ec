"""Reduced model of a thin tube's detachment: a growing, extensible elastica ring inside a
rigid circle.

Independent of the finite-element code (its own energy, discretisation, wall model and
Newton solver): the tube is replaced by its midline, a closed Hookean rod.

**Model** (B = Rc = 1, A = A/B). The reference wall has thickness h = 1 − A and midline
radius R_m = (1 + A)/2. Isotropic growth g makes the stress-free ring a circle of radius
g R_m and thickness t = g h. With the plane-strain modulus of an incompressible solid,
E' = 4μ, the ring has, per unit depth, the stretching stiffness K = E' t and the bending
stiffness D = E' t³/12. Its midline stays inside |x| ≤ ρ, ρ = 1 − t_w/2, where
t_w = 1 − a(g) is the thickness of the attached tube (a: the closed-form inner radius,
:func:`jaxgrow.theory.inner_radius`). With S the natural arclength (total L = 2π g R_m),
λ = |dx/dS| the stretch and κ = dφ/dS the material curvature (φ: the tangent angle),

    E[x] = ∮ [ K/2 (λ − 1)² + D/2 (κ − κ₀)² ] dS,    κ₀ = 2π/L,                      (E1)

a pressure p (optional, positive inward) adds p·(enclosed area) (E2).

*Attached state*: the circle |x| = ρ, λ_a = ρ/(g R_m), no bending energy (κ = κ₀), so

    E_a = L K/2 (λ_a − 1)².                                                          (E3)

*Detached state*: one inward lobe, found by Newton's method on the discrete energy.

**Discretisation**: N nodes, segments of natural length ℓ = L/N, turning angle φ_i at node
i, E ≈ Σ K/2 ℓ (|x_{i+1} − x_i|/ℓ − 1)² + Σ D/2 (φ_i − 2π/N)²/ℓ, the wall as the penalty
Σ k_w/2 ℓ max(0, |x_i| − ρ)² with k_w = ``WALL_STIFFNESS`` K/ρ² (the attached ring then sits
a relative (1 − λ_a)/``WALL_STIFFNESS`` outside ρ), and springs on the tangential positions
of nodes 0 and N/2 (Θ = 0 and π) fixing the rigid rotation and the lobe's position. Its
attached energy converges to (E3) as N⁻².

**Where it applies**: a thin wall, t/ρ ≲ 0.25 (A/B ≳ 0.8), and strains of a few per cent
(a Hookean rod); it has no through-thickness modes, so it knows nothing of creases.
"""

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import cho_solve

from jaxgrow import theory
from jaxgrow.solvers.linear import require_float64

#: the wall penalty k_w in units of K/ρ²
WALL_STIFFNESS = 1e4
#: the residual |∇E|/(K ℓ) accepted when the line search stalls (round-off)
ROUNDOFF_RESIDUAL = 1e-7
#: a state counts as detached when its innermost node lies this far inside ρ (units of t)
LOBE_DEPTH = 0.05


@dataclass(frozen=True)
class Ring:
    """A grown ring per unit depth (module equations E1–E3). Lengths in units of B, moduli
    in units of μ."""

    natural_length: float    # L = 2π g R_m
    thickness: float         # t = g h
    confinement: float       # ρ, the largest midline radius
    modulus: float = 4.0     # E' (plane-strain modulus of an incompressible solid, 4μ)
    wall_stiffness: float = WALL_STIFFNESS   # k_w in units of K/ρ²

    @property
    def stretching(self):
        """K = E' t."""
        return self.modulus * self.thickness

    @property
    def bending(self):
        """D = E' t³/12."""
        return self.modulus * self.thickness ** 3 / 12.0

    @property
    def attached_stretch(self):
        """λ_a = 2πρ/L."""
        return 2.0 * np.pi * self.confinement / self.natural_length

    def attached_energy(self):
        """(E3): L K/2 (λ_a − 1)²."""
        return 0.5 * self.natural_length * self.stretching * (self.attached_stretch - 1.0) ** 2


def ring_of_tube(ab: float, g: float, mu: float = 1.0,
                 wall_stiffness: float = WALL_STIFFNESS) -> Ring:
    """The ring standing for a tube of inner radius ``ab`` (outer radius and wall 1) grown by
    ``g``: L = 2π g (1 + A)/2, t = g (1 − A), ρ = 1 − (1 − a(g))/2, E' = 4μ."""
    theory.validate_geometry(ab)
    if not g >= 1.0:
        raise ValueError(f"g must be at least 1; got {g}")
    if g >= theory.g_close(ab):
        raise ValueError(f"g = {g} closes the lumen of A/B = {ab} (g_close = "
                         f"{theory.g_close(ab):.4f}); the ring model needs an open tube")
    a = float(theory.inner_radius(g, ab)) if g > theory.g_contact(ab) else 1.0 - g * (1 - ab)
    return Ring(natural_length=np.pi * g * (1.0 + ab), thickness=g * (1.0 - ab),
                confinement=1.0 - 0.5 * (1.0 - a), modulus=4.0 * mu,
                wall_stiffness=float(wall_stiffness))


def _turning_angles(x):
    seg = jnp.roll(x, -1, axis=0) - x
    prev = jnp.roll(seg, 1, axis=0)
    cross = prev[:, 0] * seg[:, 1] - prev[:, 1] * seg[:, 0]
    dot = jnp.sum(prev * seg, axis=1)
    return jnp.arctan2(cross, dot), jnp.linalg.norm(seg, axis=1)


def ring_energy(x, ring: Ring, pressure: float = 0.0, wall: bool = True):
    """The discrete energy (module docstring) of the nodes ``x`` (N, 2), counter-clockwise."""
    return _energy(x, _ring_array(ring), pressure, wall)


def _ring_array(ring: Ring):
    return jnp.asarray([ring.natural_length, ring.stretching, ring.bending, ring.confinement,
                        ring.wall_stiffness])


def _energy(x, r, pressure, wall):
    length, k, d, rho, kw = r[0], r[1], r[2], r[3], r[4]
    n = x.shape[0]
    ell = length / n
    phi, lengths = _turning_angles(x)
    e = 0.5 * k * ell * jnp.sum((lengths / ell - 1.0) ** 2)
    e = e + 0.5 * d / ell * jnp.sum((phi - 2.0 * jnp.pi / n) ** 2)
    if wall:
        out = jnp.maximum(jnp.linalg.norm(x, axis=1) - rho, 0.0)
        e = e + 0.5 * kw * k / rho ** 2 * ell * jnp.sum(out ** 2)
    # nodes 0 and N/2 held on the x axis: no rigid rotation, and the lobe (centred at node
    # N/2) cannot slide along the wall; a mirror-symmetric state feels neither spring
    e = e + 0.5 * k / rho * (x[0, 1] ** 2 + x[n // 2, 1] ** 2)
    area = 0.5 * jnp.sum(x[:, 0] * jnp.roll(x[:, 1], -1) - jnp.roll(x[:, 0], -1) * x[:, 1])
    return e + pressure * area


@dataclass(frozen=True)
class RingSolve:
    """A Newton solve of :func:`ring_energy`: ``x`` (N, 2), its energy, the residual
    |∇E|/(K ℓ), the iterations, whether it converged (with the reason when not), and the
    lobe depth (ρ − min |x_i|)/t."""

    x: np.ndarray
    energy: float
    residual: float
    iterations: int
    converged: bool
    message: str
    lobe_depth: float


#: outcome codes of the compiled Newton loop, and their messages
_CONVERGED, _ROUNDOFF, _NO_DECREASE, _NON_FINITE, _MAX_ITER = range(5)


def _absolute_eigen_step(h, g):
    """−|H|⁻¹ g, |H| the Hessian with its eigenvalues replaced by their absolute values
    (floored at 1e-10 of the largest): a descent direction where H is indefinite."""
    w, v = jnp.linalg.eigh(h)
    floor = 1e-10 * jnp.max(jnp.abs(w))
    return -(v @ ((v.T @ g) / jnp.maximum(jnp.abs(w), floor)))


def _newton_loop(n, wall):
    """The compiled Newton iteration of :func:`solve_ring` for N = ``n`` nodes: one XLA
    program per (N, wall), with the ring, pressure and tolerances as traced arguments."""
    f = lambda y, r, p: _energy(y.reshape(n, 2), r, p, wall)  # noqa: E731
    grad, hess = jax.grad(f), jax.hessian(f)

    def run(y0, r, p, scale, tol, max_iter, max_step):
        def line_search(y, e, step, alpha, slope):
            def cond(c):
                a, e_new = c
                ok = jnp.isfinite(e_new) & (e_new <= e + 1e-4 * a * slope)
                return (a > 1e-12) & ~ok

            def body(c):
                a = 0.5 * c[0]
                return a, f(y + a * step, r, p)

            return jax.lax.while_loop(cond, body, (alpha, f(y + alpha * step, r, p)))

        def cond(c):
            return c[3] < 0

        def body(c):
            y, e, it, _ = c
            it = it + 1
            g = grad(y, r, p)
            res = jnp.linalg.norm(g) / scale
            h = hess(y, r, p)
            chol = jnp.linalg.cholesky(h)
            step = jax.lax.cond(jnp.all(jnp.isfinite(chol)),
                                lambda: -cho_solve((chol, True), g),
                                lambda: _absolute_eigen_step(h, g))
            longest = jnp.max(jnp.linalg.norm(step.reshape(n, 2), axis=1))
            alpha, e_new = line_search(y, e, step, jnp.minimum(1.0, max_step / longest),
                                       g @ step)
            searched = alpha > 1e-12
            code = jnp.where(~jnp.isfinite(res), _NON_FINITE,
                   jnp.where(res <= tol, _CONVERGED,
                   jnp.where(~searched, jnp.where(res <= ROUNDOFF_RESIDUAL, _ROUNDOFF,
                                                  _NO_DECREASE),
                   jnp.where(it >= max_iter, _MAX_ITER, -1))))
            move = (code < 0) | (code == _MAX_ITER)
            return (jnp.where(move, y + alpha * step, y), jnp.where(move, e_new, e), it,
                    code)

        e0 = f(y0, r, p)
        return jax.lax.while_loop(cond, body, (y0, e0, 0, -1))

    return jax.jit(run), jax.jit(grad)


_FNS: dict = {}


def solve_ring(x0, ring: Ring, pressure: float = 0.0, wall: bool = True, tol: float = 1e-9,
               max_iter: int = 200, max_move: float = 0.25) -> RingSolve:
    """Newton's method with a backtracking line search on the energy, from ``x0`` (N, 2):
    the Newton step where the Hessian is positive definite (Cholesky), otherwise the step
    along its eigenvectors with the absolute values of its eigenvalues, no node moving more
    than ``max_move`` t in a step. Converged when |∇E| ≤ tol K ℓ, or when the line search
    finds no decrease with |∇E| ≤ ROUNDOFF_RESIDUAL K ℓ (the wall penalty's round-off
    floor); otherwise, or at a non-finite value, it ends unconverged with the reason. The
    iteration runs as one compiled loop."""
    require_float64()
    x0 = np.asarray(x0, dtype=float)
    n = x0.shape[0]
    if (n, wall) not in _FNS:
        _FNS[n, wall] = _newton_loop(n, wall)
    run, grad = _FNS[n, wall]
    r, p = _ring_array(ring), jnp.asarray(float(pressure))
    scale = ring.stretching * ring.natural_length / n
    y, e, it, code = run(jnp.asarray(x0.reshape(-1)), r, p, scale, tol, max_iter,
                         max_move * ring.thickness)
    code, it = int(code), int(it)
    res = float(jnp.linalg.norm(grad(y, r, p))) / scale
    message = {_CONVERGED: "converged", _ROUNDOFF: "converged to round-off",
               _NO_DECREASE: f"the line search found no decrease (residual {res:.1e})",
               _NON_FINITE: "non-finite gradient",
               _MAX_ITER: f"no convergence in {max_iter} iterations"}[code]
    x = np.asarray(y).reshape(n, 2)
    depth = (ring.confinement - float(np.min(np.linalg.norm(x, axis=1)))) / ring.thickness
    return RingSolve(x=x, energy=float(e), residual=res, iterations=it,
                     converged=code in (_CONVERGED, _ROUNDOFF), message=message,
                     lobe_depth=depth)


def circle_nodes(n: int, radius: float) -> np.ndarray:
    """``n`` nodes on a circle, node 0 at (radius, 0), counter-clockwise."""
    th = 2.0 * np.pi * np.arange(n) / n
    return radius * np.stack([np.cos(th), np.sin(th)], axis=1)


def lobe_nodes(n: int, ring: Ring, depth: float = 0.5, width: float = 0.8) -> np.ndarray:
    """A seed of the detached state: the circle ρ with an inward cosine lobe of ``depth`` ρ
    and half-width ``width`` radians centred at Θ = π (node 0, at Θ = 0, stays on the wall)."""
    th = 2.0 * np.pi * np.arange(n) / n
    s = np.clip((th - np.pi) / width, -1.0, 1.0)
    r = ring.confinement * (1.0 - depth * np.cos(0.5 * np.pi * s) ** 2)
    return r[:, None] * np.stack([np.cos(th), np.sin(th)], axis=1)


def attached_state(n: int, ring: Ring) -> RingSolve:
    """The discrete attached state, solved from the circle ρ."""
    return solve_ring(circle_nodes(n, ring.confinement), ring)


@dataclass
class DetachedBranch:
    """The detached branch of a tube of A/B = ``ab`` followed downward in g to its fold.

    g, energy_detached, energy_attached (discrete, same N), lobe_depth: per solved point,
    in descending g. g_fold: the lowest g solved on the branch, the branch being lost at a
    try less than ``fold_tol`` below it (None when the bracket did not close). g_maxwell:
    where E_detached = E_attached (refined by fresh solves between the branch points around
    it; None when the branch stays above or below). status "ok" or "incomplete", with the message."""

    ab: float
    n: int
    g: list = field(default_factory=list)
    energy_detached: list = field(default_factory=list)
    energy_attached: list = field(default_factory=list)
    lobe_depth: list = field(default_factory=list)
    g_fold: float | None = None
    g_maxwell: float | None = None
    status: str = "incomplete"
    message: str = ""
    fold_state: np.ndarray | None = None

    def as_dict(self) -> dict:
        return {"ab": self.ab, "n": self.n, "g_fold": self.g_fold, "g_maxwell": self.g_maxwell,
                "status": self.status, "message": self.message, "g": self.g,
                "energy_detached": self.energy_detached,
                "energy_attached": self.energy_attached, "lobe_depth": self.lobe_depth}


def detached_branch(ab: float, g_start: float, n: int = 256, dg: float = 0.01,
                    fold_tol: float = 1e-4, mu: float = 1.0, seed_depth: float = 0.5,
                    seed_width: float = 0.8, max_points: int = 400,
                    wall_stiffness: float = WALL_STIFFNESS) -> DetachedBranch:
    """Seed a lobe at ``g_start`` (:func:`lobe_nodes`), solve, then step down in g by ``dg``
    from each solved state; a step whose solve fails or falls back onto the wall (lobe depth
    below LOBE_DEPTH) is halved, until it is under ``fold_tol``: the fold. A step past first
    contact is halved as well. g_maxwell: where E_detached − E_attached changes sign along
    the branch, located by regula falsi on fresh solves between the two branch points
    around it."""
    out = DetachedBranch(ab=float(ab), n=int(n))
    ring = ring_of_tube(ab, g_start, mu, wall_stiffness)
    st = solve_ring(lobe_nodes(n, ring, seed_depth, seed_width), ring)
    if not st.converged or st.lobe_depth < LOBE_DEPTH:
        out.message = (f"no detached state at g = {g_start} from the seed ({st.message}, lobe "
                       f"depth {st.lobe_depth:.3f} t): start higher or change the seed")
        return out
    g, step, x = float(g_start), float(dg), st.x

    out_rho = []

    states = []

    def record(g, st, ring):
        att = attached_state(n, ring)
        out_rho.append(ring.confinement)
        states.append(st.x)
        out.g.append(g)
        out.energy_detached.append(st.energy)
        out.energy_attached.append(att.energy)
        out.lobe_depth.append(st.lobe_depth)

    record(g, st, ring)
    while len(out.g) < max_points:
        g_try = g - step
        if g_try < 1.0 or g_try <= theory.g_contact(ab):
            step *= 0.5  # a step past first contact: shorten it, the fold may lie before
            if step < fold_tol:
                out.message = f"the branch reaches g = {g:.5f} without a fold (contact at " \
                              f"{theory.g_contact(ab):.4f})"
                break
            continue
        ring = ring_of_tube(ab, g_try, mu, wall_stiffness)
        st = solve_ring(x * (ring.confinement / out_rho[-1]), ring)
        if st.converged and st.lobe_depth >= LOBE_DEPTH:
            g, x = g_try, st.x
            record(g, st, ring)
            continue
        step *= 0.5
        if step < fold_tol:
            out.g_fold, out.fold_state = g, x
            out.status, out.message = "ok", f"fold bracketed within {2 * step:.1e} in g"
            break
    else:
        out.message = f"stopped after {max_points} points"
    d = np.asarray(out.energy_detached) - np.asarray(out.energy_attached)
    gs = np.asarray(out.g)
    for k in range(len(d) - 1):
        if d[k] <= 0.0 < d[k + 1] or d[k] >= 0.0 > d[k + 1]:
            out.g_maxwell = _maxwell(ab, mu, wall_stiffness, n, (gs[k], d[k], states[k]),
                                     (gs[k + 1], d[k + 1]))
            break
    return out


def _maxwell(ab, mu, wall_stiffness, n, a, b, iterations=6, tol=1e-7):
    """The g where E_detached − E_attached = 0 between two branch points a = (g, ΔE, state)
    and b = (g, ΔE): regula falsi on fresh solves from a's state, to ``tol`` in g."""
    (g_a, d_a, x_a), (g_b, d_b) = a, b
    g = g_a + (g_b - g_a) * d_a / (d_a - d_b)
    for _ in range(iterations):
        ring = ring_of_tube(ab, g, mu, wall_stiffness)
        st = solve_ring(x_a * (ring.confinement / ring_of_tube(ab, g_a, mu).confinement), ring)
        if not st.converged or st.lobe_depth < LOBE_DEPTH:
            break
        d = st.energy - attached_state(n, ring).energy
        if (d > 0) == (d_a > 0):
            g_a, d_a, x_a = g, d, st.x
        else:
            g_b, d_b = g, d
        g_new = g_a + (g_b - g_a) * d_a / (d_a - d_b)
        if abs(g_new - g) < tol:
            return float(g_new)
        g = g_new
    return float(g)


def tube_displacement(nodes, ring_x, ab: float, g: float) -> np.ndarray:
    """A tube state built around the ring's midline, to seed the finite-element solve on the
    detached branch: the node of reference polar position (R, Θ) goes to
    x(Θ) + (r(R) − ρ) n(Θ), with x(Θ) the ring midline at material angle Θ (node i of the
    ring at Θ = 2π i/N, linear interpolation), n its outward normal, r(R) the attached tube's
    closed-form radius (:func:`jaxgrow.theory.deformed_radius`) and ρ the ring's
    confinement, so that the attached ring gives the attached tube exactly.

    nodes: (M, 2) reference coordinates (B = 1); ring_x: (N, 2); returns the (2M,)
    displacement, node-major."""
    nodes, ring_x = np.asarray(nodes, float), np.asarray(ring_x, float)
    n = ring_x.shape[0]
    tangent = np.roll(ring_x, -1, axis=0) - np.roll(ring_x, 1, axis=0)
    normal = np.stack([tangent[:, 1], -tangent[:, 0]], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    big_r = np.linalg.norm(nodes, axis=1)
    theta = np.mod(np.arctan2(nodes[:, 1], nodes[:, 0]), 2 * np.pi)
    s = theta * n / (2 * np.pi)
    i0 = np.floor(s).astype(int) % n
    i1 = (i0 + 1) % n
    w = (s - np.floor(s))[:, None]
    mid = (1 - w) * ring_x[i0] + w * ring_x[i1]
    nor = (1 - w) * normal[i0] + w * normal[i1]
    nor /= np.linalg.norm(nor, axis=1, keepdims=True)
    rho = 0.5 * (1.0 + float(theory.inner_radius(g, ab)))
    r = np.asarray(theory.deformed_radius(big_r, g, ab), float)
    x = mid + (r - rho)[:, None] * nor
    # the penalty lets the attached ring sit a relative ~1e-5 outside ρ: pull the few nodes
    # it carries past the wall back inside
    dist = np.linalg.norm(x, axis=1, keepdims=True)
    x = np.where(dist > 1.0 - 1e-7, x * (1.0 - 1e-7) / dist, x)
    return (x - nodes).ravel()
