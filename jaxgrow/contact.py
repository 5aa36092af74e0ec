"""Log-barrier contact (IPC style) and intersection-free step bounds.

Barrier (Li et al. 2020, "Incremental Potential Contact"), on a plain distance d:

    b(d; d̂) = −(d − d̂)² ln(d/d̂)   for 0 < d < d̂,   0 for d ≥ d̂,   +∞ for d ≤ 0.

It is C² at d = d̂ and grows without bound as d → 0, so a minimiser that starts feasible
stays feasible as long as every step is kept inside the feasible set (see the step bounds).

Wall contact. Outer-surface node i at x_i sees the rigid circle of radius Rc (centred at the
origin) at distance d_i = Rc − |x_i|. The wall energy is κ_b Σ_i w_i b(d_i; d̂), w_i the
reference boundary length attached to the node, so κ_b·b is an energy per unit length and the
barrier acts like a contact traction of magnitude ≈ κ_b d̂²/d for d ≪ d̂.

Scaling (:func:`wall_barrier_parameters`): d̂ = dhat_rel·ℓ with ℓ the radial size of the
outermost element layer, and κ_b = stiffness_rel·μ/d̂. Then the equilibrium gap under a
contact pressure p is d ≈ stiffness_rel·(μ/p)·d̂ (for d ≪ d̂): the barrier holds the surface
a small, mesh-proportional distance inside the wall, never on or beyond it.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = [
    "ipc_barrier",
    "wall_distance",
    "wall_energy",
    "wall_barrier_parameters",
    "wall_max_step",
    "clip_to_wall",
    "polar_step",
    "wall_max_step_polar",
    "inversion_max_step",
]


def ipc_barrier(d, dhat):
    """b(d; d̂) on plain distances; +inf for d ≤ 0, NaN-safe gradients on every branch."""
    active = (d > 0) & (d < dhat)
    d_safe = jnp.where(active, d, dhat)
    val = -((d_safe - dhat) ** 2) * jnp.log(d_safe / dhat)
    return jnp.where(d <= 0, jnp.inf, jnp.where(active, val, 0.0))


def wall_distance(x_outer, radius):
    """d_i = Rc − |x_i| for outer nodes x_outer (n, 2)."""
    return radius - jnp.sqrt(jnp.sum(x_outer**2, axis=-1))


def wall_energy(x_outer, weights, radius, dhat, stiffness):
    """κ_b Σ_i w_i b(Rc − |x_i|; d̂)."""
    return stiffness * jnp.sum(weights * ipc_barrier(wall_distance(x_outer, radius), dhat))


def wall_barrier_parameters(mu, layer_size, dhat_rel=1e-3, stiffness_rel=0.1):
    """(d̂, κ_b) from the shear modulus and the outer element size (see module doc)."""
    dhat = dhat_rel * layer_size
    return dhat, stiffness_rel * mu / dhat


def _smallest_positive_root(a, b, c):
    """Smallest root t > 0 of a t² + b t + c = 0 (elementwise); +inf if none.

    Uses the cancellation-free form of the quadratic formula, which stays accurate for a ≈ 0
    (c/q is then the near-linear root and q/a the far one); only a = 0 exactly takes the
    linear branch. (A tolerance like |a| ≤ ε(|b| + |c|) is not scale-invariant: it dropped
    the quadratic term for small steps and returned wrong or infinite crossing times.)
    """
    disc = b * b - 4.0 * a * c
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    q = -0.5 * (b + jnp.where(b >= 0, sq, -sq))
    q_safe = jnp.where(q == 0, 1.0, q)
    a_safe = jnp.where(a == 0, 1.0, a)
    r1 = jnp.where(a == 0, jnp.inf, q / a_safe)
    r2 = jnp.where(q == 0, jnp.inf, c / q_safe)
    lin = jnp.where(b == 0, jnp.inf, -c / jnp.where(b == 0, 1.0, b))
    small_a = a == 0
    r1 = jnp.where(small_a, lin, r1)
    r2 = jnp.where(small_a, jnp.inf, r2)
    r1 = jnp.where((disc >= 0) & (r1 > 0), r1, jnp.inf)
    r2 = jnp.where((disc >= 0) & (r2 > 0), r2, jnp.inf)
    return jnp.minimum(r1, r2)


def wall_max_step(x_outer, dx_outer, radius):
    """Largest α such that |x_i + t·dx_i| < Rc for all t in [0, α) (exact circle crossing)."""
    a = jnp.sum(dx_outer**2, -1)
    b = 2.0 * jnp.sum(x_outer * dx_outer, -1)
    c = jnp.sum(x_outer**2, -1) - radius**2
    return jnp.min(_smallest_positive_root(a, b, c))


def polar_step(x_outer, dx_outer, alpha):
    """Outer nodes moved by α along dx on polar paths about the wall centre:
    x(α) = (r + α·dr)(e_r cos φ + e_θ sin φ), φ = α·dθ/r, with dr, dθ the radial and
    tangential components of dx. The tangent at α = 0 is dx, and a node sliding along the
    wall (dr = 0) keeps its distance to it; a straight step x + α·dx would cut the chord and
    leave the circle for α > sqrt(2 Rc d)/|dθ| (d the distance to the wall), which pins
    nodes pressed onto the wall. (n, 2), (n, 2), () -> (n, 2)."""
    r = jnp.linalg.norm(x_outer, axis=-1)
    e_r = x_outer / r[:, None]
    e_t = jnp.stack([-e_r[:, 1], e_r[:, 0]], axis=-1)
    dr = jnp.sum(dx_outer * e_r, -1)
    dt = jnp.sum(dx_outer * e_t, -1)
    phi = alpha * dt / r
    return (r + alpha * dr)[:, None] * (e_r * jnp.cos(phi)[:, None] + e_t * jnp.sin(phi)[:, None])


def wall_max_step_polar(x_outer, dx_outer, radius):
    """Largest α with r + α·dr < Rc for every outer node (exact for :func:`polar_step`)."""
    r = jnp.linalg.norm(x_outer, axis=-1)
    dr = jnp.sum(dx_outer * x_outer, -1) / r
    return jnp.min(jnp.where(dr > 0, (radius - r) / jnp.where(dr > 0, dr, 1.0), jnp.inf))


def clip_to_wall(x_outer, dx_outer, radius, fraction=0.5):
    """Steps of the outer nodes pulled back radially so that none closes more than
    ``fraction`` of its gap to the wall: x_i + dx_i is scaled toward the origin onto the circle
    of radius |x_i| + fraction·(Rc − |x_i|) wherever it lies beyond it (predictors: 1/2).
    (n, 2), (n, 2), () -> (n, 2)."""
    xp = x_outer + dx_outer
    r = jnp.linalg.norm(x_outer, axis=-1)
    rp = jnp.linalg.norm(xp, axis=-1)
    cap = r + fraction * (radius - r)
    scale = jnp.where(rp > cap, cap / jnp.maximum(rp, 1e-300), 1.0)
    return xp * scale[:, None] - x_outer


def inversion_max_step(x, dx, triangles):
    """Largest α such that no triangle's signed area reaches zero on [0, α) (exact, 2D).

    det(Ds + t dDs) = det Ds + t (Ds00 dDs11 + Ds11 dDs00 − Ds01 dDs10 − Ds10 dDs01) + t² det dDs.
    """
    xe, de = x[triangles], dx[triangles]
    A = jnp.stack([xe[:, 1] - xe[:, 0], xe[:, 2] - xe[:, 0]], axis=-1)
    D = jnp.stack([de[:, 1] - de[:, 0], de[:, 2] - de[:, 0]], axis=-1)
    c = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    b = A[:, 0, 0] * D[:, 1, 1] + A[:, 1, 1] * D[:, 0, 0] - A[:, 0, 1] * D[:, 1, 0] - A[:, 1, 0] * D[:, 0, 1]
    a = D[:, 0, 0] * D[:, 1, 1] - D[:, 0, 1] * D[:, 1, 0]
    return jnp.min(_smallest_positive_root(a, b, c))
