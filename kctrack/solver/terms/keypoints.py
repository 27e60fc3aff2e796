r"""The keypoint reprojection term: 2D detections as absolute cues on the pose.

Keypoint ``k`` of the map is a point :math:`p_k` fixed in Pinocchio joint
:math:`j_k` (:class:`~kctrack.keypoints.keypoint_map.BodyKeypoints`); a
detection :math:`x_{kc}` with confidence :math:`c_{kc}` in camera c gives
the residual :math:`x_{kc} - \pi_c({}^oM_{j_k}(q)\, p_k)` with the distorted
projection, weighted by the confidence. Its Jacobian is the camera's
:math:`C^c` (eq. 7 with distortion) times :math:`W(X)` times Pinocchio's
WORLD joint Jacobian, the same chain as the pixels'. The loss is Cauchy with
its own scale (keypoints are pixels off, flow a fraction of one), floored at
:data:`MIN_SCALE`, so a left/right swap or a keypoint on the background
loses its pull.
"""

from __future__ import annotations

import numpy as np

from kctrack.solver.terms.reprojection import ReprojectionTerm

#: floor of the keypoint scale [px]: no detector places a keypoint better than a pixel, and
#: a smaller floor lets a redescending loss fit half the keypoints exactly and drop the rest
MIN_SCALE = 1.0


class KeypointTerm(ReprojectionTerm):
    """Detected keypoints of one image as a term (module docstring)."""

    name = "keypoints"
    on_joints = True
    #: each row's keypoint in the map (set by whoever chose the detections)
    keypoint: np.ndarray | None = None
