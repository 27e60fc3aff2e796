"""Tracking a whole observation table from a start pose (what ``kctrack track`` runs)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.exceptions import KctrackError
from kctrack.io.observations import Observations
from kctrack.io.openpose import KeypointFolders
from kctrack.io.pose_table import PoseTable
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.tracking.reacquire import Reacquire
from kctrack.tracking.smoother import FixedLagSmoother
from kctrack.tracking.tracker import FrameResult, Tracker, TrackerOptions


@dataclass
class TrackedSequence:
    """Poses from the start frame to the last observed frame + 1, and per-frame results."""

    table: PoseTable
    results: list[FrameResult] = field(default_factory=list)
    seconds: float = 0.0
    inexact_solves: int = 0
    #: images where the lost body was fitted afresh (:mod:`kctrack.tracking.reacquire`)
    restarts: list[int] = field(default_factory=list)


def pose_std_columns(body: Body, q: np.ndarray, covariance: np.ndarray) -> dict[str, float]:
    """Per-parameter standard deviations named after the pose columns.

    The base step's covariance (tangent, base frame) is rotated into the
    world: ``base_x_std..base_z_std`` [m] and ``base_rx_std..base_rz_std``
    [rad] (world rotation vector); joints get ``<joint>_std``.
    """
    out: dict[str, float] = {}
    if not body.fixed_base:
        Rb = np.asarray(body.base_pose_rotation(q))
        for block, names in ((slice(0, 3), "xyz"), (slice(3, 6), ("rx", "ry", "rz"))):
            cov = Rb @ covariance[block, block] @ Rb.T
            for axis, name in enumerate(names):
                out[f"base_{name}_std"] = float(np.sqrt(max(cov[axis, axis], 0.0)))
    for c in body.coordinates:
        var = covariance[c.idx_v, c.idx_v]
        out[f"{c.name}_std"] = float(np.sqrt(var)) if np.isfinite(var) else float("nan")
    return out


class StartNotObserved(KctrackError):
    """The start pose projects onto none of the observed pixels."""


def _check_start_seen(tracker: Tracker, observations: Observations, start: int) -> None:
    """Refuse a start pose that no observed pixel of its frame sees (nothing could be tracked)."""
    rows = observations.rows(start)
    n = rows.stop - rows.start
    if n == 0:
        return
    hit, _, _ = tracker.associate(tracker.q, observations.uv[rows], observations.camera[rows])
    if len(hit) == 0:
        raise StartNotObserved(
            f"the start pose projects onto none of the {n} pixels of frame {start}: check the "
            "calibration (its world frame and units), the start pose and the cameras' names"
        )


def keypoint_residual_series(results: list[FrameResult], n_cameras: int) -> np.ndarray:
    """Per camera and step, the median keypoint residual [px] ``(C, F)``; NaN where none."""
    out = np.full((n_cameras, len(results)), np.nan)
    for f, r in enumerate(results):
        for k in np.unique(r.keypoint_camera):
            out[k, f] = np.median(r.keypoint_residuals[r.keypoint_camera == k])
    return out


def pixel_residual_series(results: list[FrameResult], n_cameras: int) -> np.ndarray:
    """Per camera and step, the median pixel residual [px] ``(C, F)``; NaN where none."""
    out = np.full((n_cameras, len(results)), np.nan)
    for f, r in enumerate(results):
        if len(r.pixel_residual_per_camera) == n_cameras:
            out[:, f] = r.pixel_residual_per_camera
    return out


def fit_columns(seq: TrackedSequence, camera_names: list[str]) -> dict[str, np.ndarray]:
    """Per-frame columns of the fit, for the pose CSV (NaN on the start row and where unused).

    ``pixels_used``, ``pixel_residual_px`` (median), ``keypoints_used``,
    ``keypoint_residual_px`` (median) and ``keypoint_residual_<camera>_px``.
    """
    n = len(seq.results) + 1
    out = {name: np.full(n, np.nan) for name in ("pixels_used", "pixel_residual_px")}
    out |= {name: np.full(n, np.nan) for name in ("keypoints_used", "keypoint_residual_px")}
    for row, r in enumerate(seq.results, start=1):
        out["pixels_used"][row] = r.n_used
        out["pixel_residual_px"][row] = r.residual_median
        out["keypoints_used"][row] = len(r.keypoint_residuals)
        if len(r.keypoint_residuals):
            out["keypoint_residual_px"][row] = np.median(r.keypoint_residuals)
    series = keypoint_residual_series(seq.results, len(camera_names))
    for name, values in zip(camera_names, series, strict=True):
        out[f"keypoint_residual_{name}_px"] = np.concatenate([[np.nan], values])
    return out


def track_sequence(
    body: Body,
    rig: Rig,
    observations: Observations | None,
    initial: PoseTable,
    options: TrackerOptions | None = None,
    with_std: bool = False,
    progress: Callable[[int, int, FrameResult], None] | None = None,
    keypoints: KeypointFolders | None = None,
    keypoint_map: BodyKeypoints | None = None,
    start_covariance: np.ndarray | None = None,
    smooth: int = 0,
) -> TrackedSequence:
    """Track from the first row of ``initial`` through the last observed frame.

    Returns one pose per frame from the start frame to the last frame with
    observations + 1 (or the last frame with keypoints), and each frame's
    :meth:`~kctrack.tracking.tracker.FrameResult.summary`. Step f uses the
    displacements of image f and the keypoints of image f + 1, fused
    (``keypoints`` with ``keypoint_map``). ``progress(done, total, result)``
    is called per frame. With keypoints, a body the keypoints stop agreeing
    with is fitted afresh (:mod:`kctrack.tracking.reacquire`); ``smooth`` > 0 smooths each pose by
    the ``smooth`` frames after it (:mod:`kctrack.tracking.smoother`); the
    standard deviation columns stay the filter's.
    """
    if (keypoints is None) != (keypoint_map is None):
        raise ValueError("keypoints and keypoint_map go together")
    start = int(initial.frames[0])
    q = initial.configuration(body, 0)
    tracker = Tracker(body, rig, q, options, keypoint_map, start_covariance)
    if observations is not None and keypoints is None:
        _check_start_seen(tracker, observations, start)
    frames, qs = [start], [tracker.q.copy()]
    last = observations.last_frame if observations is not None else -1
    if keypoints is not None:
        last = max(last, keypoints.last_frame - 1)
    total = max(last - start + 1, 0)
    # the start pose is given: its standard deviations are those it came with
    P0 = np.zeros((body.nv, body.nv)) if start_covariance is None else start_covariance
    std_rows = [pose_std_columns(body, qs[0], P0)]
    results = []
    smoother = FixedLagSmoother(body, smooth) if smooth > 0 and keypoints is not None else None
    watch = Reacquire(body, rig, keypoint_map) if keypoint_map is not None else None
    row = {start: 0}  # a frame's row in qs, for the smoother's poses
    if smoother is not None:
        smoother.push(start, qs[0])
    empty2, empty = np.zeros((0, 2)), np.zeros(0)
    t0 = time.perf_counter()
    for done, f in enumerate(range(start, last + 1), start=1):
        if observations is not None:
            rows = observations.rows(f)
            pixels = (
                observations.uv[rows],
                observations.duv[rows],
                observations.camera[rows],
                observations.weight[rows],
            )
        else:
            pixels = (empty2, empty2, empty.astype(int), empty)
        detections = keypoints.detections(f + 1) if keypoints is not None else None
        result = tracker.step(f, *pixels, keypoints=detections)
        if watch is not None and detections is not None:
            watch.after(tracker, f + 1, result, detections)
        frames.append(f + 1)
        qs.append(result.q.copy())
        if smoother is not None:
            row[f + 1] = len(qs) - 1
            for frame, q_s in smoother.push(f + 1, result.q, tracker.smoother_inputs):
                qs[row.pop(frame)] = q_s
        if with_std:
            std_rows.append(pose_std_columns(body, result.q, result.covariance))
        results.append(result.summary())
        if progress is not None:
            progress(done, total, result)
    if smoother is not None:
        for frame, q_s in smoother.flush():
            qs[row.pop(frame)] = q_s
    seconds = time.perf_counter() - t0
    table = PoseTable.from_configurations(body, frames, qs, like=initial)
    if with_std:
        table.extra = {name: np.array([row[name] for row in std_rows]) for name in std_rows[0]}
    restarts = watch.restarts if watch is not None else []
    return TrackedSequence(table, results, seconds, tracker.solver.inexact_solves, restarts)
