r"""Smoothing that never fits an image's keypoints worse than the filter did.

The fixed-lag smoother (:mod:`kctrack.tracking.smoother`) corrects each pose
with the images after it, through the displacement steps' linearised
model. Where that model is off (real flow is biased, a first image's pose
comes from a start fit and not from a step), the correction can move a pose
away from what its own image shows. So each smoothed pose :math:`q^s_f` is
held to its image's evidence: with :math:`e(q)` the median distance [px] of
the image's chosen detections to the body's keypoints at :math:`q` (the
people chosen at the filter's pose :math:`q_f`),

.. math::

    q_f \oplus \alpha^\ast (q^s_f \ominus q_f), \qquad
    \alpha^\ast = \max\{\alpha \in \{1, \tfrac12, \tfrac14, \tfrac18, 0\} :
    e(q_f \oplus \alpha (q^s_f \ominus q_f)) \le e(q_f)\}

is what is kept, with :math:`e(\cdot) \le 1.25\, e(q_f)` read for
:math:`\le e(q_f)`: the smoothed pose itself where it fits about as well,
else the furthest point towards it on the geodesic that does. The margin is
the detections' own noise: a pose nearer the truth fits noisy keypoints a
little worse than the filter's, which follows them. Measured: on
``benchmarks/run_accuracy.py``'s render a strict bound cost 10 % of the
joint-centre accuracy (3.41 to 3.73 mm; 1.1 and 1.25 keep 3.42 and 3.41);
on the shared real trial 1.1 raised the jitter from 2.60 to 3.24 mm/image^2
and 1.25 keeps 2.61, the reprojection the same. What it stops is a smoothed
pose that leaves its image (a first image moved from 15 to 27 px).

The same geodesic holds a smoothed pose to the tracker's constraints
(:func:`held_to_constraints`): the smoother's linear correction knows
nothing of a floor, so a pose it pushes through one comes back towards the
filter's, which keeps out of it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
import pinocchio as pin

from kctrack.body.body import Body
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.selection import projected_keypoints, select_people
from kctrack.motion.fused_kernels import PackedRig
from kctrack.solver.gauss_newton import FEASIBLE

#: the shares of the smoother's correction tried, largest first
SHARES = (1.0, 0.5, 0.25, 0.125)
#: how much above the filter's distance a smoothed pose may fit its image (module docstring)
TOLERANCE = 1.25


def keypoint_distance(
    body: Body,
    kp: BodyKeypoints,
    rig: PackedRig,
    q: np.ndarray,
    rows: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> float:
    """Median distance [px] of the detections ``rows`` = (camera, keypoint, uv) to ``q``'s."""
    camera, index, uv = rows
    pred = projected_keypoints(kp.world_points(body, q), rig)[camera, index]
    d = np.linalg.norm(pred - uv, axis=1)
    d = d[np.isfinite(d)]
    return float(np.median(d)) if len(d) else float("nan")


def held_to_evidence(
    body: Body,
    kp: BodyKeypoints,
    rig: PackedRig,
    q_filtered: np.ndarray,
    q_smoothed: np.ndarray,
    detections: list[np.ndarray] | None,
) -> np.ndarray:
    """The smoothed pose, or the furthest one towards it that fits no worse (module docstring)."""
    if not detections:
        return q_smoothed
    chosen = select_people(kp, kp.world_points(body, q_filtered), rig, detections)
    if chosen is None:
        return q_smoothed
    rows = (chosen.camera, chosen.index, chosen.uv)
    bound = keypoint_distance(body, kp, rig, q_filtered, rows)
    if not np.isfinite(bound):
        return q_smoothed
    return furthest_towards(
        body,
        q_filtered,
        q_smoothed,
        lambda q: keypoint_distance(body, kp, rig, q, rows) <= TOLERANCE * bound,
    )


def furthest_towards(
    body: Body, q_filtered: np.ndarray, q_smoothed: np.ndarray, ok: Callable[[np.ndarray], bool]
) -> np.ndarray:
    """The furthest share (:data:`SHARES`) of ``q_filtered -> q_smoothed`` that is ``ok``.

    ``q_filtered`` itself when none is.
    """
    step = pin.difference(body.model, q_filtered, q_smoothed)
    for share in SHARES:
        q = q_smoothed if share == 1.0 else body.clip(body.integrate(q_filtered, share * step))
        if ok(q):
            return q
    return q_filtered


class Constrained(Protocol):
    """What :func:`held_to_constraints` needs of a tracker."""

    body: Body

    def violation(self, q: np.ndarray) -> float:
        """How far ``q`` lies outside the constraints (0: inside)."""
        ...


def held_to_constraints(tracker: Constrained, q_filtered: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``q``, or the furthest pose towards it from ``q_filtered`` no further outside."""
    bound = max(tracker.violation(q_filtered), FEASIBLE)
    return furthest_towards(tracker.body, q_filtered, q, lambda q: tracker.violation(q) <= bound)
