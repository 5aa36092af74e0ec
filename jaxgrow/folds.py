"""The shape of a folded inner surface: its dominant mode, fold count and period doubling.

The deformed inner surface is read as its radius r_k = |x_k| at the inner nodes in loop order
(reference angles Θ_k = 2πk/n, the tube's centre at the origin: the wall holds it there).
Lengths are relative to the reference wall thickness h = 1 − A/B.

- **Dominant mode** n*: the largest amplitude |c_n| of r(Θ) − r̄ over n ≥ 2 (n = 1 is a shift
  of the tube), with c_n = (2/n_θ) Σ_k r_k e^{−inΘ_k} so that r = r̄ + a cos nΘ has |c_n| = a.
- **Folds**: the ridges that stand into the lumen, the minima of r. On the profile low-passed to
  modes n ≤ n_θ/4 (node-scale noise removed), a fold is a maximal run of nodes (around the
  loop) with r < r̄ − f·(r̄ − r_min); ``folds`` counts them at f = ¼, ``deep_folds`` at f = ½
  (the folds at least half as deep as the deepest). For a sinusoid of mode n both are n.
- **Period doubling** (:func:`period_doubling`): every other fold deepens while its neighbours
  flatten, so the deep folds fall to about half of the wrinkle's mode number, and stay there.

Wrinkling (:func:`wrinkle_event`) is the first state whose dominant mode has an amplitude of
``threshold``·g·h (g·h the grown thickness, so that an imperfection that only grows with the
tube, as in a free expansion, is not a wrinkle) before the surface has creased: a smooth
periodic folding of finite amplitude.
A surface that creases first (a single localized fold, the lumen angle below 90° at one node)
has no wrinkle event.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["FoldShape", "fold_shape", "wrinkle_event", "period_doubling", "WRINKLE_AMPLITUDE",
           "DOUBLING_FRACTION"]

#: dominant-mode amplitude (relative to the grown thickness g·h) that marks a wrinkle
WRINKLE_AMPLITUDE = 0.02
#: period doubling: the deep folds are at most this fraction of the wrinkle's fold count
DOUBLING_FRACTION = 0.6


@dataclasses.dataclass(frozen=True)
class FoldShape:
    """The inner surface of one state (the module doc).

    Attributes:
        mode: dominant mode n* ≥ 2.
        amplitude: |c_{n*}| / h.
        depth: (r̄ − r_min) / h, the deepest fold's depth below the mean radius.
        folds, deep_folds: fold counts at a quarter and at half the deepest depth.
    """

    mode: int
    amplitude: float
    depth: float
    folds: int
    deep_folds: int

    def describe(self) -> dict:
        return dataclasses.asdict(self)


def _runs_below(r, level) -> int:
    """Maximal runs of consecutive nodes (around the closed loop) with r < level."""
    below = r < level
    if below.all():
        return 1
    starts = below & ~np.roll(below, 1)
    return int(starts.sum())


def fold_shape(nodes, inner_nodes, u, ab: float) -> FoldShape:
    """:class:`FoldShape` of a state. nodes (N, 2) reference positions (units of B);
    inner_nodes (n_θ,) the inner surface in loop order; u (N, 2) or (2N,) displacement;
    ab = A/B (h = 1 − A/B)."""
    nodes = np.asarray(nodes, float)
    x = nodes + np.asarray(u, float).reshape(-1, 2)
    r = np.linalg.norm(x[np.asarray(inner_nodes)], axis=1)
    h, n = 1.0 - ab, r.size
    c = np.fft.rfft(r - r.mean()) * (2.0 / n)
    amp = np.abs(c)
    amp[:2] = 0.0
    mode = int(np.argmax(amp))
    c[n // 4 + 1:] = 0.0
    smooth = r.mean() + np.fft.irfft(c * (n / 2.0), n) if n > 8 else r
    depth = float(smooth.mean() - smooth.min())
    if depth <= 0.0:
        return FoldShape(mode, float(amp[mode] / h), 0.0, 0, 0)
    m = smooth.mean()
    return FoldShape(mode, float(amp[mode] / h), depth / h, _runs_below(smooth, m - 0.25 * depth),
                     _runs_below(smooth, m - 0.5 * depth))


def wrinkle_event(g, shapes, crease_g=None, threshold: float = WRINKLE_AMPLITUDE):
    """(g, index) of the first state whose dominant-mode amplitude reaches ``threshold``·g·h,
    if that comes before the crease (``crease_g``, None: none); else (None, None).
    g (n,) growth ratios; shapes (n,) :class:`FoldShape`."""
    for k, (gk, s) in enumerate(zip(g, shapes)):
        if crease_g is not None and gk >= crease_g:
            return None, None
        if s.amplitude >= threshold * gk:
            return float(gk), k
    return None, None


def period_doubling(g, shapes, start: int, fraction: float = DOUBLING_FRACTION):
    """g of the state after ``start`` (the wrinkle's index) from which on every state, at
    least two, has deep folds numbering at most ``fraction`` times the wrinkle's dominant mode
    (a secondary bifurcation that stays, not a passing localization while the folds
    rearrange); None where not seen, or where that mode is below 4 (too few folds to halve)."""
    n0 = shapes[start].mode
    if n0 < 4:
        return None
    halved = [0 < s.deep_folds <= fraction * n0 for s in shapes[start + 1:]]
    k = len(halved)
    while k > 0 and halved[k - 1]:
        k -= 1
    return float(g[start + 1 + k]) if len(halved) - k >= 2 else None
