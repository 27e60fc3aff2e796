"""The robust scale's median."""

from __future__ import annotations

import numpy as np
import pytest

from kctrack.solver.robust import masked_median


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


@pytest.mark.parametrize("loss", ["cauchy", "huber", "none"])
def test_irls_weights_are_the_losss_derivative_over_the_residual(loss):
    from kctrack.solver.robust import robust_cost, robust_weights

    e = np.linspace(0.01, 30.0, 200)
    c = 2.0
    h = 1e-6
    rho = np.array([robust_cost(np.array([x]), c, loss, np.ones(1)) for x in e])
    drho = np.array(
        [
            (robust_cost(np.array([x + h]), c, loss, np.ones(1))
             - robust_cost(np.array([x - h]), c, loss, np.ones(1))) / (2 * h)
            for x in e
        ]
    )  # fmt: skip
    np.testing.assert_allclose(robust_weights(e, c, loss), drho / e, rtol=1e-5, atol=1e-9)
    small = e < 0.05
    np.testing.assert_allclose(rho[small], 0.5 * e[small] ** 2, rtol=1e-3)  # e^2 / 2 near 0
    if loss == "cauchy":  # redescending: a junk residual's pull falls off as 1/e
        assert robust_weights(np.array([100.0]), c, loss)[0] * 100.0 < 0.05


def test_robust_cost_weighs_each_residual():
    from kctrack.solver.robust import robust_cost

    e = np.array([1.0, 2.0])
    assert robust_cost(e, 3.0, "none", np.array([1.0, 0.0])) == pytest.approx(0.5)
    assert robust_cost(e, 3.0, "none", np.array([0.0, 2.0])) == pytest.approx(4.0)
