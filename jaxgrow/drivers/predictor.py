"""The predictor of a load step: the tangent (or secant) extrapolation of the last state,
pulled back inside the feasible set.

    dy = t·(g_try − g)            t = dy/dg at the last state (or, where t is not finite,
                                   the secant of the last two states; 0 with no previous one)
    dy ← clip(y, dy)              outer nodes close at most half their gap to the wall
    y_pred = y + min(1, f·α)·dy   α = max_step(y, dy), f = ``step_fraction``

Written with jnp operations only, so one function serves every driver: run eagerly by
:func:`~jaxgrow.drivers.grow.grow` (whose step bound walks candidate lists in Python) and
traced inside the batched, vmapped step of the sweeps.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax.numpy as jnp

from ..contact import clip_to_wall

__all__ = ["PredictorOptions", "predict", "clip_outer_step"]


@dataclasses.dataclass(frozen=True)
class PredictorOptions:
    """Attributes:
        step_fraction: the predictor goes at most this fraction of the way to the first
            contact, inversion or wall touch along it (a predictor on the boundary of the
            feasible set leaves Newton no room).
        wall_fraction: largest fraction of its gap to the wall an outer node may close.
    """

    step_fraction: float = 0.9
    wall_fraction: float = 0.5


PREDICTOR = PredictorOptions()


def clip_outer_step(outer_nodes, y, dy, X, wall_radius,
                    fraction: float = PREDICTOR.wall_fraction):
    """dy (2N,) with the steps of the outer nodes pulled back radially so that none closes
    more than ``fraction`` (default ``PredictorOptions.wall_fraction``) of its gap to the wall (:func:`jaxgrow.contact.clip_to_wall`); the
    interior keeps its step (scaling the whole predictor would undo its relaxation)."""
    x = X + y.reshape(-1, 2)
    d = dy.reshape(-1, 2)
    on = outer_nodes
    return d.at[on].set(clip_to_wall(x[on], d[on], wall_radius, fraction)).ravel()


def predict(y_cur, tangent, g, g_try, y_prev, g_prev, has_prev, *,
            clip: Callable, max_step: Callable, options: PredictorOptions = PREDICTOR):
    """y_pred (2N,) at g_try from the state y_cur (2N,) at g (see the module doc).

    Args:
        tangent: (2N,) dy/dg at y_cur; y_prev, g_prev: the previous state (used where
            ``has_prev``; any array of the right shape otherwise).
        clip: (y, dy) -> dy pulled back at the wall; max_step: (y, dy) -> α (the straight
            path y + a·dy, a ∈ [0, α), crosses no barrier).
    """
    dy = tangent * (g_try - g)
    secant = (y_cur - y_prev) * ((g_try - g) / jnp.where(has_prev, g - g_prev, 1.0))
    dy = jnp.where(jnp.all(jnp.isfinite(dy)), dy, jnp.where(has_prev, secant, 0.0))
    d = clip(y_cur, dy)
    a = max_step(y_cur, d)
    return y_cur + jnp.minimum(1.0, options.step_fraction * a) * d
