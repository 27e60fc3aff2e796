"""Keypoint test cases shared by the keypoint, OpenPose and init/scale tests."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from kctrack.keypoints.keypoint_map import KeypointMap
from kctrack.simulate.rig import ring_rig


def standing(body, rng, yaw=None, lying=False):
    """A random pose of the bundled human, at a random heading and place."""
    q = body.random_configuration(rng, 0.3)
    roll = np.pi / 2 if lying else 0.0
    yaw = rng.uniform(-np.pi, np.pi) if yaw is None else yaw
    z = 0.3 if lying else 1.0
    M = pin.SE3(pin.rpy.rpyToMatrix(roll, 0, yaw), np.array([*rng.uniform(-0.5, 0.5, 2), z]))
    q[:7] = pin.SE3ToXYZQUAT(M)
    return q


def rig3():
    return ring_rig(3, 3.5, np.array([0.0, 0.0, 0.8]), height=0.5)


def sides_mixed_up(
    kmap: KeypointMap, det: list[np.ndarray], legs: tuple[int, ...], whole: tuple[int, ...]
) -> list[np.ndarray]:
    """``det`` with the legs' sides swapped in cameras ``legs``, the whole person mirrored in
    cameras ``whole`` (as the simulated detector swaps them)."""
    from kctrack.simulate.keypoints import sides_swapped

    out = list(det)
    for c in (*legs, *whole):
        out[c] = np.array([sides_swapped(kmap, p, legs_only=c in legs) for p in det[c]])
    return out
