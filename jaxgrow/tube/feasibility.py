"""Where a Newton step may go: step bounds, curved line-search paths and the rigid rotation.

Every function is pure (``topo`` is the static :class:`~jaxgrow.tube.params.TubeTopology`)
and works on flat states y (2N,) and directions p (2N,), units of B.

Rigid motions: rotation about the wall centre is an exact symmetry (frictionless circular
wall, frame-invariant material), so the Hessian is singular along the rotation generator
t = (−x₂, x₁). Each Newton step has its component along t removed; since E is rotation
invariant, ∇E ⟂ t, so this changes neither the equations nor the first-order decrease.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from ..contact import (clip_to_wall, inversion_max_step, polar_step, wall_max_step,
                       wall_max_step_polar)
from .params import TubeParams, TubeTopology

__all__ = ["FeasibilityOptions", "rotation_generator", "project_out", "project_rotation",
           "project_rigid",
           "max_step", "retract", "retract_clipped", "newton_max_step",
           "newton_max_step_clipped", "initial_displacement"]


@dataclasses.dataclass(frozen=True)
class FeasibilityOptions:
    """Attributes:
        wall_close_fraction: largest fraction of its gap to the wall an outer node may close
            in one Newton step along :func:`retract_clipped` (the quadratic model misses the
            barrier's singularity, so unclipped steps drive pressed nodes past the wall).
    """

    wall_close_fraction: float = 0.9


FEASIBILITY = FeasibilityOptions()


def rotation_generator(y, X):
    """t = (−x₂, x₁) flattened (2N,), x = X + y: the infinitesimal rotation about the origin."""
    x = X + y.reshape(-1, 2)
    return jnp.stack([-x[:, 1], x[:, 0]], axis=1).ravel()


def project_out(v, t):
    """v with its component along t removed."""
    return v - (jnp.vdot(v, t) / jnp.vdot(t, t)) * t


def project_rotation(y, p, params: TubeParams):
    """p with its component along the rigid rotation at y removed."""
    return project_out(p, rotation_generator(y, params.X))


def project_rigid(y, p, params: TubeParams, translation: bool = False):
    """p with its rigid-rotation component removed, and with ``translation`` its rigid
    translations too (a body no wall holds: its mean nodal step is zero, then the rotation
    about the centroid is projected out)."""
    if not translation:
        return project_rotation(y, p, params)
    q = p.reshape(-1, 2)
    r = rotation_generator(y, params.X).reshape(-1, 2)
    return project_out((q - q.mean(axis=0)).ravel(), (r - r.mean(axis=0)).ravel())


def max_step(topo: TubeTopology, y, p, params: TubeParams):
    """Largest α such that y + αp keeps every element un-inverted and every node inside."""
    x = params.X + y.reshape(-1, 2)
    dx = p.reshape(-1, 2)
    a_wall = wall_max_step(x[topo.outer_nodes], dx[topo.outer_nodes], params.wall_radius)
    a_inv = inversion_max_step(x, dx, topo.triangles)
    return jnp.minimum(a_wall, a_inv)


def retract(topo: TubeTopology, y, p, alpha, params: TubeParams):
    """Newton's line-search path: y + αp, except that outer nodes move on polar paths about
    the wall centre (:func:`jaxgrow.contact.polar_step`), so that a node pressed onto the wall
    can slide along it; the tangent at α = 0 is p."""
    x = params.X + y.reshape(-1, 2)
    d = p.reshape(-1, 2)
    on = topo.outer_nodes
    x_new = (x + alpha * d).at[on].set(polar_step(x[on], d[on], alpha))
    return (x_new - params.X).ravel()


def retract_clipped(topo: TubeTopology, y, p, alpha, params: TubeParams,
                    options: FeasibilityOptions = FEASIBILITY):
    """:func:`retract`, except that an outer node closes at most the fraction
    ``options.wall_close_fraction`` f of its gap to the wall in one step: its radius is capped
    at r + f·(Rc − r) (a projected path; Newton then uses the projected Armijo rule,
    ``NewtonProblem.clipped``), so the nodes the bulk pushes onto the wall are held back while
    every other node takes its full step."""
    x = params.X + y.reshape(-1, 2)
    d = p.reshape(-1, 2)
    on = topo.outer_nodes
    xo = polar_step(x[on], d[on], alpha)
    xo = x[on] + clip_to_wall(x[on], xo - x[on], params.wall_radius,
                              options.wall_close_fraction)
    x_new = (x + alpha * d).at[on].set(xo)
    return (x_new - params.X).ravel()


def newton_max_step_clipped(topo: TubeTopology, y, p, params: TubeParams):
    """Step bound along :func:`retract_clipped`'s path: the inversion bound only (the path
    never reaches the wall)."""
    x = params.X + y.reshape(-1, 2)
    return inversion_max_step(x, p.reshape(-1, 2), topo.triangles)


def newton_max_step(topo: TubeTopology, y, p, params: TubeParams):
    """Step bound along :func:`retract`'s path: exact for the wall; the inversion bound is
    that of the straight step (the energy is +inf for an inverted element, so a trial point
    past it is rejected by the line search anyway)."""
    x = params.X + y.reshape(-1, 2)
    dx = p.reshape(-1, 2)
    a_wall = wall_max_step_polar(x[topo.outer_nodes], dx[topo.outer_nodes], params.wall_radius)
    return jnp.minimum(a_wall, inversion_max_step(x, dx, topo.triangles))


def initial_displacement(topo: TubeTopology, params: TubeParams):
    """Start point at g = 1: u = 0, shrunk uniformly if needed so that every outer node lies
    at least d̂/2 inside the wall (the barrier is infinite on the wall itself)."""
    r_out = jnp.max(jnp.linalg.norm(params.X[topo.outer_nodes], axis=1))
    target = params.wall_radius - 0.5 * params.dhat
    s = jnp.minimum(1.0, target / r_out)
    return ((s - 1.0) * params.X).ravel()
