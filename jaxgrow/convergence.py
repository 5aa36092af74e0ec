"""Convergence of a quantity under mesh refinement: observed order, Richardson extrapolation
and an error estimate (the grid convergence index).

For a quantity q computed on meshes refined by a constant ratio r (cell size h, h/r, h/r², …)
that converges as q(h) = q∞ + c h^p, the last three values q₁, q₂, q₃ (coarse to fine) give

    p̂ = ln((q₂ − q₁)/(q₃ − q₂)) / ln r                       (observed order)
    q∞ ≈ q₃ + (q₃ − q₂)/(r^p̂ − 1)                           (Richardson extrapolation)
    e = F_s |q₃ − q∞|,  F_s = 1.25                           (error estimate)

e is Roache's grid convergence index of the finest mesh: a conservative band, |q₃ − q_exact|
≤ e in the asymptotic range, which also holds the extrapolated value. Both are only
meaningful when the differences keep one sign and shrink; otherwise (:class:`Verdict`) no
value is extrapolated and the reason says why. Two meshes give no order and no estimate.
"""

from __future__ import annotations

import dataclasses
import enum
import math

__all__ = ["Verdict", "Extrapolation", "richardson", "SAFETY_FACTOR"]

#: Roache's factor of safety for a three-mesh study with an observed order
SAFETY_FACTOR = 1.25


class Verdict(enum.Enum):
    """How a mesh sequence converges; each member carries its message."""

    CONVERGING = "the differences keep one sign and shrink"
    TOO_FEW = "fewer than three values: no observed order"
    MISSING = "a level gave no value"
    OSCILLATING = "the differences change sign: not in the asymptotic range"
    NOT_SHRINKING = "the differences do not shrink: not in the asymptotic range"
    EXACT = "the last two values are equal"

    @property
    def message(self) -> str:
        return self.value


@dataclasses.dataclass(frozen=True)
class Extrapolation:
    """Result of :func:`richardson`. ``value``: the extrapolated q∞; ``error``: the error
    estimate e (same units as q); ``order``: the observed order p̂; all None unless
    ``verdict`` is CONVERGING (or EXACT: value = the last value, error 0, order None)."""

    values: tuple
    ratio: float
    verdict: Verdict
    value: float | None = None
    error: float | None = None
    order: float | None = None

    def summary(self) -> dict:
        return {"values": list(self.values), "ratio": self.ratio, "extrapolated": self.value,
                "error_estimate": self.error, "observed_order": self.order,
                "verdict": self.verdict.name.lower(), "message": self.verdict.message}


def richardson(values, ratio: float = 2.0, safety: float = SAFETY_FACTOR) -> Extrapolation:
    """Observed order, extrapolated value and error estimate of the last three of ``values``
    (coarse to fine, each mesh finer by ``ratio`` > 1 in cell size); see the module doc.

    values: sequence of floats or None (a level that gave no value)."""
    if not ratio > 1.0:
        raise ValueError(f"ratio must exceed 1; got {ratio}")
    vals = tuple(None if v is None else float(v) for v in values)
    if len(vals) < 3:
        return Extrapolation(vals, ratio, Verdict.TOO_FEW)
    q1, q2, q3 = vals[-3:]
    if any(v is None or not math.isfinite(v) for v in (q1, q2, q3)):
        return Extrapolation(vals, ratio, Verdict.MISSING)
    d1, d2 = q2 - q1, q3 - q2
    if d2 == 0.0:
        return Extrapolation(vals, ratio, Verdict.EXACT, value=q3, error=0.0)
    if d1 * d2 < 0.0:
        return Extrapolation(vals, ratio, Verdict.OSCILLATING)
    if abs(d2) >= abs(d1):
        return Extrapolation(vals, ratio, Verdict.NOT_SHRINKING)
    p = math.log(d1 / d2) / math.log(ratio)
    q_inf = q3 + d2 / (ratio ** p - 1.0)
    return Extrapolation(vals, ratio, Verdict.CONVERGING, value=q_inf,
                         error=safety * abs(q3 - q_inf), order=p)
