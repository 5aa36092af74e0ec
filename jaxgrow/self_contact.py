"""Self-contact of the deformed boundary (IPC style): point–edge barrier, CCD, candidate pairs.

Every JAX function here acts on ONE (point, edge) pair of 2D positions and is meant to be
``jax.vmap``-ed by the caller over a fixed-capacity pair list; :func:`max_step_pairs` is the
one vmapped helper. :func:`candidate_pairs` builds that list in NumPy, outside ``jit``.

Distance (Li et al. 2020, "Incremental Potential Contact", §4; ipctk ``point_edge_distance``
with ``PointEdgeDistanceType.AUTO``). For a point p and an edge e0–e1 with u = e1 − e0 and
projection parameter s = (p − e0)·u / |u|²:

    d²(p, e0, e1) = |p − e0|²                       s ≤ 0      (point–point, e0)
                  = |p − e1|²                       s ≥ 1      (point–point, e1)
                  = cross(u, p − e0)² / |u|²        0 < s < 1  (point–line)

The three branches agree in value and gradient at s = 0 and s = 1, so d² is C¹.

Barrier. The SAME convention as ipctk: the log barrier of contact.py, b(x; x̂) =
−(x − x̂)² ln(x/x̂) on (0, x̂), 0 beyond, +∞ for x ≤ 0, evaluated on SQUARED quantities:

    E_pair = κ · b(d²; d̂²)          (:func:`pair_barrier`)

This is exactly ``ipctk.BarrierPotential(dhat, stiffness=kappa)`` for one point–edge collision
(``kappa * ipctk.barrier(ipctk.point_edge_distance(p, e0, e1), dhat**2)``), so (d̂, κ) here
are ipctk's (dhat, stiffness) unchanged; tests/test_self_contact.py checks energy, gradient
and Hessian against ipctk.

Mapping to the wall barrier of contact.py, which uses PLAIN distances, κ_w·b(d; d̂). For
d ≪ d̂ the two laws are asymptotically identical (same energy −const·ln d and same force
const/d) when

    κ = κ_w / (2 d̂²):    κ b(d²; d̂²) ≈ −2κ d̂⁴ ln(d/d̂) = −κ_w d̂² ln(d/d̂) ≈ κ_w b(d; d̂),
                         −∂/∂d [κ b(d²; d̂²)] ≈ 2κ d̂⁴/d = κ_w d̂²/d.

(Away from d ≪ d̂ they differ: b(d²; d̂²) is another C² function of d that vanishes at d̂.)

Weighting and units (plane strain, energies per unit depth). The caller is expected to sum
E_self = Σ_pairs w_p κ b(d²; d̂²), w_p the reference boundary length attached to the pair's
point (the same node weights as the wall), so κ b is an energy per unit boundary length and κ
has units of μ / length³.

Scaling (:func:`pair_barrier_parameters`): d̂ = dhat_rel·ℓ with ℓ the reference boundary edge
length, and κ = stiffness_rel·μ / (2 d̂³), i.e. κ = κ_w/(2 d̂²) with the wall's
κ_w = stiffness_rel·μ/d̂. One pair then carries a traction ≈ stiffness_rel·μ·d̂/d on its point
for d ≪ d̂, and the equilibrium gap under a contact pressure p is

    d ≈ stiffness_rel·(μ/p)·d̂        (one side's nodes against the other side's edges),
    d ≈ 2·stiffness_rel·(μ/p)·d̂      (both sides' nodes counted, the usual point–edge list),

a small, mesh-proportional gap, like the wall's. Near a vertex of the opposite side a point can
see both incident edges with the shared vertex as the closest point (the pair is then a
point–point pair counted twice); that locally doubles the force, changes the gap by at most
a factor 2 and never affects feasibility.

Non-adjacent pairs: a pair (point, edge) is admitted iff the point is not an endpoint of the
edge (IPC's rule). The edges next-but-one to a node are therefore candidates: that is what
stops a fold of two consecutive edges from closing through itself (node i against edge
(i+1, i+2), d = ℓ sin θ for a fold angle θ). Their s ≤ 0 branch is the edge length |x_i −
x_{i+1}| itself, which only enters the barrier if an edge shrinks below d̂; keep dhat_rel ≪ 1
(default 1e-3) so that cannot happen short of a collapsed element.

Step bounds. :func:`point_edge_time_of_impact` is the exact continuous collision time for
linear motion x + t·dx (a quadratic in t, with conservative tolerances in near-degenerate
cases); :func:`pair_max_step` turns it into a safe step (see its docstring for the rule);
:func:`skin_max_step` keeps pairs that are NOT in the candidate list harmless.
"""

from __future__ import annotations

import numbers

import jax
import jax.numpy as jnp
import numpy as np

from .contact import ipc_barrier, wall_max_step

__all__ = [
    "point_edge_distance_sq",
    "pair_barrier",
    "pair_barrier_parameters",
    "point_edge_time_of_impact",
    "pair_max_step",
    "max_step_pairs",
    "skin_max_step",
    "candidate_pairs",
]

#: Relative tolerance below which the collinearity polynomial counts as identically zero.
_COLLINEAR_TOL = 1e-12
#: Relative tolerance for a slightly negative discriminant to count as a tangential touch.
_TANGENT_TOL = 1e-10
#: Slack on the projection parameter s ∈ [0, 1] at a root (counts near-misses as hits).
_ON_SEGMENT_TOL = 1e-9


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _safe_norm(v):
    """|v| with a finite (zero) gradient at v = 0."""
    sq = jnp.sum(v * v, axis=-1)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def point_edge_distance_sq(p, e0, e1):
    """Squared distance d² from a point to a segment, IPC-piecewise (module doc, ipctk AUTO).

    Args:
        p, e0, e1: (2,) positions of the point and of the edge's endpoints (length units).

    Returns:
        () d² in length². A zero-length edge (e0 = e1) gives |p − e0|².

    Every branch is evaluated with safe denominators, so value, gradient and Hessian are
    finite everywhere (including e0 = e1 and p on the segment).
    """
    u = e1 - e0
    w = p - e0
    len_sq = jnp.dot(u, u)
    nondeg = len_sq > 0
    len_sq_safe = jnp.where(nondeg, len_sq, 1.0)
    s = jnp.where(nondeg, jnp.dot(w, u) / len_sq_safe, 0.0)
    v = p - e1
    d_e0 = jnp.dot(w, w)
    d_e1 = jnp.dot(v, v)
    d_line = _cross(u, w) ** 2 / len_sq_safe
    return jnp.where(s <= 0, d_e0, jnp.where(s >= 1, d_e1, d_line))


def pair_barrier(p, e0, e1, dhat, kappa):
    """Point–edge barrier energy κ·b(d²; d̂²), ipctk's convention (module doc).

    Args:
        p, e0, e1: (2,) positions (length units).
        dhat: activation distance d̂ (a plain length; it is squared here).
        kappa: barrier stiffness κ (μ / length³ when the caller weights pairs by a boundary
            length; see :func:`pair_barrier_parameters`).

    Returns:
        () E = κ b(d², d̂²), b(x; x̂) = −(x − x̂)² ln(x/x̂) for 0 < x < x̂, 0 for x ≥ x̂, +∞ for
        x ≤ 0. Gradients are finite on every branch (zero where inactive or infinite).
    """
    return kappa * ipc_barrier(point_edge_distance_sq(p, e0, e1), dhat * dhat)


def pair_barrier_parameters(mu, edge_length, dhat_rel=1e-3, stiffness_rel=0.1):
    """(d̂, κ) for :func:`pair_barrier` from the shear modulus and the boundary element size.

    d̂ = dhat_rel·ℓ and κ = stiffness_rel·μ / (2 d̂³) = κ_w/(2 d̂²), κ_w = stiffness_rel·μ/d̂
    being what contact.wall_barrier_parameters gives for the same ratios. With pairs weighted
    by their point's boundary length the near-contact traction is ≈ stiffness_rel·μ·d̂/d, the
    wall's, and the gap under a contact pressure p is d ≈ stiffness_rel·(μ/p)·d̂ per side
    (≈ 2× that when both sides' nodes are in the pair list); see the module doc.

    Args:
        mu: shear modulus μ (> 0).
        edge_length: reference length ℓ of the boundary edges (> 0); the smallest edge of the
            contacting loop is the safe choice (e.g. 2πA/n_theta for the inner surface).
        dhat_rel: d̂/ℓ in (0, 1); ≪ 1 keeps the barrier off the neighbouring edges (module doc).
        stiffness_rel: dimensionless stiffness (> 0).
    """
    for name, val in (("mu", mu), ("edge_length", edge_length), ("stiffness_rel", stiffness_rel)):
        if isinstance(val, numbers.Real) and not (np.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be a positive finite number; got {val}")
    if isinstance(dhat_rel, numbers.Real) and not (0.0 < dhat_rel < 1.0):
        raise ValueError(f"dhat_rel must lie in (0, 1); got {dhat_rel}")
    dhat = dhat_rel * edge_length
    return dhat, stiffness_rel * mu / (2.0 * dhat**3)


def _quadratic_roots(a, b, c):
    """Both real roots of a t² + b t + c = 0 (+inf where a root is absent), elementwise.

    Cancellation-free form (as contact._smallest_positive_root): q = −(b + sign(b)√disc)/2,
    roots q/a and c/q; a = 0 exactly takes the linear root −c/b. A discriminant that is
    negative only within round-off (|disc| ≤ _TANGENT_TOL·(b² + 4|ac|)) is a tangential touch
    and gives the double root, so touching motions are not missed.
    """
    disc = b * b - 4.0 * a * c
    tangent = (disc < 0) & (-disc <= _TANGENT_TOL * (b * b + 4.0 * jnp.abs(a * c)))
    disc = jnp.where(tangent, 0.0, disc)
    real = disc >= 0
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    q = -0.5 * (b + jnp.where(b >= 0, sq, -sq))
    lin_a = a == 0
    a_safe = jnp.where(lin_a, 1.0, a)
    q_safe = jnp.where(q == 0, 1.0, q)
    b_safe = jnp.where(b == 0, 1.0, b)
    r1 = q / a_safe
    r2 = jnp.where(q == 0, r1, c / q_safe)
    lin = jnp.where(b == 0, jnp.inf, -c / b_safe)
    r1 = jnp.where(lin_a, lin, jnp.where(real, r1, jnp.inf))
    r2 = jnp.where(lin_a, jnp.inf, jnp.where(real, r2, jnp.inf))
    return r1, r2


def _first_positive(r, ok):
    return jnp.where(ok & (r > 0) & jnp.isfinite(r), r, jnp.inf)


def point_edge_time_of_impact(p, dp, e0, de0, e1, de1):
    """Smallest t ≥ 0 at which the point lies on the segment, all three moving linearly.

    Positions at time t are p + t·dp, e0 + t·de0, e1 + t·de1 (t is in units of the step dx,
    so t = 1 is the full step). With u = e1 − e0, w = p − e0 (du, dw their rates), the point
    is on the segment's line iff

        f(t) = cross(u + t du, w + t dw) = cross(du, dw) t² + (cross(u, dw) + cross(du, w)) t
               + cross(u, w) = 0,

    and on the segment iff moreover s(t) = w(t)·u(t)/|u(t)|² ∈ [0, 1]. Both positive roots are
    tested (the first may pass beside the segment, the second through it).

    Degenerate cases, all resolved conservatively (an earlier time, never a later one):

    - already touching, d²(0) = 0: t = 0;
    - f ≡ 0 within round-off (|each coefficient| ≤ 1e-12 × its bound, e.g. the point slides
      along the segment's own line): the point can only enter the segment through an
      endpoint, i.e. at a root of w(t)·u(t) = 0 (reaches e0) or (p − e1)(t)·u(t) = 0 (reaches
      e1); t = 0 if it is inside [0, 1] already;
    - a discriminant negative within round-off counts as a tangential touch;
    - s within 1e-9 of [0, 1] counts as on the segment; a zero-length edge at a root counts
      as a hit.

    Args:
        p, dp, e0, de0, e1, de1: (2,) positions and displacement rates.

    Returns:
        () time of impact in [0, +inf]; +inf when the point never meets the segment.
    """
    u, du = e1 - e0, de1 - de0
    w, dw = p - e0, dp - de0
    v, dv = p - e1, dp - de1
    a = _cross(du, dw)
    b = _cross(u, dw) + _cross(du, w)
    c = _cross(u, w)

    def on_segment(t):
        t = jnp.where(jnp.isfinite(t), t, 0.0)
        ut = u + t * du
        wt = w + t * dw
        len_sq = jnp.dot(ut, ut)
        s = jnp.dot(wt, ut) / jnp.where(len_sq > 0, len_sq, 1.0)
        return (len_sq == 0) | ((s >= -_ON_SEGMENT_TOL) & (s <= 1.0 + _ON_SEGMENT_TOL))

    r1, r2 = _quadratic_roots(a, b, c)
    toi = jnp.minimum(_first_positive(r1, on_segment(r1)), _first_positive(r2, on_segment(r2)))

    # f ≡ 0 (collinear motion): endpoint-arrival times
    nu, ndu, nw, ndw = _safe_norm(u), _safe_norm(du), _safe_norm(w), _safe_norm(dw)
    collinear = (
        (jnp.abs(a) <= _COLLINEAR_TOL * ndu * ndw)
        & (jnp.abs(b) <= _COLLINEAR_TOL * (nu * ndw + ndu * nw))
        & (jnp.abs(c) <= _COLLINEAR_TOL * nu * nw)
    )
    g0 = _quadratic_roots(jnp.dot(dw, du), jnp.dot(w, du) + jnp.dot(dw, u), jnp.dot(w, u))
    g1 = _quadratic_roots(jnp.dot(dv, du), jnp.dot(v, du) + jnp.dot(dv, u), jnp.dot(v, u))
    true = jnp.ones((), bool)
    t_end = jnp.minimum(
        jnp.minimum(_first_positive(g0[0], true), _first_positive(g0[1], true)),
        jnp.minimum(_first_positive(g1[0], true), _first_positive(g1[1], true)),
    )
    inside_now = on_segment(jnp.zeros(()))
    t_col = jnp.where(inside_now, 0.0, t_end)
    toi = jnp.where(collinear, jnp.minimum(toi, t_col), toi)
    return jnp.where(point_edge_distance_sq(p, e0, e1) <= 0, 0.0, toi)


def pair_max_step(p, dp, e0, de0, e1, de1, safety=0.9, t_max=jnp.inf):
    """Safe step α for one pair: no crossing on [0, α] and a positive distance at α.

    Rule (d0 = d(0), V = |dp − m| + max(|de0 − m|, |de1 − m|) with m = (dp + de0 + de1)/3):

        α_lin = safety·d0/V                 (+inf if V = 0; 0 if d0 = 0)
        α_ccd = safety·toi,  toi = point_edge_time_of_impact(...)
        α     = min(t_max, max(α_lin, α_ccd if d(min(α_ccd, t_max)) > 0 else 0))

    α_lin is provably safe: the point–segment distance is 1-Lipschitz in the point and in
    each endpoint (a segment point moves by (1−s)δe0 + sδe1, at most max|δe_i|) and does not
    change under a common translation m, so d(t) ≥ d0 − tV ≥ (1 − safety)·d0 > 0 on [0, α_lin].
    α_ccd stops short of the exact first contact (toi ≥ d0/V, so α_ccd ≥ α_lin in exact
    arithmetic: the CCD is the sharp bound, the Lipschitz one a floor and the fallback); it is
    used only if the distance at the step actually taken, min(α_ccd, t_max), is positive
    (checked on the evaluated positions). A sliding pair (tangential motion at a small gap) has
    toi = +inf and is not slowed down, unlike with α_lin alone.

    Args:
        p, dp, e0, de0, e1, de1: (2,) positions and step directions.
        safety: fraction in (0, 1) of the time of impact (and of d0/V) that is allowed.
        t_max: largest step the caller will take (1 for a Newton step); +inf leaves α
            uncapped (then +inf means "no impact along the whole ray").

    Returns:
        () α ≥ 0. Note: jaxgrow.solvers.newton multiplies max_step by its own safety again,
        which is harmless.
    """
    toi = point_edge_time_of_impact(p, dp, e0, de0, e1, de1)
    d0 = jnp.sqrt(point_edge_distance_sq(p, e0, e1))
    m = (dp + de0 + de1) / 3.0
    speed = _safe_norm(dp - m) + jnp.maximum(_safe_norm(de0 - m), _safe_norm(de1 - m))
    a_lin = jnp.where(speed > 0, safety * d0 / jnp.where(speed > 0, speed, 1.0), jnp.inf)
    a_lin = jnp.where(d0 > 0, a_lin, 0.0)
    a_ccd = safety * toi
    t_chk = jnp.minimum(a_ccd, t_max)
    t_eval = jnp.where(jnp.isfinite(t_chk), t_chk, 0.0)
    d_at = point_edge_distance_sq(p + t_eval * dp, e0 + t_eval * de0, e1 + t_eval * de1)
    ok = (~jnp.isfinite(t_chk)) | (d_at > 0)
    alpha = jnp.maximum(a_lin, jnp.where(ok, a_ccd, 0.0))
    return jnp.minimum(alpha, t_max)


def max_step_pairs(x, dx, pairs, mask, safety=0.9, t_max=jnp.inf):
    """min over valid pairs of :func:`pair_max_step` (vmapped).

    Args:
        x, dx: (N, 2) node positions and step direction.
        pairs: (C, 3) int node indices [point, e0, e1] (e.g. from :func:`candidate_pairs`).
        mask: (C,) bool, True for real pairs; padded slots are ignored.
        safety, t_max: as in :func:`pair_max_step`.

    Returns:
        () α; +inf (or t_max) when no valid pair bounds the step.
    """
    if isinstance(safety, numbers.Real) and not (0.0 < safety < 1.0):
        raise ValueError(f"safety must lie in (0, 1); got {safety}")
    xp, dxp = x[pairs], dx[pairs]
    alpha = jax.vmap(pair_max_step, in_axes=(0,) * 6 + (None, None))(
        xp[:, 0], dxp[:, 0], xp[:, 1], dxp[:, 1], xp[:, 2], dxp[:, 2], safety, t_max
    )
    return jnp.minimum(jnp.min(jnp.where(mask, alpha, jnp.inf), initial=jnp.inf), t_max)


def skin_max_step(x_b, dx_b, x_ref_b, skin):
    """Largest α with |x_b + t·dx_b − x_ref_b| < skin for all boundary nodes, t ∈ [0, α).

    Keeps the pairs that are NOT in a candidate list harmless: a list built at x_ref with
    radius r contains every pair closer than r there; while every boundary node stays within
    skin = (r − d̂)/2 of x_ref, an unlisted pair (point moves ≤ skin, each segment point ≤ skin)
    stays at distance ≥ r − 2·skin = d̂, so its barrier is inactive and it cannot cross. Cap
    the step by this and rebuild the list (outside jit) when the nodes approach the skin.

    Args:
        x_b, dx_b, x_ref_b: (n, 2) current positions, step direction, positions at the last
            list build, of the boundary nodes.
        skin: () radius of the allowed neighbourhood (length).

    Returns:
        () exact exit time (contact.wall_max_step of x_b − x_ref_b), +inf if none; 0 when
        some node is already at or beyond skin (a list built around another state: the
        circle-exit time would then be +inf or a re-entry time, i.e. no bound at all).
    """
    r = x_b - x_ref_b
    outside = jnp.any(jnp.sum(r * r, axis=-1) >= skin * skin)
    return jnp.where(outside, 0.0, wall_max_step(r, dx_b, skin))


# ----------------------------------------------------------------------------- broad phase


def _segment_distance_sq_np(p, a, b):
    """NumPy twin of point_edge_distance_sq, vectorised over leading axes."""
    u = b - a
    w = p - a
    len_sq = np.einsum("...i,...i->...", u, u)
    safe = np.where(len_sq > 0, len_sq, 1.0)
    s = np.where(len_sq > 0, np.einsum("...i,...i->...", w, u) / safe, 0.0)
    d_e0 = np.einsum("...i,...i->...", w, w)
    v = p - b
    d_e1 = np.einsum("...i,...i->...", v, v)
    d_line = (u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]) ** 2 / safe
    return np.where(s <= 0, d_e0, np.where(s >= 1, d_e1, d_line))


def candidate_pairs(x, boundary_nodes, boundary_edges, radius, capacity):
    """All non-adjacent (boundary node, boundary edge) pairs closer than radius (NumPy).

    Non-adjacent means the node is not an endpoint of the edge (IPC's rule; see the module
    doc for why next-but-one edges are kept). Broad phase: a uniform grid of cell size
    h = max(radius, median edge length); each edge is entered in the cells its box, grown by
    radius, overlaps; each node looks up its own cell. Narrow phase: the exact point–segment
    distance (same piecewise d² as :func:`point_edge_distance_sq`) < radius.

    Args:
        x: (N, 2) node positions (boundary_nodes / boundary_edges index into it).
        boundary_nodes: (n,) int, candidate points.
        boundary_edges: (m, 2) int, candidate edges.
        radius: search radius (> 0); ≥ d̂ + 2·skin when used with :func:`skin_max_step`.
        capacity: static number of slots (≥ 1).

    Returns:
        pairs: (capacity, 3) int32 [point, e0, e1] global node indices, real pairs first,
            ordered by (position in boundary_nodes, position in boundary_edges). Unused slots
            repeat the first real pair (or, if there is none, a node with a non-incident edge),
            so every slot is a well-formed triple.
        mask: (capacity,) bool, True on the real pairs.
        n_found: int, the number of pairs found (may exceed capacity).
        overflow: bool, n_found > capacity; only the first capacity pairs are kept: rebuild
            with a larger capacity (e.g. 2·n_found).
    """
    x = np.asarray(x, dtype=np.float64)
    nodes = np.asarray(boundary_nodes, dtype=np.int64).reshape(-1)
    edges = np.asarray(boundary_edges, dtype=np.int64)
    if x.ndim != 2 or x.shape[1] != 2:
        raise ValueError(f"x must have shape (N, 2); got {x.shape}")
    if edges.ndim != 2 or edges.shape[1] != 2 or edges.shape[0] == 0:
        raise ValueError(f"boundary_edges must have shape (m, 2) with m ≥ 1; got {edges.shape}")
    if nodes.size == 0:
        raise ValueError("boundary_nodes is empty")
    for name, idx in (("boundary_nodes", nodes), ("boundary_edges", edges)):
        if idx.min() < 0 or idx.max() >= x.shape[0]:
            raise ValueError(f"{name} must index into x (0..{x.shape[0] - 1})")
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be a positive finite number; got {radius}")
    if int(capacity) != capacity or capacity < 1:
        raise ValueError(f"capacity must be an integer ≥ 1; got {capacity}")
    capacity = int(capacity)

    P = x[nodes]
    A, B = x[edges[:, 0]], x[edges[:, 1]]
    lo = np.minimum(A, B) - radius
    hi = np.maximum(A, B) + radius
    h = max(float(radius), float(np.median(np.linalg.norm(B - A, axis=1))))
    origin = np.minimum(P.min(0), lo.min(0))
    pc = np.floor((P - origin) / h).astype(np.int64)
    c0 = np.floor((lo - origin) / h).astype(np.int64)
    c1 = np.floor((hi - origin) / h).astype(np.int64)
    ny = int(max(pc[:, 1].max(), c1[:, 1].max())) + 1

    # edge → every cell of its grown box
    nx_e, ny_e = c1[:, 0] - c0[:, 0] + 1, c1[:, 1] - c0[:, 1] + 1
    counts = nx_e * ny_e
    e_id = np.repeat(np.arange(len(edges)), counts)
    k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    cx = c0[e_id, 0] + k // ny_e[e_id]
    cy = c0[e_id, 1] + k % ny_e[e_id]
    e_key = cx * ny + cy
    order = np.argsort(e_key, kind="stable")
    e_key, e_id = e_key[order], e_id[order]

    # node → edges listed in its cell
    p_key = pc[:, 0] * ny + pc[:, 1]
    start = np.searchsorted(e_key, p_key, side="left")
    stop = np.searchsorted(e_key, p_key, side="right")
    n_cand = stop - start
    p_idx = np.repeat(np.arange(len(nodes)), n_cand)
    j = np.arange(n_cand.sum()) - np.repeat(np.cumsum(n_cand) - n_cand, n_cand)
    c_edge = e_id[np.repeat(start, n_cand) + j]

    pt = nodes[p_idx]
    keep = (pt != edges[c_edge, 0]) & (pt != edges[c_edge, 1])
    p_idx, c_edge = p_idx[keep], c_edge[keep]
    d_sq = _segment_distance_sq_np(P[p_idx], A[c_edge], B[c_edge])
    near = d_sq < radius * radius
    p_idx, c_edge = p_idx[near], c_edge[near]
    order = np.lexsort((c_edge, p_idx))
    p_idx, c_edge = p_idx[order], c_edge[order]

    found = np.stack([nodes[p_idx], edges[c_edge, 0], edges[c_edge, 1]], axis=1)
    n_found = int(found.shape[0])
    overflow = n_found > capacity
    n_keep = min(n_found, capacity)
    if n_found:
        filler = found[0]
    else:
        free = nodes[(nodes != edges[0, 0]) & (nodes != edges[0, 1])]
        filler = np.array([free[0] if free.size else edges[0, 0], edges[0, 0], edges[0, 1]])
    pairs = np.tile(filler, (capacity, 1))
    pairs[:n_keep] = found[:n_keep]
    mask = np.zeros(capacity, dtype=bool)
    mask[:n_keep] = True
    return pairs.astype(np.int32), mask, n_found, bool(overflow)
