"""The pose filter that fuses keypoints: marginalisation and covariance matching."""

from __future__ import annotations

import numpy as np
import pytest

from kctrack.tracking.pose_filter import PoseFilter, marginalize


def random_spd(rng: np.random.Generator, n: int, scale: float) -> np.ndarray:
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T + n * np.eye(n))


def test_marginalize_is_the_information_of_the_summed_covariances():
    rng = np.random.default_rng(0)
    H, P = random_spd(rng, 5, 10.0), random_spd(rng, 5, 0.01)
    expected = np.linalg.inv(np.linalg.inv(H) + P)
    np.testing.assert_allclose(marginalize(H, P), expected, rtol=1e-10)
    # singular H (a direction the displacements do not see) stays unseen
    H0 = H.copy()
    H0[0, :] = H0[:, 0] = 0.0
    M = marginalize(H0, P)
    assert np.allclose(M[0], 0.0, atol=1e-12) and np.allclose(M[:, 0], 0.0, atol=1e-12)


def run_filter(adapt: float, frames: int = 400, bias: float = 2e-3, sigma: float = 0.01):
    """Two coordinates; the displacement step of the first is biased by ``bias`` per frame.

    The displacements are exact otherwise (their information is infinite, so
    the marginalised prior is (P^-)^-1); a keypoint measures each coordinate
    with noise ``sigma``. Returns the filter and the errors of the last 100 frames.
    """
    rng = np.random.default_rng(1)
    drift = 1e-4
    f = PoseFilter(np.eye(2) * sigma**2, drift, adapt)
    truth, estimate, errors = np.zeros(2), np.zeros(2), []
    I_kp = np.eye(2) / sigma**2
    for _ in range(frames):
        step = rng.normal(0.0, 0.01, 2)
        truth = truth + step
        prior = estimate + step + np.array([bias, 0.0])  # the displacement-only estimate
        P_pred = f.predicted()
        H_post = np.linalg.inv(P_pred) + I_kp
        z = truth + rng.normal(0.0, sigma, 2)
        fused = np.linalg.solve(H_post, np.linalg.inv(P_pred) @ prior + I_kp @ z)
        f.update(H_post, np.ones(2, bool), P_pred, fused - prior)
        estimate = fused
        errors.append(estimate - truth)
    return f, np.array(errors[-100:])


def test_covariance_matching_lets_keypoints_stop_a_biased_drift():
    fixed, e_fixed = run_filter(adapt=0.0)
    matched, e_matched = run_filter(adapt=0.05)
    # a fixed random walk lets the bias run to bias / gain: many keypoint sigmas off
    assert abs(e_fixed[:, 0].mean()) > 5 * 0.01
    # matched, the error is back within the keypoints' own noise
    assert abs(e_matched[:, 0].mean()) < 0.01
    assert np.sqrt(np.mean(e_matched[:, 0] ** 2)) < 0.01
    # the unbiased coordinate keeps a small random walk: a little more jitter there
    # (measured: q 3.7e-7 against 2.4e-5 for the biased one; RMS 1.45e-3 against 1.00e-3
    # fixed, the price of estimating the walk from noisy corrections)
    assert matched.q[1] < 0.03 * matched.q[0]
    rms = [np.sqrt(np.mean(e[:, 1] ** 2)) for e in (e_fixed, e_matched)]
    assert rms[1] < 1.6 * rms[0]


def test_the_covariance_matching_remembers_the_same_time_at_any_image_rate():
    """Its running means forget as much per second at 30, 60 or 120 images/s, and take the
    tuned 0.05 per image at 60; ``run`` sets the tracker's rate from its image rate."""
    from kctrack.tracking.options import TrackerOptions
    from kctrack.tracking.pose_filter import ADAPT_SECONDS, adapt_per_image
    from kctrack.trial.run_settings import RunSettings

    assert adapt_per_image(ADAPT_SECONDS, 60.0) == pytest.approx(0.05, abs=1e-4)
    kept = [(1.0 - adapt_per_image(ADAPT_SECONDS, fps)) ** fps for fps in (30.0, 60.0, 120.0)]
    assert kept == pytest.approx([np.exp(-1.0 / ADAPT_SECONDS)] * 3, rel=1e-12)
    settings = RunSettings()
    assert settings.tracker_at(30.0).adapt == pytest.approx(adapt_per_image(ADAPT_SECONDS, 30.0))
    assert settings.tracker_at(30.0).constraints == settings.tracker.constraints
    given = RunSettings(adapt_seconds=None)
    assert given.tracker_at(30.0) is given.tracker
    own = RunSettings(tracker=TrackerOptions(adapt=0.0))  # a caller's own rate is kept
    assert own.tracker_at(30.0).adapt == 0.0
