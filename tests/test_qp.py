"""The refinement QP: built separately from its solution, checked against closed forms."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from kctrack.solver.qp import INFINITY, StepSolver, build_step_qp


def random_problem(n: int, seed: int):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3 * n, n)) * rng.uniform(0.01, 100.0, n)  # badly scaled units
    return A.T @ A, A.T @ rng.normal(size=3 * n)


def test_build_step_qp_boxes_and_pins():
    H, g = random_problem(5, 0)
    lower_gap = np.array([-np.inf, -0.1, 0.0, -1.0, -2.0])
    upper_gap = np.array([np.inf, 0.2, 0.3, 1.0, 2.0])
    pinned = np.array([False, False, False, False, True])
    qp = build_step_qp(H, g, lower_gap, upper_gap, 1e-6, pinned)
    np.testing.assert_array_equal(qp.lower, [-INFINITY, -0.1, 0.0, -1.0, 0.0])
    np.testing.assert_array_equal(qp.upper, [INFINITY, 0.2, 0.3, 1.0, 0.0])
    np.testing.assert_allclose(qp.P, qp.P.T)
    assert np.all(np.diag(qp.P) > np.diag(H))  # Levenberg-Marquardt damping on the diagonal


def test_unconstrained_step_is_the_gauss_newton_step():
    H, g = random_problem(8, 1)
    big = np.full(8, np.inf)
    qp = build_step_qp(H, g, -big, big, 0.0, np.zeros(8, bool))
    x = StepSolver(8).solve(qp)
    np.testing.assert_allclose(x, np.linalg.solve(qp.P, g), rtol=1e-6, atol=1e-9)


def test_box_constrained_step_matches_a_reference_solver():
    H, g = random_problem(6, 2)
    lower, upper = -0.05 * np.ones(6), 0.05 * np.ones(6)
    qp = build_step_qp(H, g, lower, upper, 1e-6, np.zeros(6, bool))
    solver = StepSolver(6)
    x = solver.solve(qp)
    ref = minimize(
        lambda z: 0.5 * z @ qp.P @ z - g @ z,
        np.zeros(6),
        jac=lambda z: qp.P @ z - g,
        bounds=list(zip(lower, upper, strict=True)),
        method="L-BFGS-B",
        options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 10000},
    )
    assert np.all(x >= lower) and np.all(x <= upper)
    cost = 0.5 * x @ qp.P @ x - g @ x
    assert cost <= ref.fun + 1e-9 * abs(ref.fun)
    np.testing.assert_allclose(x, ref.x, atol=1e-6)
    # warm-started re-solve of a nearby problem stays correct
    qp2 = build_step_qp(H, 1.01 * g, lower, upper, 1e-6, np.zeros(6, bool))
    x2 = solver.solve(qp2)
    assert np.all(x2 >= lower) and np.all(x2 <= upper)
    assert 0.5 * x2 @ qp2.P @ x2 - 1.01 * g @ x2 <= 0.5 * x @ qp2.P @ x - 1.01 * g @ x + 1e-12


def test_unbounded_coordinates_reach_proxsuite_unbounded_whatever_the_scaling():
    """A coordinate without limits is +-INFINITY for proxsuite after the Jacobi scaling.

    With a diagonal below 1 the scaled bound would be a finite +-1e18 otherwise,
    which proxsuite treats as a real constraint (the demo ran 2x slower so).
    """
    from kctrack.solver.qp import BoxQP

    solver = StepSolver(3)
    P = np.diag([1e-4, 1e-4, 4.0])
    g = np.array([1e-4, -2e-4, 1.0])
    lower = np.array([-INFINITY, -0.5, -INFINITY])
    upper = np.array([INFINITY, 0.5, INFINITY])
    for _ in range(2):  # init, then the warm-started update
        x = solver.solve(BoxQP(P, g, lower, upper))
        box = solver._qp.model
        np.testing.assert_array_equal(box.l_box[[0, 2]], -INFINITY)
        np.testing.assert_array_equal(box.u_box[[0, 2]], INFINITY)
        np.testing.assert_allclose(x, [1.0, -0.5, 0.25], atol=1e-8)


def test_unusable_cost_is_refused_before_proxsuite_sees_it():
    import pytest

    from kctrack.exceptions import NoSolutionFound
    from kctrack.solver.qp import BoxQP

    box = (np.full(2, -1.0), np.full(2, 1.0))
    for P in (np.array([[1.0, np.nan], [np.nan, 1.0]]), np.diag([1.0, 0.0])):
        with pytest.raises(NoSolutionFound, match="non-finite or non-positive"):
            StepSolver(2).solve(BoxQP(P, np.ones(2), *box))
