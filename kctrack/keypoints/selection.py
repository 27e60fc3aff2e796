r"""Which detected person is the tracked body, per camera and image.

Detectors list everybody in view, in any order. For each camera the person
whose keypoints lie nearest (median distance) to the body's keypoints
projected at the predicted pose is taken, if that distance is within a gate
proportional to the body's size in the image; the others are ignored.

**Each camera's keypoints count by the person's size in it.** A detector's
errors are a share of the person's size in the image (COCO's keypoint
similarity normalises by the object's scale for this reason), so the same
error in pixels means more in a camera that sees the person small. Each
camera's confidences are multiplied by :math:`(\bar s / s_c)^2`, with
:math:`s_c` the diagonal of the body's projected keypoints' box in camera
c and :math:`\bar s` its median over the cameras: residuals then count as
lengths at the body, and a far camera is not outweighed by near ones.

**Left and right as the body has them.** Detectors mix up a person's sides
now and then, a whole person seen from behind or one pair of limbs seen
from the side. Before people are compared, in each of them a left/right
pair of the map is exchanged when that at least halves its detected points'
summed distance to the predictions (:func:`sides_to_exchange`); a whole
person mirrored comes back whole.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from kctrack.camera.rig import Rig
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.motion.fused_kernels import PackedRig, residuals_and_blocks

#: a person is the body when its median keypoint distance is below this share of
#: the body's projected size (the diagonal of its keypoints' box), or below MIN_GATE px
GATE = 0.25
MIN_GATE = 20.0
#: fewest detected keypoints for a person to be compared at all
MIN_KEYPOINTS = 3


def projected_keypoints(world: np.ndarray, rig: PackedRig) -> np.ndarray:
    """World points ``(K, 3)`` in every camera ``(C, K, 2)`` [px]; NaN behind a camera."""
    n_cam, n_kp = len(rig.rotation), len(world)
    # the reprojection kernel with zero targets returns minus the projections
    points = residuals_and_blocks(
        np.eye(3)[None],
        np.zeros((1, 3)),
        np.zeros(n_cam * n_kp, np.int64),
        np.tile(world, (n_cam, 1)),
        np.repeat(np.arange(n_cam), n_kp),
        rig,
        np.zeros((n_cam * n_kp, 2)),
    )
    uv = -points.residual
    uv[~points.valid] = np.nan
    return uv.reshape(n_cam, n_kp, 2)


def projected_sizes(uv: np.ndarray) -> np.ndarray:
    """Diagonal [px] of the box of each camera's projected points ``(C, K, 2)`` (NaN skipped).

    0 for a camera where every point is NaN.
    """
    hi, lo = np.fmax.reduce(uv, axis=1), np.fmin.reduce(uv, axis=1)
    return np.nan_to_num(np.hypot(*(hi - lo).T), nan=0.0)


def inlier_gate(rig: Rig) -> float:
    """Inlier distance [px]: 3 % of the largest image diagonal, at least 15 px."""
    return max(15.0, 0.03 * max(float(np.hypot(*c.size)) for c in rig))


def size_weights(sizes: Sequence[float]) -> list[float]:
    r"""Per camera :math:`(\bar s / s_c)^2` for the person's sizes ``s_c`` [px] (module doc)."""
    sizes = [max(float(v), 1.0) for v in sizes]
    ref = statistics.median(sizes)  # a handful of cameras: no array needed
    return [(ref / v) ** 2 for v in sizes]


def _medians(people: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """Median distance [px] of each person ``(P, K, 3)`` to ``predicted`` (P, K, 2) or (K, 2).

    Over the keypoints detected and in front of the camera; inf for a person
    with fewer than ``MIN_KEYPOINTS`` of them.
    """
    ok = (people[:, :, 2] > 0) & np.isfinite(predicted[..., 0])
    gap = people[:, :, :2] - predicted
    d = np.where(ok, np.sqrt(gap[..., 0] ** 2 + gap[..., 1] ** 2), np.inf)
    count = ok.sum(axis=1)
    d.sort(axis=1)
    rows = np.arange(len(people))
    lo, hi = np.maximum((count - 1) // 2, 0), np.maximum(count // 2, 0)
    median = 0.5 * (d[rows, lo] + d[rows, hi])
    median[count < MIN_KEYPOINTS] = np.inf
    return median


def best_person(people: np.ndarray, predicted: np.ndarray) -> tuple[int, float]:
    """Index of the person ``(P, K, 3)`` nearest to ``predicted`` (K, 2) and its median [px].

    ``(-1, inf)`` when no person has ``MIN_KEYPOINTS`` detected keypoints in view.
    """
    median = _medians(people, predicted)
    if not len(median) or not np.isfinite(median.min()):
        return -1, np.inf
    k = int(np.argmin(median))
    return k, float(median[k])


#: a left/right pair is exchanged when that takes its summed distance below this share
SWAP_GAIN = 0.5


def mirrored(people: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """``people`` ``(P, K, 3)`` with every left/right pair ``(n, 2)`` exchanged."""
    perm = np.arange(people.shape[1])
    perm[pairs[:, 0]], perm[pairs[:, 1]] = pairs[:, 1], pairs[:, 0]
    return people[:, perm]


def sides_to_exchange(people: np.ndarray, predicted: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Which ``pairs`` ``(n, 2)`` of ``people`` ``(P, K, 3)`` fit the prediction exchanged.

    ``predicted`` is ``(P, K, 2)`` or ``(1, K, 2)``; the answer ``(P, n)`` bools.
    A pair ``(a, b)`` both of whose predictions are in view is exchanged when
    its detected points' summed distance to the other side's predictions is
    below ``SWAP_GAIN`` times that to their own (``|a - p_b| + |b - p_a|``
    against ``|a - p_a| + |b - p_b|``, one term when one side is missed).
    """
    a, b = pairs[:, 0], pairs[:, 1]
    pa, pb = people[..., a, :], people[..., b, :]
    qa, qb = predicted[..., a, :], predicted[..., b, :]
    seen_a, seen_b = pa[..., 2] > 0, pb[..., 2] > 0
    ok = (seen_a | seen_b) & np.isfinite(qa[..., 0]) & np.isfinite(qb[..., 0])

    def gap(x: np.ndarray, y: np.ndarray, seen: np.ndarray) -> np.ndarray:
        return np.where(seen, np.linalg.norm(x[..., :2] - y, axis=-1), 0.0)

    keep = gap(pa, qa, seen_a) + gap(pb, qb, seen_b)
    swap = gap(pa, qb, seen_a) + gap(pb, qa, seen_b)
    return ok & (swap < SWAP_GAIN * keep)


def sides_as_predicted(
    people: np.ndarray, predicted: np.ndarray, pairs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``people`` ``(P, K, 3)`` with the pairs of :func:`sides_to_exchange` exchanged.

    Also returned: how many pairs each person had exchanged ``(P,)``.
    """
    if not len(pairs):
        return people, np.zeros(len(people), np.int64)
    flip = sides_to_exchange(people, predicted, pairs)
    if not flip.any():  # the usual frame: nothing to copy
        return people, np.zeros(len(people), np.int64)
    out = people.copy()
    for n in np.flatnonzero(flip.any(axis=0)):
        a, b = pairs[n]
        rows = flip[:, n]
        out[rows, a], out[rows, b] = people[rows, b], people[rows, a]
    return out, flip.sum(axis=-1)


class ChosenKeypoints(NamedTuple):
    """The tracked body's detections, one row each, and the sides set per camera."""

    camera: np.ndarray
    index: np.ndarray
    uv: np.ndarray
    confidence: np.ndarray
    #: per rig camera, the left/right pairs of its chosen person exchanged (0 without one)
    exchanged: np.ndarray


def select_people(
    keypoints: BodyKeypoints,
    world: np.ndarray,
    rig: PackedRig,
    detections: list[np.ndarray],
) -> ChosenKeypoints | None:
    """The detections of the tracked body, as ``camera, keypoint index, uv, confidence`` rows.

    ``world`` (K, 3) holds the map's points on the body at the predicted pose.
    None when no camera has a person that agrees with it.
    """
    with_people = [(c, p) for c, p in enumerate(detections) if p.size]
    if not with_people:
        return None
    predicted = projected_keypoints(world, rig)
    # every camera's people at once: one gather, one sort
    mapped = keypoints.select(np.concatenate([p for _, p in with_people]))
    owner = np.concatenate([np.full(len(p), c) for c, p in with_people])
    # each person's sides as the body has them, then compared
    mapped, flips = sides_as_predicted(mapped, predicted[owner], keypoints.map.mirror_pairs)
    exchanged = np.zeros(len(detections), np.int64)
    median = _medians(mapped, predicted[owner])
    all_sizes = projected_sizes(predicted)
    cams, idx, uv, conf, sizes = [], [], [], [], []
    for c, _ in with_people:
        mine = np.flatnonzero(owner == c)
        k = mine[np.argmin(median[mine])]
        if not np.isfinite(median[k]):
            continue
        pred = predicted[c]
        size = float(all_sizes[c])
        if median[k] > max(GATE * size, MIN_GATE):
            continue
        person = mapped[k]
        exchanged[c] = flips[k]
        rows = np.flatnonzero((person[:, 2] > 0) & np.isfinite(pred[:, 0]))
        cams.append(np.full(len(rows), c))
        idx.append(rows)
        uv.append(person[rows, :2])
        conf.append(person[rows, 2])
        sizes.append(size)
    if not cams:
        return None
    conf = [c * f for c, f in zip(conf, size_weights(sizes), strict=True)]
    return ChosenKeypoints(
        np.concatenate(cams).astype(np.int64),
        np.concatenate(idx).astype(np.int64),
        np.concatenate(uv),
        np.concatenate(conf),
        exchanged,
    )
