"""jaxgrow.folds against profiles whose modes, folds and depths are known in closed form."""

import numpy as np
import pytest

from jaxgrow import folds

AB = 0.7
H = 1.0 - AB


def _ring(radius_of_theta, n=240):
    """Reference ring of radius A (the inner surface, in loop order) and the displacement that
    maps it onto r(Θ)."""
    th = 2 * np.pi * np.arange(n) / n
    nodes = AB * np.stack([np.cos(th), np.sin(th)], 1)
    r = radius_of_theta(th)
    x = r[:, None] * np.stack([np.cos(th), np.sin(th)], 1)
    return nodes, np.arange(n), x - nodes


@pytest.mark.parametrize("mode", [3, 9, 17])
def test_sinusoid_gives_its_mode_amplitude_and_fold_count(mode):
    a = 0.05 * H
    nodes, inner, u = _ring(lambda t: 0.6 + a * np.cos(mode * t))
    s = folds.fold_shape(nodes, inner, u, AB)
    assert s.mode == mode
    assert s.amplitude == pytest.approx(0.05, rel=1e-10)
    assert s.depth == pytest.approx(0.05, rel=1e-10)  # r̄ − r_min = a
    assert s.folds == mode and s.deep_folds == mode


def test_translation_is_not_a_fold_mode():
    """A shift of the whole ring (mode 1) beside a small mode 5: the dominant mode is 5."""
    nodes, inner, u = _ring(lambda t: 0.6 + 0.01 * np.cos(t) + 0.002 * np.cos(5 * t))
    assert folds.fold_shape(nodes, inner, u, AB).mode == 5


def test_period_doubled_profile_halves_the_deep_folds():
    """Eight ridges, every other one half as deep: eight folds at a quarter of the deepest
    depth below the mean radius, four at half of it; against the eight equal ridges before,
    that is period doubling."""
    def r(t):
        ridges = np.maximum(0, np.cos(8 * t)) ** 2  # eight ridges into the lumen
        alternate = np.where(np.cos(4 * t) > 0, 1.0, 0.5)  # every other one shallower
        return 0.6 - 0.02 * ridges * alternate
    nodes, inner, u = _ring(r, n=480)
    s = folds.fold_shape(nodes, inner, u, AB)
    assert (s.folds, s.deep_folds) == (8, 4)
    flat = folds.fold_shape(*_ring(lambda t: 0.6 - 0.02 * np.maximum(0, np.cos(8 * t)) ** 2,
                                   n=480), AB)
    g = [1.0, 1.1, 1.2, 1.3]
    assert folds.period_doubling(g, [flat, flat, s, s], 0) == 1.2
    assert folds.period_doubling(g, [flat, flat, flat, flat], 0) is None
    # a passing localization (halved, then back) or one state only is not period doubling
    assert folds.period_doubling(g, [flat, s, flat, flat], 0) is None
    assert folds.period_doubling(g, [flat, flat, flat, s], 0) is None


def test_wrinkle_event_is_the_first_finite_amplitude_before_a_crease():
    small, big = (folds.FoldShape(9, amp, amp, 9, 9) for amp in (0.001, 0.05))
    g = [1.0, 1.01, 1.02]
    assert folds.wrinkle_event(g, [small, big, big]) == (1.01, 1)
    assert folds.wrinkle_event(g, [small, small, small]) == (None, None)
    # relative to the grown thickness: an amplitude of 0.05 h is 0.02 g h at g = 2.5
    at = folds.FoldShape(9, 0.05, 0.05, 9, 9)
    assert folds.wrinkle_event([2.4, 2.6], [at, at]) == (2.4, 0)
    assert folds.wrinkle_event([2.6], [at]) == (None, None)
    # the surface creased at 1.01, before the amplitude was reached: no wrinkle
    assert folds.wrinkle_event(g, [small, big, big], crease_g=1.01) == (None, None)
    assert folds.wrinkle_event(g, [small, big, big], crease_g=1.02) == (1.01, 1)
