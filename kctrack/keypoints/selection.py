"""Which detected person is the tracked body, per camera and image.

Detectors list everybody in view, in any order. For each camera the person
whose keypoints lie nearest (median distance) to the body's keypoints
projected at the predicted pose is taken, if that distance is within a gate
proportional to the body's size in the image; the others are ignored.
"""

from __future__ import annotations

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.calibration import Rig
from kctrack.keypoints.keypoint_map import BodyKeypoints

#: a person is the body when its median keypoint distance is below this share of
#: the body's projected size (the diagonal of its keypoints' box), or below MIN_GATE px
GATE = 0.25
MIN_GATE = 20.0
#: fewest detected keypoints for a person to be compared at all
MIN_KEYPOINTS = 3


def projected_keypoints(
    keypoints: BodyKeypoints, body: Body, rig: Rig, q: np.ndarray
) -> list[np.ndarray | None]:
    """The body's keypoints at ``q`` in every camera ``(K, 2)``; NaN rows behind the camera."""
    world = keypoints.world_points(body, q)
    out: list[np.ndarray | None] = []
    for cam in rig:
        front = cam.in_front(world)
        uv = np.full((len(world), 2), np.nan)
        if front.any():
            uv[front] = cam.project(world[front])
        out.append(uv)
    return out


def best_person(people: np.ndarray, predicted: np.ndarray) -> tuple[int, float]:
    """Index of the person ``(P, K, 3)`` nearest to ``predicted`` (K, 2) and its median [px]."""
    best, best_d = -1, np.inf
    for k, person in enumerate(people):
        ok = (person[:, 2] > 0) & np.isfinite(predicted[:, 0])
        if np.count_nonzero(ok) < MIN_KEYPOINTS:
            continue
        d = float(np.median(np.linalg.norm(person[ok, :2] - predicted[ok], axis=1)))
        if d < best_d:
            best, best_d = k, d
    return best, best_d


def select_people(
    keypoints: BodyKeypoints,
    body: Body,
    rig: Rig,
    q_pred: np.ndarray,
    detections: list[np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The detections of the tracked body: ``camera, keypoint index, uv, confidence`` rows.

    None when no camera has a person that agrees with the body at ``q_pred``.
    """
    predicted = projected_keypoints(keypoints, body, rig, q_pred)
    cams, idx, uv, conf = [], [], [], []
    for c, people in enumerate(detections):
        if not people.size:
            continue
        mapped = keypoints.select(people)
        pred = predicted[c]
        k, d = best_person(mapped, pred)
        if k < 0:
            continue
        finite = pred[np.isfinite(pred[:, 0])]
        size = float(np.linalg.norm(finite.max(axis=0) - finite.min(axis=0)))
        if d > max(GATE * size, MIN_GATE):
            continue
        person = mapped[k]
        ok = (person[:, 2] > 0) & np.isfinite(pred[:, 0])
        rows = np.flatnonzero(ok)
        cams.append(np.full(len(rows), c))
        idx.append(rows)
        uv.append(person[rows, :2])
        conf.append(person[rows, 2])
    if not cams:
        return None
    return (
        np.concatenate(cams).astype(np.int64),
        np.concatenate(idx).astype(np.int64),
        np.concatenate(uv),
        np.concatenate(conf),
    )
