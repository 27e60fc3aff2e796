"""A lost track fitted afresh: when the keypoints stop agreeing with the body, start again.

The keypoint update uses the detected person who agrees with the body's
predicted keypoints, within a gate (:mod:`kctrack.keypoints.selection`). If
the body leaves its person (a bad stretch of flow, a long occlusion, a
person who walks out of view and back), nobody agrees any more, the
keypoints cannot pull it back, and it is lost for good (or a single camera,
looking along the error, agrees and pulls it back over seconds). So after
``patience`` images in a row where people were detected in two cameras or
more but at most one camera's agreed with the body, the start fit of
:mod:`kctrack.fitting.start_pose` is run on that image. Its pose replaces
the track's if its keypoints lie within the start fit's inlier gate (median
distance), and the tracker restarts there (:meth:`Tracker.restart`): no
velocity, the fit's covariance, and a smoother that lets nothing flow back
across (:mod:`kctrack.tracking.smoother`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.fitting.start_pose import StartPoseError, fit_start_pose
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.selection import inlier_gate
from kctrack.tracking.frame_result import FrameResult
from kctrack.tracking.tracker import Tracker

#: images in a row where nobody agrees with the body before it is fitted afresh
PATIENCE = 10


@dataclass
class Reacquire:
    """Watches a track and restarts it when lost (module docstring).

    ``restarts`` lists the images where the body was fitted afresh.
    """

    body: Body
    rig: Rig
    keypoints: BodyKeypoints
    patience: int = PATIENCE
    restarts: list[int] = field(default_factory=list)
    _misses: int = 0

    def after(
        self, tracker: Tracker, frame: int, result: FrameResult, detections: list[np.ndarray]
    ) -> bool:
        """Check the step to image ``frame``; True when the tracker was restarted there.

        ``result.q`` is then the fresh fit's pose.
        """
        seen = sum(1 for p in detections if p.size and (p[..., 2] > 0).any())
        if len(np.unique(result.keypoint_camera)) >= min(seen, 2):
            self._misses = 0
            return False
        if seen < 2:  # nobody to fit to: wait, without counting
            return False
        self._misses += 1
        if self._misses < self.patience:
            return False
        self._misses = 0  # a fit that fails is tried again ``patience`` images later
        try:
            fit = fit_start_pose(self.body, self.rig, self.keypoints, detections)
        except StartPoseError:
            return False
        distances = np.concatenate(fit.residuals)
        if not len(distances) or np.median(distances) > inlier_gate(self.rig):
            return False
        tracker.restart(fit.q, fit.covariance)
        result.q = tracker.q.copy()
        self.restarts.append(frame)
        return True
