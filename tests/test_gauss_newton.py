"""The common loop (kctrack.solver.gauss_newton) on Gaussian objectives with known optima."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from conftest import load_body

from kctrack.solver.gauss_newton import LoopSettings, Objective, minimize
from kctrack.solver.manifold_gaussian import ManifoldGaussian
from kctrack.solver.qp import LimitedStep
from kctrack.solver.terms import GaussianTerm

SETTINGS = LoopSettings(max_iterations=30, scale_iterations=0, step_sigma_tolerance=0.0)


def _objective(body, mean, seed=0):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(body.nv, body.nv))
    W = A @ A.T + body.nv * np.eye(body.nv)  # well conditioned, coupled
    return Objective(body, [GaussianTerm(ManifoldGaussian(body.model, mean, W))])


def _case(body_cache, seed):
    """The bundled human, a random mean and a random start."""
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(seed)
    return body, body.random_configuration(rng, 0.3), body.random_configuration(rng, 0.3)


def test_a_gaussian_is_minimised_at_its_mean_on_the_manifold(body_cache):
    """From a start far on SE(3) x joints, the loop ends at the mean (the base's rotation too)."""
    body, mean, start = _case(body_cache, 1)
    sol = minimize(
        _objective(body, mean), start, LimitedStep(body, 1e-6), SETTINGS, np.zeros(body.nv, bool)
    )
    np.testing.assert_allclose(pin.difference(body.model, mean, sol.x.q), 0.0, atol=1e-9)
    assert all(b <= a for a, b in zip(sol.costs, sol.costs[1:], strict=False))


def test_pinned_coordinates_stay_and_the_rest_minimise_with_them_held(body_cache):
    body, mean, start = _case(body_cache, 2)
    pinned = np.zeros(body.nv, bool)
    pinned[[7, 12, 20]] = True
    objective = _objective(body, mean)
    sol = minimize(objective, start, LimitedStep(body, 1e-6), SETTINGS, pinned)
    step = pin.difference(body.model, start, sol.x.q)
    np.testing.assert_array_equal(step[pinned], 0.0)
    # the free part is the Gaussian's minimiser with the pinned ones held: zero gradient there
    _, g = objective.blocks(objective.evaluate(sol.x.q)[1])
    np.testing.assert_allclose(g[~pinned], 0.0, atol=1e-7)


def test_stages_free_coordinates_in_turn_and_reach_the_same_optimum(body_cache):
    body, mean, start = _case(body_cache, 3)
    base = np.zeros(body.nv, bool)
    base[:6] = True
    stages = [base, np.ones(body.nv, bool)]
    staged = minimize(
        _objective(body, mean),
        start,
        LimitedStep(body, 1e-6),
        SETTINGS,
        np.zeros(body.nv, bool),
        stages,
    )
    np.testing.assert_allclose(pin.difference(body.model, mean, staged.x.q), 0.0, atol=1e-9)


def test_a_mean_beyond_a_joint_limit_is_met_on_the_limit(body_cache):
    body = load_body(body_cache, "human")
    mean = body.neutral()
    c = body.coordinate("knee_angle_r")
    lo, hi = body.limited_range(c)
    mean[c.idx_q] = hi + 0.3  # beyond the URDF's limit
    W = np.eye(body.nv)
    objective = Objective(body, [GaussianTerm(ManifoldGaussian(body.model, mean, W))])
    sol = minimize(
        objective, body.neutral(), LimitedStep(body, 1e-6), SETTINGS, np.zeros(body.nv, bool)
    )
    assert sol.x.q[c.idx_q] == hi
    others = np.delete(np.arange(body.model.nq), c.idx_q)
    np.testing.assert_allclose(sol.x.q[others], mean[others], atol=1e-9)
