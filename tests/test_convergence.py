"""jaxgrow.convergence: observed order, Richardson extrapolation, grid convergence index."""

import math

import pytest

from jaxgrow.convergence import SAFETY_FACTOR, Verdict, richardson


@pytest.mark.parametrize("p, ratio", [(1.0, 2.0), (0.44, 2.0), (2.0, 1.5)])
def test_a_power_law_sequence_is_extrapolated_to_its_limit(p, ratio):
    """q(h) = q∞ + c h^p on h = 1, 1/r, 1/r², 1/r³: the last three give p and q∞ exactly (to
    round-off), and the estimate is F_s times the distance of the finest value from q∞."""
    q_inf, c = 1.125, 0.03
    qs = [q_inf + c * ratio ** (-k * p) for k in range(4)]
    ex = richardson(qs, ratio)
    assert ex.verdict is Verdict.CONVERGING
    assert ex.order == pytest.approx(p, rel=1e-9)
    assert ex.value == pytest.approx(q_inf, abs=1e-12)
    assert ex.error == pytest.approx(SAFETY_FACTOR * c * ratio ** (-3 * p), rel=1e-8)
    assert abs(qs[-1] - q_inf) <= ex.error  # the band holds the finest value's true error


def test_a_sequence_converging_from_below_extrapolates_below():
    ex = richardson([1.0, 1.5, 1.75])
    assert ex.order == pytest.approx(1.0) and ex.value == pytest.approx(2.0)
    assert ex.error == pytest.approx(SAFETY_FACTOR * 0.25)


@pytest.mark.parametrize("values, verdict", [
    ([1.2, 1.1], Verdict.TOO_FEW),
    ([1.2, None, 1.1], Verdict.MISSING),
    ([1.2, math.nan, 1.1], Verdict.MISSING),
    ([1.2, 1.1, 1.15], Verdict.OSCILLATING),
    ([1.2, 1.15, 1.05], Verdict.NOT_SHRINKING),
])
def test_outside_the_asymptotic_range_nothing_is_extrapolated(values, verdict):
    ex = richardson(values)
    assert ex.verdict is verdict and ex.value is None and ex.error is None
    assert ex.summary()["message"] == verdict.message and ex.summary()["extrapolated"] is None


def test_equal_last_values_are_their_own_limit():
    ex = richardson([1.3, 1.2, 1.2])
    assert ex.verdict is Verdict.EXACT and ex.value == 1.2 and ex.error == 0.0


def test_a_ratio_of_one_is_refused():
    with pytest.raises(ValueError, match="ratio must exceed 1"):
        richardson([1.0, 1.1, 1.2], ratio=1.0)
