r"""Multi-view triangulation of keypoints (linear DLT on undistorted rays).

For a keypoint seen in cameras :math:`c` at undistorted normalised
coordinates :math:`(x_c, y_c)` with confidence :math:`w_c`, the world point
:math:`X` solves, in least squares over the homogeneous point,

.. math::

    w_c (x_c\, r_{c,3}^\top - r_{c,1}^\top) \tilde X = 0, \qquad
    w_c (y_c\, r_{c,3}^\top - r_{c,2}^\top) \tilde X = 0

with :math:`r_{c,i}` the rows of :math:`[R_c | t_c]` (Hartley and
Zisserman, section 12.2); the SVD's last right singular vector is the
solution.
"""

from __future__ import annotations

import numpy as np

from kctrack.camera.rig import Rig


def triangulate(rig: Rig, views: list[np.ndarray | None]) -> tuple[np.ndarray, np.ndarray]:
    """3D points ``(K, 3)`` [m] from per-camera detections ``(K, 3)`` (u, v, c) or None.

    Returns the points (NaN where fewer than two cameras saw the keypoint, or
    the point falls behind one of them) and each point's number of views.
    """
    K = next(len(v) for v in views if v is not None)
    rows: list[list[np.ndarray]] = [[] for _ in range(K)]
    for cam, view in zip(rig, views, strict=True):
        if view is None:
            continue
        seen = view[:, 2] > 0
        if not seen.any():
            continue
        xy = np.full((K, 2), np.nan)
        xy[seen] = cam.undistort(view[seen, :2])
        P = np.hstack([cam.R, cam.tvec[:, None]])
        for k in np.flatnonzero(seen):
            w = view[k, 2]
            rows[k].append(w * (xy[k, 0] * P[2] - P[0]))
            rows[k].append(w * (xy[k, 1] * P[2] - P[1]))
    points = np.full((K, 3), np.nan)
    count = np.array([len(r) // 2 for r in rows])
    for k in np.flatnonzero(count >= 2):
        _, _, vt = np.linalg.svd(np.array(rows[k]))
        X = vt[-1]
        if abs(X[3]) > 1e-12:
            points[k] = X[:3] / X[3]
    for cam, view in zip(rig, views, strict=True):  # behind a camera that saw it: no point
        if view is None:
            continue
        seen = (view[:, 2] > 0) & np.isfinite(points[:, 0])
        behind = seen.copy()
        behind[seen] = ~cam.in_front(points[seen])
        points[behind] = np.nan
    return points, count


def reprojection_errors(rig: Rig, points: np.ndarray, views: list[np.ndarray | None]) -> np.ndarray:
    """Per camera and keypoint, the distance [px] from a detection to its point (NaN if none)."""
    out = np.full((len(rig), len(points)), np.nan)
    for c, (cam, view) in enumerate(zip(rig, views, strict=True)):
        if view is None:
            continue
        ok = (view[:, 2] > 0) & np.isfinite(points[:, 0])
        ok[ok] &= cam.in_front(points[ok])
        if ok.any():
            out[c, ok] = np.linalg.norm(cam.project(points[ok]) - view[ok, :2], axis=1)
    return out
