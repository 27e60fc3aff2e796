"""Fixed-lag RTS smoothing of the fused track, on a linear-Gaussian chain where it is exact."""

from __future__ import annotations

import numpy as np
from conftest import fused_sequence, load_body

from kctrack.tracking.pose_filter import marginalize
from kctrack.tracking.smoother import FixedLagSmoother


def filtered_run(body, frames: int = 200, seed: int = 0):
    """The pose filter's recursion on a body's joints, as the tracker runs it.

    In units of ``u`` (each joint's range / 6): the truth walks 0.01 u a
    frame from mid-range; the displacement step measures the motion with
    0.003 u noise (information H), keypoints the pose with 0.02 u. Returns
    the truth, the filtered poses and the smoother inputs.
    """
    rng = np.random.default_rng(seed)
    lo, hi = body.model.lowerPositionLimit, body.model.upperPositionLimit
    u = (hi - lo) / 6.0
    x = 0.5 * (lo + hi)
    x_hat, P = x.copy(), np.diag((0.02 * u) ** 2)
    Q, H, I_kp = np.diag((1e-3 * u) ** 2), np.diag((0.003 * u) ** -2), np.diag((0.02 * u) ** -2)
    truth, est, inputs = [x.copy()], [x_hat.copy()], [None]
    for _ in range(frames):
        step = rng.normal(0, 0.01, len(u)) * u
        x = x + step
        q_r = x_hat + step + rng.normal(0, 0.003, len(u)) * u
        H_rel = marginalize(H, P + Q)
        z = x + rng.normal(0, 0.02, len(u)) * u
        P_new = np.linalg.inv(H_rel + I_kp)
        inputs.append((q_r, P, H_rel))
        x_hat = P_new @ (H_rel @ q_r + I_kp @ z)
        P = P_new
        truth.append(x.copy())
        est.append(x_hat.copy())
    return np.array(truth), np.array(est), inputs, u


def smooth(body, est, inputs, lag):
    smoother = FixedLagSmoother(body, lag)
    out = []
    for f, (q, inp) in enumerate(zip(est, inputs, strict=True)):
        out += smoother.push(f, q, inp)
    out += smoother.flush()
    assert [f for f, _ in out] == list(range(len(est)))
    return np.array([q for _, q in out])


def test_smoothing_uses_the_frames_after_each_pose(body_cache):
    body = load_body(body_cache, "panda")  # fixed base: q is the joint angles
    truth, est, inputs, u = filtered_run(body)
    lo, hi = body.model.lowerPositionLimit, body.model.upperPositionLimit
    assert np.all((truth > lo) & (truth < hi))  # the walk stays inside the limits
    full = smooth(body, est, inputs, lag=len(est))
    windowed = smooth(body, est, inputs, lag=30)
    passed = smooth(body, est, inputs, lag=0)
    np.testing.assert_array_equal(passed, est)  # lag 0: the filter's poses
    rms = {name: np.sqrt(np.mean(((q - truth) / u) ** 2)) for name, q in
           (("filtered", est), ("full", full), ("windowed", windowed))}  # fmt: skip
    # measured: 0.0084 u filtered, 0.0062 u smoothed (full and over 30 frames alike)
    assert rms["full"] < 0.8 * rms["filtered"]
    # 30 frames after a pose carry nearly all that the rest of the track says of it
    assert np.abs((windowed - full) / u).max() < 1e-3 and rms["windowed"] < 1.02 * rms["full"]


def test_track_sequence_smoothing_lowers_the_error_of_a_noisy_fused_track(body_cache):
    """``kctrack track --smooth``'s path: 0.5 px displacements, 3 px keypoints, 40 frames."""
    from kctrack.evaluation import pose_errors
    from kctrack.io.pose_table import PoseTable
    from kctrack.tracking.sequence import track_sequence

    body = load_body(body_cache, "human")
    sim, kp, folders = fused_sequence(body, 40)

    truth = PoseTable.from_configurations(body, range(len(sim.qs)), list(sim.qs))
    start = PoseTable.from_configurations(body, [0], [sim.qs[0]])
    rms = {}
    for lag in (0, 15):
        seq = track_sequence(
            body,
            sim.rig,
            sim.observations,
            start,
            keypoints=folders,
            keypoint_map=kp,
            smooth=lag,
        )
        assert list(seq.table.frames) == list(range(len(sim.qs)))
        e = pose_errors(truth, seq.table)
        rms[lag] = (e.joint_rms, e.base_position.mean())
    # the base is placed by keypoints and displacements alike: smoothing helps it most
    # (measured: base 2.30 -> 2.06 mm since the zero pose is OpenSim's; before it, base 2.62 ->
    # 2.10 mm, joints 0.01165 -> 0.01190 rad RMS; the filter's walk
    # is estimated from its corrections, so after 40 frames it follows the keypoints closely
    # and leaves the joints little to smooth. This motion swings the spine's joints by up to
    # 15 deg on every axis, beyond the spread (9 deg) at which its rest prior holds them,
    # in every frame the smoother averages: joints 0.00973 -> 0.00964 before that prior and
    # the hidden keypoints' weights, base 2.22 -> 1.62 mm)
    assert rms[15][1] < 0.93 * rms[0][1] and rms[15][0] < 1.03 * rms[0][0]
