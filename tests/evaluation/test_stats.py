"""Wilson intervals and the omni/best aggregates against known answers."""

from __future__ import annotations

import numpy as np
import pytest

from fgcore.evaluation.stats import binomial_rate, mean_of_rates, wilson


def test_wilson_known_values():
    # Reference values: Wilson 95% for 8/10 is (0.4902, 0.9433); for 0/10, (0, 0.2775).
    lo, hi = wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    assert wilson(0, 0) == (0.0, 1.0)


def test_wilson_bounds_are_exact_at_zero_and_all_successes():
    for n in range(1, 200):
        assert wilson(n, n)[1] == 1.0 and wilson(0, n)[0] == 0.0
        lo, hi = wilson(n, n)
        assert lo <= 1.0 <= hi  # the rate lies inside its own interval
        assert 0.0 < wilson(1, n + 1)[0] and wilson(n, n + 1)[1] < 1.0


def test_wilson_narrows_with_n():
    widths = [np.subtract(*wilson(k // 2, k)[::-1]) for k in (10, 100, 1000)]
    assert widths[0] > widths[1] > widths[2]


def test_mean_of_rates():
    r = mean_of_rates(np.array([9, 5, 0]), np.array([10, 10, 0]))
    assert r.value == pytest.approx(0.7) and r.n == 2 and r.lo < 0.7 < r.hi
    one = mean_of_rates(np.array([8]), np.array([10]))
    assert (one.lo, one.hi) == pytest.approx(wilson(8, 10))
    assert np.isnan(mean_of_rates(np.array([0]), np.array([0])).value)
    assert binomial_rate(3, 4).value == 0.75


def test_empty_objects_count_as_zero_when_asked():
    r = mean_of_rates(np.array([10, 0]), np.array([10, 0]), empty_as_zero=True)
    assert r.value == pytest.approx(0.5) and r.n == 2
    assert mean_of_rates(np.array([10, 0]), np.array([10, 0])).value == pytest.approx(1.0)
