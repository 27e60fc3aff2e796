"""Comparing tracked poses with the truth."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from kctrack.io.pose_table import PoseTable

if TYPE_CHECKING:
    from kctrack.body.body import Body
    from kctrack.keypoints.keypoint_map import BodyKeypoints


@dataclass
class PoseErrors:
    """Errors of ``estimate`` against ``truth`` on their common frames.

    ``joints`` (n, K) [rad or m], ``base_position`` (n,) [m], ``base_rotation`` (n,) [rad].
    """

    frames: np.ndarray
    joints: np.ndarray
    base_position: np.ndarray
    base_rotation: np.ndarray

    @property
    def joint_rms(self) -> float:
        """RMS over frames and joints."""
        return float(np.sqrt(np.mean(self.joints**2))) if self.joints.size else 0.0

    @property
    def joint_worst(self) -> float:
        """Largest absolute joint error over the sequence."""
        return float(np.abs(self.joints).max()) if self.joints.size else 0.0


def pose_errors(truth: PoseTable, estimate: PoseTable) -> PoseErrors:
    """Per-frame errors; continuous joints (either table's ``periodic``) modulo 2 pi."""
    common, it, ie = np.intersect1d(truth.frames, estimate.frames, return_indices=True)
    dj = estimate.joints[ie] - truth.joints[it]
    periodic = truth.periodic if truth.periodic is not None else estimate.periodic
    if periodic is not None:
        dj[:, periodic] = (dj[:, periodic] + np.pi) % (2 * np.pi) - np.pi
    dp = np.linalg.norm(estimate.base[ie, :3] - truth.base[it, :3], axis=1)
    dr = np.array(
        [
            np.linalg.norm(pin.log3(_rotation(a).T @ _rotation(b)))
            for a, b in zip(truth.base[it], estimate.base[ie], strict=True)
        ]
    ).reshape(-1)
    return PoseErrors(common, dj, dp, dr)


def _rotation(pose: np.ndarray) -> np.ndarray:
    """Rotation matrix of a pose row ``[x, y, z, qx, qy, qz, qw]``."""
    return pin.Quaternion(np.asarray(pose[3:7], float)).normalized().toRotationMatrix()


def keypoint_distances(
    estimate: PoseTable,
    body: Body,
    kp: BodyKeypoints,
    truth: PoseTable,
    true_body: Body,
    true_kp: BodyKeypoints,
) -> np.ndarray:
    """Per frame of ``estimate`` (all in ``truth``), the mean distance [m] of the map's points.

    ``kp`` on the estimate's ``body`` (a fitted size, say), ``true_kp`` on the truth's.
    """
    rows = {int(f): r for r, f in enumerate(truth.frames)}
    return np.array(
        [
            np.linalg.norm(
                kp.world_points(body, estimate.configuration(body, r))
                - true_kp.world_points(true_body, truth.configuration(true_body, rows[int(f)])),
                axis=1,
            ).mean()
            for r, f in enumerate(estimate.frames)
        ]
    )
