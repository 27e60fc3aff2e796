"""kctrack.solver.levenberg_marquardt: the damped step over stacked unknowns."""

from __future__ import annotations

import numpy as np
import pytest

from kctrack.solver.levenberg_marquardt import MIN_DAMPING, TRIES, Damping, damped_step


def rosenbrock(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Cost, Gauss-Newton matrix and right-hand side of the residuals (1 - x0, 10 (x1 - x0^2))."""
    r = np.array([1.0 - x[0], 10.0 * (x[1] - x[0] ** 2)])
    J = np.array([[-1.0, 0.0], [-20.0 * x[0], 10.0]])
    return 0.5 * float(r @ r), J.T @ J, -J.T @ r


def test_the_steps_lower_the_cost_to_the_minimum():
    """Each kept step costs no more than the state before it; the loop ends at (1, 1)."""
    x, damping = np.array([-1.2, 1.0]), Damping()
    for _ in range(100):
        cost, A, b = rosenbrock(x)
        kept = damped_step(A, b, cost, lambda d, x=x: (x + d, rosenbrock(x + d)[0]), damping)
        if kept is None:
            break
        assert kept.cost <= cost
        np.testing.assert_array_equal(kept.state, x + kept.delta)
        x = kept.state
    np.testing.assert_allclose(x, [1.0, 1.0], atol=1e-8)


def test_no_step_that_lowers_the_cost_means_converged():
    """Where every step raises the cost the damping grows tenfold per try, and None says so."""
    damping = Damping(mu=1e-3)
    A, b = np.eye(2), np.ones(2)
    assert damped_step(A, b, 0.0, lambda d: (d, 1.0), damping) is None
    assert damping.mu == pytest.approx(1e-3 * 10.0**TRIES)


def test_a_kept_step_lowers_the_damping_to_its_floor():
    damping = Damping(mu=1e-8)
    A, b = np.eye(2), np.ones(2)
    kept = damped_step(A, b, 1.0, lambda d: (d, 0.5), damping)
    assert kept is not None and damping.mu == MIN_DAMPING
    # the undamped system's step, but for the ridge and the damping
    np.testing.assert_allclose(kept.delta, np.ones(2), rtol=1e-7)
