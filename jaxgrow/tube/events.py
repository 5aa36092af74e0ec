"""Events of a growth path and its phase: lumen angles and area, crease, crease contact,
detachment and lumen closure, read from the per-state records of a self-contact path.

Units: lengths in B, areas in B², angles in degrees.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from .contact import Boundary, ContactData, pair_distances

__all__ = ["lumen_angles_deg", "lumen_area", "phase_of", "path_events", "contact_record",
           "DETACH_THRESHOLD"]


def lumen_angles_deg(x, loop):
    """(n,) lumen-side angle (degrees) at each inner-surface node: the angle between its two
    boundary edges measured on the lumen side (180° − 360°/n on the reference circle; it falls
    toward 0 at the tip of a crease). x (N, 2) positions; loop (n, 3) node, previous, next
    (:meth:`AnnulusMesh.inner_loop`). NumPy or JAX arrays (jnp, so it jits and vmaps)."""
    n, p, q = x[loop[:, 0]], x[loop[:, 1]], x[loop[:, 2]]
    a, b = p - n, q - n
    cross = b[:, 0] * a[:, 1] - b[:, 1] * a[:, 0]
    return jnp.degrees(jnp.mod(jnp.arctan2(cross, jnp.sum(a * b, 1)), 2 * jnp.pi))


def lumen_area(x, loop):
    """Area enclosed by the inner surface (shoelace over the ordered loop of
    :meth:`AnnulusMesh.inner_loop`), units of B². x (N, 2); loop (n, 3)."""
    p, q = x[loop[:, 0]], x[loop[:, 2]]
    return 0.5 * jnp.abs(jnp.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))


def phase_of(crease, detach) -> str:
    """The morphology from the g of the first crease and of detachment (None: not seen):
    "none", "crease", "detach", "crease-then-detach" or "detach-then-crease"."""
    if crease is None and detach is None:
        return "none"
    if detach is None:
        return "crease"
    if crease is None:
        return "detach"
    return "crease-then-detach" if crease <= detach else "detach-then-crease"


def _left_wall(max_gap, threshold):
    """Per state: off the wall (largest gap above threshold) after an earlier state on it."""
    on = max_gap <= threshold
    was_on = np.concatenate([[False], np.cumsum(on)[:-1] > 0])
    return (~on) & was_on


#: an outer node farther than this times the tube's thickness g₀h from the wall has left it
DETACH_THRESHOLD = 0.01


def path_events(g, records, ab: float, detach_threshold: float = DETACH_THRESHOLD,
                closure_fraction: float = 0.01, crease_angle_deg: float = 90.0,
                g_contact: float = 1.0):
    """Events of a growth path (g of first occurrence, or None) and its phase.

    Args:
        g: (n,) growth ratios of the accepted states, increasing.
        records: per-state lists ``min_groove_angle_deg``, ``active_inner_contacts``,
            ``max_wall_gap`` (units of B) and ``lumen_area`` (units of B²), as
            :func:`contact_record` makes them.
        ab: A/B of the reference tube (h = 1 − A/B, reference lumen area πA²).
        g_contact: g₀ = 1 + δ/B, the growth at which the stress-free tube reaches the wall;
            lengths are measured on the tube as it reaches the wall (thickness g₀h, lumen
            area πg₀²A²), so the events of a tube with a gap are comparable with g₀ times
            those without.

    crease: the inner surface has folded: at some node the lumen angle between its two
    edges (:func:`lumen_angles_deg`) is below ``crease_angle_deg`` (90°). On the
    default mesh this angle falls from ~130° to ~45° within one step when the crease snaps
    in, so any threshold between 60° and 110° gives the same g to within that step.
    crease_contact: an inner-surface node within d̂_s of a non-adjacent inner-surface edge
    (the crease's flanks have closed onto each other; on a P1 mesh this happens later than
    the fold, as the flanks close gradually). detach: some outer node farther than
    ``detach_threshold``·g₀h from the wall after the tube has been on the wall (every outer
    node within that distance) at an earlier state, so the free growth of a tube with a gap
    is not counted. lumen_closed: lumen area below
    ``closure_fraction`` of πg₀²A². The phase (:func:`phase_of`) uses
    crease and detach.
    """
    g = np.asarray(g, float)
    h = (1.0 - ab) * g_contact
    if g.size == 0:  # a path that failed before its first state: nothing was seen
        ev = dict.fromkeys(("crease", "crease_contact", "detach", "lumen_closed"))
        return ev, phase_of(None, None)

    def first(flags):
        flags = np.asarray(flags)
        return float(g[np.argmax(flags)]) if flags.any() else None

    ev = {
        "crease": first(np.asarray(records["min_groove_angle_deg"]) < crease_angle_deg),
        "crease_contact": first(np.asarray(records["active_inner_contacts"]) > 0),
        "detach": first(_left_wall(np.asarray(records["max_wall_gap"]), detach_threshold * h)),
        "lumen_closed": first(np.asarray(records["lumen_area"])
                              < closure_fraction * math.pi * (g_contact * ab)**2),
    }
    return ev, phase_of(ev["crease"], ev["detach"])


def contact_record(boundary: Boundary, outer_nodes, x, wall_radius: float, contact: ContactData,
                   dhat: float) -> dict:
    """The per-state records of a self-contact path at positions x (N, 2) (NumPy): counts of
    active pairs (closer than d̂_s) by surface, the smallest pair distance, the largest wall
    gap, the lumen area and the smallest lumen angle."""
    d = pair_distances(x, contact)
    pr = np.asarray(contact.pairs)
    inner_pt = boundary.is_inner[pr[:, 0]]
    inner_edge = boundary.is_inner[pr[:, 1]] & boundary.is_inner[pr[:, 2]]
    active = np.nan_to_num(d, nan=np.inf) < dhat
    area = float(lumen_area(x, boundary.inner_loop))
    gap = float(wall_radius) - np.linalg.norm(x[np.asarray(outer_nodes)], axis=1)
    return {
        "active_inner_contacts": int(np.sum(active & inner_pt & inner_edge)),
        "active_outer_contacts": int(np.sum(active & ~inner_pt & ~inner_edge)),
        "active_inner_outer_contacts": int(np.sum(active & (inner_pt != inner_edge))),
        "min_contact_distance": float(np.nanmin(d)) if np.any(np.isfinite(d)) else None,
        "max_wall_gap": float(np.max(gap)),
        "lumen_area": float(area),
        "min_groove_angle_deg": float(np.min(np.asarray(lumen_angles_deg(x, boundary.inner_loop)))),
    }
