"""The tracker on generated sequences: exactness, limits, monotone cost, covariance, bias."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_body
from tracker_cases import joint_error_deg, run

from kctrack.simulate.motion import smooth_motion
from kctrack.simulate.observe import observe
from kctrack.simulate.rig import body_center, ring_rig
from kctrack.simulate.sequence import SimulationSettings, simulate
from kctrack.tracking.options import TrackerOptions
from kctrack.tracking.tracker import Tracker


@pytest.mark.parametrize("name", ["paper_chain", "human", "panda", "mimic_toy", "toy_continuous"])
def test_exact_observations_are_tracked_exactly(body_cache, name):
    body = load_body(body_cache, name)
    sim = simulate(body, SimulationSettings(frames=8, stride=5, seed=2))
    results = run(body, sim)
    for f, r in enumerate(results):
        assert joint_error_deg(body, r.q, sim.qs[f + 1]).max() < 1e-4
        base = np.linalg.norm(body.base_pose(r.q)[:3] - body.base_pose(sim.qs[f + 1])[:3])
        assert base < 1e-7
        assert r.residual_median < 1e-6


def test_fixed_base_placed_anywhere(body_cache):
    body = load_body(body_cache, "panda")
    oMb = pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.7])), np.array([0.5, -0.3, 0.2]))
    body.set_base_placement(oMb)
    try:
        sim = simulate(body, SimulationSettings(frames=5, stride=5, seed=15))
        results = run(body, sim)
        for f, r in enumerate(results):
            assert joint_error_deg(body, r.q, sim.qs[f + 1]).max() < 1e-4
        np.testing.assert_allclose(body.base_pose(results[-1].q), pin.SE3ToXYZQUAT(oMb))
    finally:
        body.set_base_placement(pin.SE3.Identity())


def test_linear_estimator_drifts_and_iterative_does_not(body_cache):
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=10, stride=5, seed=3, frequency=0.8))
    it = run(body, sim)
    lin = run(body, sim, TrackerOptions(method="linear"))
    err_it = max(joint_error_deg(body, r.q, sim.qs[f + 1]).max() for f, r in enumerate(it))
    err_lin = max(joint_error_deg(body, r.q, sim.qs[f + 1]).max() for f, r in enumerate(lin))
    assert err_lin > 20 * err_it
    assert all(r.iterations == 1 for r in lin)


def test_linear_per_frame_error_shrinks_fourfold_when_frame_rate_doubles(body_cache):
    """The bias of taking displacements for velocities is O(dt^2)."""
    body = load_body(body_cache, "human")
    errors = []
    for fps in (60.0, 120.0):
        rng = np.random.default_rng(5)
        qs = smooth_motion(body, 2, fps, rng, frequency=0.5)
        rig = ring_rig(3, target=body_center(body, qs[0]))
        obs = observe(body, rig, qs, np.random.default_rng(0), stride=4)
        tracker = Tracker(body, rig, qs[0], TrackerOptions(method="linear", loss="none"))
        r = tracker.step(0, obs.uv, obs.duv, obs.camera)
        errors.append(np.linalg.norm(pin.difference(body.model, r.q, qs[1])))
    ratio = errors[0] / errors[1]
    assert 3.0 < ratio < 5.0, ratio


def test_cost_decreases_monotonically_within_a_frame(body_cache):
    body = load_body(body_cache, "human")
    sim = simulate(body, SimulationSettings(frames=3, stride=5, seed=4, noise=0.3))
    for loss in ("none", "cauchy", "huber"):
        for r in run(body, sim, TrackerOptions(loss=loss)):
            costs = np.array(r.costs)
            assert len(costs) >= 2
            assert np.all(np.diff(costs) <= 1e-9 * costs[0])
            assert costs[-1] < costs[0]


def test_joint_limits_are_never_left(body_cache):
    body = load_body(body_cache, "panda")
    sim = simulate(
        body,
        SimulationSettings(
            frames=12, stride=5, seed=6, amplitude=0.9, limit_push=0.8, frequency=0.8, noise=0.5
        ),
    )
    lo, hi = body.model.lowerPositionLimit, body.model.upperPositionLimit
    at_limit = 0
    for f, r in enumerate(run(body, sim)):
        assert np.all(r.q >= lo) and np.all(r.q <= hi)
        truth = sim.qs[f + 1]
        on = (np.isclose(truth, lo) | np.isclose(truth, hi)) & np.isfinite(lo)
        at_limit += np.count_nonzero(on)
    assert at_limit > 0  # the motion does push joints onto their limits


def test_exact_estimates_sit_on_the_limits_the_truth_touches(body_cache):
    body = load_body(body_cache, "panda")
    sim = simulate(
        body, SimulationSettings(frames=10, stride=5, seed=6, amplitude=0.9, limit_push=0.8)
    )
    lo, hi = body.model.lowerPositionLimit, body.model.upperPositionLimit
    touched = 0
    for f, r in enumerate(run(body, sim)):
        truth = sim.qs[f + 1]
        for bound in (lo, hi):
            on = np.isclose(truth, bound, rtol=0, atol=1e-12)
            touched += np.count_nonzero(on)
            np.testing.assert_allclose(r.q[on], bound[on], atol=1e-6)
    assert touched > 0


def test_linear_estimates_stay_within_limits(body_cache):
    body = load_body(body_cache, "panda")
    sim = simulate(
        body,
        SimulationSettings(
            frames=8, stride=6, seed=7, amplitude=0.95, limit_push=1.0, frequency=1.0
        ),
    )
    lo, hi = body.model.lowerPositionLimit, body.model.upperPositionLimit
    for r in run(body, sim, TrackerOptions(method="linear")):
        assert np.all(r.q >= lo) and np.all(r.q <= hi)


def test_covariance_matches_monte_carlo(body_cache):
    """R = H^-1 (sum a a^T r) H^-T against the spread of estimates over noise draws."""
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=1, stride=6, seed=8))
    obs = sim.observations
    sigma = 0.5
    rng = np.random.default_rng(0)
    steps, covs = [], []
    options = TrackerOptions(loss="none")
    for _ in range(150):
        tracker = Tracker(body, sim.rig, sim.qs[0], options)
        noisy = obs.duv + rng.normal(0, sigma, obs.duv.shape)
        r = tracker.step(0, obs.uv, noisy, obs.camera)
        steps.append(pin.difference(body.model, sim.qs[1], r.q))
        covs.append(r.covariance)
    steps = np.array(steps)
    empirical = np.cov(steps.T)
    predicted = np.mean(covs, axis=0)
    ratio = np.diag(empirical) / np.diag(predicted)
    assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio
    inside = np.abs(steps) <= np.sqrt(np.diag(predicted))
    assert 0.6 < inside.mean() < 0.76


def test_stopping_at_a_tenth_of_sigma_keeps_the_converged_estimate(body_cache):
    body = load_body(body_cache, "human")
    sim = simulate(body, SimulationSettings(frames=4, stride=5, seed=6, noise=0.5))
    early = run(body, sim)
    converged = run(
        body, sim, TrackerOptions(step_sigma_tolerance=0.0, cost_tolerance=1e-13, max_iterations=40)
    )
    for a, b in zip(early, converged, strict=True):
        std = np.sqrt(np.diag(b.covariance))
        free = std > 0
        gap = np.abs(pin.difference(body.model, b.q, a.q))
        assert np.all(gap[free] < 0.05 * std[free]), (gap[free] / std[free]).max()
    assert sum(r.iterations for r in early) < sum(r.iterations for r in converged)


def test_root_first_reaches_the_same_estimate(body_cache):
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=4, stride=5, seed=9))
    simultaneous = run(body, sim)
    root_first = run(body, sim, TrackerOptions(order="root-first"))
    for a, b, q in zip(simultaneous, root_first, sim.qs[1:], strict=True):
        assert joint_error_deg(body, b.q, q).max() < 1e-4
        assert np.linalg.norm(pin.difference(body.model, a.q, b.q)) < 1e-6


def test_unobserved_joints_stay_put_and_are_reported(body_cache):
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=1, stride=5, seed=10))
    obs = sim.observations
    tracker = Tracker(body, sim.rig, sim.qs[0])
    # drop every pixel on the last part: its two joints become unobservable
    rows, part, _ = tracker.associate(sim.qs[0], obs.uv, obs.camera)
    last = len(body.parts) - 1
    keep = np.setdiff1d(np.arange(len(obs.uv)), rows[part == last])
    r = tracker.step(0, obs.uv[keep], obs.duv[keep], obs.camera[keep])
    assert set(r.pinned) == {"j3_x", "j3_y"}
    for name in ("j3_x", "j3_y"):
        c = body.coordinate(name)
        assert r.q[c.idx_q] == sim.qs[0][c.idx_q]
    assert np.isnan(r.covariance[body.coordinate("j3_x").idx_v]).all()


def test_hidden_joints_coast_to_rest_or_hold(body_cache):
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=3, stride=6, seed=14, frequency=0.8))
    obs = sim.observations
    empty = (np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, int))
    for mode in ("coast", "hold"):
        tracker = Tracker(body, sim.rig, sim.qs[0], TrackerOptions(unobserved=mode))
        for f in range(2):
            rows = obs.rows(f)
            r = tracker.step(f, obs.uv[rows], obs.duv[rows], obs.camera[rows])
        v = pin.difference(body.model, sim.qs[1], r.q)  # the last observed step
        steps = []
        for f in range(2, 12):  # nothing seen any more
            before = r.q
            r = tracker.step(f, *empty)
            steps.append(pin.difference(body.model, before, r.q))
            assert set(r.pinned) == set(body.tangent_names())
        if mode == "hold":
            assert np.abs(steps).max() == 0.0
        else:
            np.testing.assert_allclose(steps[0], 0.8 * v, atol=1e-9)
            np.testing.assert_allclose(steps[-1], 0.8**10 * v, atol=1e-9)


def test_frame_without_rows_keeps_the_pose(body_cache):
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=1, stride=6, seed=11))
    tracker = Tracker(body, sim.rig, sim.qs[0])
    r = tracker.step(0, np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, int))
    np.testing.assert_array_equal(r.q, body.clip(sim.qs[0]))
    assert r.n_used == 0


def test_junk_displacements_do_not_bias_the_track(body_cache):
    body = load_body(body_cache, "human")
    sim = simulate(body, SimulationSettings(frames=6, stride=4, seed=12, noise=0.3, outliers=0.05))
    for f, r in enumerate(run(body, sim)):
        assert joint_error_deg(body, r.q, sim.qs[f + 1]).max() < 2.0


def test_inputs_are_copied_not_aliased(body_cache):
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=1, stride=6, seed=13))
    q0 = sim.qs[0].copy()
    tracker = Tracker(body, sim.rig, q0)
    obs = sim.observations
    uv, duv = obs.uv.copy(), obs.duv.copy()
    tracker.step(0, uv, duv, obs.camera)
    np.testing.assert_array_equal(q0, sim.qs[0])
    np.testing.assert_array_equal(uv, obs.uv)
    np.testing.assert_array_equal(duv, obs.duv)


def test_pixels_off_the_body_are_counted_and_ignored(body_cache):
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=1, stride=6, seed=14))
    obs = sim.observations
    alone = Tracker(body, sim.rig, sim.qs[0]).step(0, obs.uv, obs.duv, obs.camera)
    # the same rows, interleaved with rows in an image corner, far from the body
    n = len(obs.uv)
    uv = np.empty((2 * n, 2))
    uv[0::2], uv[1::2] = obs.uv, (0.0, 0.0)
    duv = np.repeat(obs.duv, 2, axis=0)
    camera = np.repeat(obs.camera, 2)
    mixed = Tracker(body, sim.rig, sim.qs[0]).step(0, uv, duv, camera)
    assert (mixed.n_pixels, mixed.n_used) == (2 * n, alone.n_used)
    np.testing.assert_allclose(mixed.q, alone.q, atol=1e-12)


def test_covariance_reports_unobservable_directions_as_unknown():
    from kctrack.tracking.covariance import motion_covariance

    H = np.array([[2.0, 0.0, 0.0], [0.0, 1.0, 1.0], [0.0, 1.0, 1.0]])  # only x1 + x2 is seen
    cov = motion_covariance(H, H, 0.25, np.ones(3, bool))
    assert cov[0, 0] == pytest.approx(0.25 / 2.0)
    assert np.isnan(cov[1:, :]).all() and np.isnan(cov[:, 1:]).all()
    cov = motion_covariance(np.diag([4.0, 1.0]), np.diag([4.0, 1.0]), 1.0, np.array([True, False]))
    assert cov[0, 0] == pytest.approx(0.25) and np.isnan(cov[1, 1])


def test_std_columns_rotate_the_base_step_into_the_world(body_cache):
    from kctrack.tracking.sequence import pose_std_columns

    body = load_body(body_cache, "paper_chain")
    q = body.neutral()
    R = pin.exp3(np.array([0.0, 0.0, np.pi / 2]))  # base turned 90 deg about z
    q[:7] = pin.SE3ToXYZQUAT(pin.SE3(R, np.zeros(3)))
    cov = np.zeros((body.nv, body.nv))
    cov[0, 0], cov[1, 1], cov[2, 2] = 1e-4, 4e-4, 9e-4  # base x, y, z in the base frame
    cov[3, 3], cov[5, 5] = 1e-6, 4e-6
    j = body.coordinates[0]
    cov[j.idx_v, j.idx_v] = 2.5e-5
    std = pose_std_columns(body, q, cov)
    # the base's x axis is the world's y: the variances swap
    assert std["base_x_std"] == pytest.approx(0.02) and std["base_y_std"] == pytest.approx(0.01)
    assert std["base_z_std"] == pytest.approx(0.03)
    assert std["base_rx_std"] == pytest.approx(0.0, abs=1e-12)
    assert std["base_ry_std"] == pytest.approx(0.001) and std["base_rz_std"] == pytest.approx(0.002)
    assert std[f"{j.name}_std"] == pytest.approx(0.005)


def test_observation_weights_change_the_estimate(body_cache):
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=1, stride=5, seed=4, noise=0.5))
    obs = sim.observations
    rows = obs.rows(0)
    args = (0, obs.uv[rows], obs.duv[rows], obs.camera[rows])
    a = Tracker(body, sim.rig, sim.qs[0]).step(*args, weight=np.ones(rows.stop - rows.start))
    w = np.where(np.arange(rows.stop - rows.start) % 2 == 0, 1.0, 0.05)
    b = Tracker(body, sim.rig, sim.qs[0]).step(*args, weight=w)
    assert np.linalg.norm(pin.difference(body.model, a.q, b.q)) > 1e-5
