r"""Which cameras' detections of a keypoint agree with one another.

A detector errs now and then by far more than its noise, in one camera
at a time: a hip put on the hand in front of it, a knee on the other knee.
The body's robust loss down-weighs such a detection only once the body is
already near the truth; before that it pulls the whole chain (a pelvis
turned to meet one camera's wrong hip). Several cameras tell which
detection is wrong without the body: the others agree on a point and it
does not.

For each keypoint seen by :math:`n \ge 3` cameras, the detections are
triangulated (confidence-weighted DLT, :mod:`kctrack.keypoints.triangulation`)
and each camera's disagreement is measured *at the body*: the distance
between its undistorted normalised detection :math:`x_c` and the point's
:math:`\hat x_c = (R_c X + t_c)_{1,2} / (R_c X + t_c)_3`, times the point's
depth :math:`z_c`,

.. math::

    e_c = z_c\, \lVert x_c - \hat x_c \rVert \quad [\mathrm{m}],

the distance from the point to the camera's ray through the detection,
to first order. Where every :math:`e_c \le` :data:`GATE`, all agree.
Otherwise the subsets of :math:`n - 1` cameras are tried, then
:math:`n - 2`, down to two (at most :data:`MAX_OUTLIERS` left out): the
first size with a subset whose every camera is within the gate keeps its
best one (the smallest largest error), and the cameras outside it disagree.
A keypoint no subset agrees on keeps every detection: nothing tells which
is wrong. Two cameras never decide: each is as right as the other.

This is Pose2Sim's camera exclusion (cameras left out while the
reprojection exceeds 15 px, `Pagnon et al. 2021`), with the gate in metres
at the body instead of pixels, so it reads the same at any resolution and
distance: 15 px at Pose2Sim's demo's 3.3 m and 1680 px focal length is
3 cm. The gate is a bound on a detector's error at the body, a few
centimetres (a keypoint's error on COCO-trained detectors is about 2-3 % of
a person's height), not a noise level.
"""

from __future__ import annotations

import itertools
from functools import lru_cache

import numpy as np

from kctrack.camera.rig import Rig

#: largest distance [m] at the body from a camera's ray to the others' point (module docstring)
GATE = 0.04
#: at most this many cameras left out of one keypoint's consensus
MAX_OUTLIERS = 3


@lru_cache(maxsize=16)
def _subsets(n_cameras: int) -> tuple[np.ndarray, np.ndarray]:
    """Every subset of at least two cameras, largest first: masks (S, C) and sizes (S,)."""
    masks = [
        np.isin(np.arange(n_cameras), combo)
        for size in range(n_cameras, 1, -1)
        for combo in itertools.combinations(range(n_cameras), size)
    ]
    masks_a = np.array(masks, bool).reshape(-1, n_cameras)
    return masks_a, masks_a.sum(axis=1)


def _worst(
    P: np.ndarray, xy: np.ndarray, conf: np.ndarray, masks: np.ndarray, k_idx: np.ndarray
) -> np.ndarray:
    """(M,): each subset's largest distance [m] at the body from its own DLT point.

    ``P`` (C, 3, 4) the cameras' [R | t]; ``xy`` (C, K, 2) normalised detections,
    ``conf`` (C, K) their weights; ``masks`` (M, C) the subsets, ``k_idx`` (M,) their keypoints.
    """
    w = np.where(masks, conf[:, k_idx].T, 0.0)  # (M, C): cameras outside a subset weigh 0
    x, y = xy[:, k_idx, 0].T, xy[:, k_idx, 1].T
    rows = np.concatenate(
        [
            w[..., None] * (x[..., None] * P[None, :, 2] - P[None, :, 0]),
            w[..., None] * (y[..., None] * P[None, :, 2] - P[None, :, 1]),
        ],
        axis=1,
    )  # (M, 2C, 4)
    # the DLT's point: the normal matrix's eigenvector of the smallest eigenvalue
    Xh = np.linalg.eigh(np.einsum("mri,mrj->mij", rows, rows))[1][:, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        X = Xh[:, :3] / Xh[:, 3:]
        cam_pts = np.einsum("cij,mj->mci", P[:, :, :3], X) + P[None, :, :, 3]  # (M, C, 3)
        z = cam_pts[..., 2]
        e = z * np.hypot(x - cam_pts[..., 0] / z, y - cam_pts[..., 1] / z)
    e = np.where(masks, np.where(z > 0, e, np.inf), 0.0)
    return np.nan_to_num(e.max(axis=1), nan=np.inf, posinf=np.inf)


def agreeing(rig: Rig, views: np.ndarray) -> np.ndarray:
    """(C, K) bool: the detections that agree with the others' (module docstring).

    ``views`` (C, K, 3): per rig camera the person's detections (u, v, c) [px],
    confidence 0 where not detected. A detection not tested (fewer than three
    cameras saw its keypoint, or its pixel is not finite) counts as agreeing;
    one not detected does not.
    """
    n_cam, n_kp = views.shape[:2]
    out = views[:, :, 2] > 0
    seen = out & np.isfinite(views[:, :, :2]).all(axis=2)  # a pixel that is no number: no vote
    xy = np.zeros((n_cam, n_kp, 2))
    for c, cam in enumerate(rig):
        if seen[c].any():
            xy[c, seen[c]] = cam.undistort(views[c, seen[c], :2])
    seen &= np.isfinite(xy).all(axis=2)
    xy[~seen] = 0.0
    tested = np.flatnonzero(seen.sum(axis=0) >= 3)
    if not len(tested):
        return out
    P = np.array([np.hstack([cam.R, cam.tvec[:, None]]) for cam in rig])  # (C, 3, 4)
    conf = np.where(seen, views[:, :, 2], 0.0)
    # first every camera that saw it: most keypoints agree, and need no subset
    tested = tested[_worst(P, xy, conf, seen[:, tested].T, tested) > GATE]
    if not len(tested):
        return out
    masks, sizes = _subsets(n_cam)
    # the smaller subsets of each keypoint's cameras, with at most MAX_OUTLIERS left out
    n_seen = seen[:, tested].sum(axis=0)
    inside = ~(masks[:, :, None] & ~seen[None, :, tested]).any(axis=1)  # (S, T)
    inside &= (sizes[:, None] >= n_seen[None] - MAX_OUTLIERS) & (sizes[:, None] < n_seen[None])
    s_idx, t_idx = np.nonzero(inside)  # largest subsets first
    worst = _worst(P, xy, conf, masks[s_idx], tested[t_idx])
    for t, k in enumerate(tested):
        mine = np.flatnonzero(t_idx == t)
        ok = mine[worst[mine] <= GATE]
        if not len(ok):
            continue
        level = ok[sizes[s_idx[ok]] == sizes[s_idx[ok[0]]]]
        out[:, k] = masks[s_idx[level[np.argmin(worst[level])]]]
    return out
