"""The robust scale's median."""

from __future__ import annotations

import numpy as np
import pytest

from kctrack.tracking.robust import masked_median


@pytest.mark.parametrize("n", [1, 2, 7, 7741])
def test_masked_median_equals_numpys_median_of_the_kept_values(n):
    rng = np.random.default_rng(n)
    values = rng.rayleigh(size=n)
    mask = rng.random(n) > 0.3
    mask[0] = True
    assert masked_median(values, mask) == np.median(values[mask])


def test_masked_median_of_nothing_is_nan():
    assert np.isnan(masked_median(np.ones(4), np.zeros(4, bool)))
    assert np.isnan(masked_median(np.zeros(0), np.zeros(0, bool)))
