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
from kctrack.solver.blas import one_blas_thread
from kctrack.tracking.evidence import held_to_constraints, held_to_evidence
from kctrack.tracking.frame_result import FrameResult
from kctrack.tracking.frames import Frame, TableFrames, track_frames
from kctrack.tracking.low_pass import LowPass
from kctrack.tracking.options import TrackerOptions
from kctrack.tracking.reacquire import Reacquire
from kctrack.tracking.smoother import FixedLagSmoother
from kctrack.tracking.tracker import Tracker


@dataclass
class TrackedSequence:
    """Poses from the start frame to the last observed frame + 1, and per-frame results."""

    table: PoseTable
    results: list[FrameResult] = field(default_factory=list)
    seconds: float = 0.0
    inexact_solves: int = 0
    #: images where the lost body was fitted afresh (:mod:`kctrack.tracking.reacquire`)
    restarts: list[int] = field(default_factory=list)
    #: steps whose constraints could not be met (:attr:`Tracker.relaxed_steps`)
    relaxed_steps: int = 0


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


def keypoint_residual_table(results: list[FrameResult], n_keypoints: int) -> np.ndarray:
    """Per map keypoint and step, the median residual [px] over cameras ``(K, F)``; NaN: none."""
    out = np.full((n_keypoints, len(results)), np.nan)
    for f, r in enumerate(results):
        if len(r.keypoint_index) != len(r.keypoint_residuals):
            continue
        for k in np.unique(r.keypoint_index):
            out[k, f] = np.median(r.keypoint_residuals[r.keypoint_index == k])
    return out


def sides_exchanged_share(results: list[FrameResult], n_cameras: int) -> np.ndarray:
    """Per camera, the share of its views with keypoints whose sides were exchanged (NaN: none)."""
    used = np.zeros(n_cameras)
    flipped = np.zeros(n_cameras)
    for r in results:
        seen = np.unique(r.keypoint_camera)
        used[seen] += 1
        if len(r.sides_exchanged) == n_cameras:
            flipped[seen] += r.sides_exchanged[seen] > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(used > 0, flipped / used, np.nan)


def sides_exchanged_message(results: list[FrameResult], camera_names: list[str]) -> str | None:
    """One line on the views whose sides were taken the other way round, or None if none."""
    share = sides_exchanged_share(results, len(camera_names))
    if not np.nansum(share) > 0:
        return None
    worst = int(np.nanargmax(share))
    return (
        f"left/right of the detections taken the other way round in {np.nanmean(share):.1%} "
        f"of the views (most: {camera_names[worst]}, {share[worst]:.1%})"
    )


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


class FusedSteps:
    """A track's steps as ``track`` and ``run`` take them, frame after frame.

    Each :meth:`step` runs the tracker, fits a lost body afresh
    (:mod:`kctrack.tracking.reacquire`, with a keypoint map), passes the pose
    through the fixed-lag smoother (:mod:`kctrack.tracking.smoother`; ``lag``
    0 passes poses on as they come) and the low-pass (:mod:`kctrack.tracking.low_pass`;
    ``low_pass`` None: none), and keeps the frame's
    :meth:`~kctrack.tracking.tracker.FrameResult.summary` in ``results``.
    """

    def __init__(self, tracker: Tracker, lag: int = 0, low_pass: LowPass | None = None) -> None:
        self.tracker = tracker
        kp = tracker.keypoints
        self.watch = Reacquire(tracker.body, tracker.rig, kp) if kp is not None else None
        self.smoother = FixedLagSmoother(tracker.body, lag)
        self.low_pass = low_pass
        self.results: list[FrameResult] = []
        #: per image in the smoother's window: the filter's pose and the detections
        self._evidence: dict[int, tuple[np.ndarray, list[np.ndarray] | None]] = {}

    def _held(
        self, ready: list[tuple[int, np.ndarray]], finish: bool = False
    ) -> list[tuple[int, np.ndarray]]:
        """The smoothed poses low-passed, held to their keypoints and the constraints.

        (:mod:`~.evidence`). A restart (the body fitted afresh) ends the
        low-pass's segment; ``finish`` flushes it.
        """
        tracker, out = self.tracker, []
        kp = tracker.keypoints
        if self.low_pass is not None:
            starts = set(self.restarts)
            passed = []
            for f, q_s in ready:
                passed += self.low_pass.push(f, q_s, restart=f in starts)
            ready = passed + (self.low_pass.flush() if finish else [])
        for f, q_s in ready:
            q_f, detections = self._evidence.pop(f, (q_s, None))
            if kp is not None:
                q_s = held_to_evidence(tracker.body, kp, tracker.packed_rig, q_f, q_s, detections)
            out.append((f, held_to_constraints(tracker, q_f, q_s)))
        return out

    @property
    def restarts(self) -> list[int]:
        """The images where the lost body was fitted afresh."""
        return self.watch.restarts if self.watch is not None else []

    def begin(
        self, frame: int, detections: list[np.ndarray] | None = None
    ) -> list[tuple[int, np.ndarray]]:
        """The start pose at image ``frame`` and its detections; the smoothed poses ready."""
        self._evidence[frame] = (self.tracker.q.copy(), detections)
        return self._held(self.smoother.push(frame, self.tracker.q.copy()))

    def step(
        self,
        frame: int,
        pixels: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        detections: list[np.ndarray] | None,
    ) -> tuple[FrameResult, list[tuple[int, np.ndarray]]]:
        """Image ``frame``'s ``(uv, duv, camera, weight)`` and image ``frame + 1``'s detections.

        Returns the step's whole result (its covariance still computable) and
        the smoothed poses that left the smoother's window.
        """
        tracker = self.tracker
        result = tracker.step(frame, *pixels, keypoints=detections)
        if self.watch is not None and detections is not None:
            self.watch.after(tracker, frame + 1, result, detections)
        self._evidence[frame + 1] = (result.q.copy(), detections)
        ready = self.smoother.push(frame + 1, result.q.copy(), tracker.smoother_inputs)
        self.results.append(result.summary())
        return result, self._held(ready)

    def finish(self) -> list[tuple[int, np.ndarray]]:
        """The poses still in the smoother's window."""
        return self._held(self.smoother.flush(), finish=True)


@one_blas_thread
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
    is called per frame. The steps are :class:`FusedSteps`'s: with keypoints
    a lost body is fitted afresh, and ``smooth`` > 0 smooths each pose by the
    ``smooth`` frames after it (the standard deviation columns stay the
    filter's).
    """
    if (keypoints is None) != (keypoint_map is None):
        raise ValueError("keypoints and keypoint_map go together")
    start = int(initial.frames[0])
    q = initial.configuration(body, 0)
    tracker = Tracker(body, rig, q, options, keypoint_map, start_covariance)
    if observations is not None and keypoints is None:
        _check_start_seen(tracker, observations, start)
    last = observations.last_frame if observations is not None else -1
    if keypoints is not None:
        last = max(last, keypoints.last_frame - 1)
    total = max(last - start + 1, 0)
    # the start pose is given: its standard deviations are those it came with
    P0 = np.zeros((body.nv, body.nv)) if start_covariance is None else start_covariance
    std_rows = [pose_std_columns(body, tracker.q, P0)]
    steps = FusedSteps(tracker, smooth)
    smoothed = steps.begin(start, keypoints.detections(start) if keypoints is not None else None)

    def sink(frame: Frame, result: FrameResult, ready: list[tuple[int, np.ndarray]]) -> None:
        smoothed.extend(ready)
        if with_std:
            std_rows.append(pose_std_columns(body, result.q, result.covariance))
        if progress is not None:  # images tracked, the start's included
            progress(frame.frame - start + 2, total + 1, result)

    t0 = time.perf_counter()
    track_frames(steps, TableFrames(observations, keypoints, start, last), sink)
    smoothed += steps.finish()
    seconds = time.perf_counter() - t0
    frames, qs = [f for f, _ in smoothed], [q for _, q in smoothed]
    table = PoseTable.from_configurations(body, frames, qs, like=initial)
    if with_std:
        table.extra = {name: np.array([row[name] for row in std_rows]) for name in std_rows[0]}
    return TrackedSequence(
        table,
        steps.results,
        seconds,
        tracker.solver.inexact_solves,
        steps.restarts,
        tracker.relaxed_steps,
    )


def relaxed_message(steps: int) -> str | None:
    """One line on the steps whose constraints could not be met, or None if none."""
    if not steps:
        return None
    return (
        f"warning: {steps} step(s) could not meet the constraints (--constraint) and were "
        "solved within the joint limits alone"
    )
