r"""Where the subject's keypoints sit on its segments, fitted like a motion-capture marker set.

A detector's "hip" is not the hip joint centre, and where it lands on a
segment differs between detectors and between people. Each keypoint ``k``
is the point :math:`p_k = R_j (s_j\, l_k + \delta_k) + t_j` of its joint
``j``: :math:`l_k` the bundled landmark (:mod:`kctrack.keypoints.landmarks`),
:math:`s_j` its part's fitted size factor and :math:`\delta_k` [m, in the
joint frame] the subject's own offset from it. The offsets are fitted with
the segment factors and every image's pose (:func:`kctrack.fitting.scale.fit_scale`),
as OpenSim's scaling places a subject's markers, under the prior

.. math::

    \delta_k \sim N(0, \sigma_\delta^2 I), \qquad \sigma_\delta = 3\ \mathrm{cm},

the spread of a joint centre's distance to the skin point a detector marks
(centimetres, not millimetres): what the images do not tell stays at the
landmark. Over many images in different poses the offset of a keypoint is
distinguished from its joint's angle; on one image it is not (the prior then
decides).

**Left and right alike.** A detector has no side, and people are nearly
symmetric, so a left keypoint's offset is the mirror image of its right
one's, up to :data:`SYMMETRY_STD`:

.. math::

    \delta_a - M_{ab}\, \delta_b \sim N(0, \sigma_s^2 I), \qquad
    M_{ab} = R_a^\top S R_b,

:math:`R_a, R_b` the pair's joint rotations at the neutral pose and
:math:`S` the reflection across the body's sagittal plane (its normal the
mean direction between the pairs at neutral). Without it a pelvis yawed by
some degrees fits as well with the hips' offsets shifted one forward and one
back (opposite, not mirrored), and the offsets take the yaw of the detected
hips away from the pelvis.

The derivative of a keypoint's pixel :math:`x_k` with respect to its offset
is :math:`\partial x_k / \partial X \cdot R_j`; it is taken here by central
differences of the projection along each of the joint's three axes, all
keypoints at once (each moves only its own pixel).
"""

from __future__ import annotations

import numpy as np

from kctrack.body.body import Body
from kctrack.keypoints.keypoint_map import BodyKeypoints, KeypointMap
from kctrack.keypoints.selection import projected_keypoints
from kctrack.motion.fused_kernels import PackedRig
from kctrack.motion.point_velocity import placements_arrays

#: the prior's spread of a keypoint's offset from its bundled landmark, per axis [m], at
#: the start, and the range its estimate from the images is kept in
LANDMARK_STD = 0.03
SPREAD_RANGE = (0.002, 0.05)
#: the spread of a left keypoint's offset from its mirrored right one's, per axis [m]
SYMMETRY_STD = 0.005


def with_offsets(kp: BodyKeypoints, delta: np.ndarray) -> BodyKeypoints:
    """``kp`` with each keypoint moved by ``delta`` (K, 3) [m] in its joint's frame."""
    return BodyKeypoints(kp.map, kp.joint, kp.local + delta)


def mirror_difference(body: Body, kp: BodyKeypoints) -> np.ndarray:
    r"""``(3 P, 3 K)``: ``D @ delta.ravel()`` stacks the pairs' :math:`\delta_a - M_{ab} \delta_b`.

    One block row per mirror pair (none without pairs).
    """
    pairs = kp.map.mirror_pairs
    D = np.zeros((3 * len(pairs), 3 * len(kp)))
    if not len(pairs):
        return D
    world = kp.world_points(body, body.neutral())  # the body at neutral, symmetric
    R, _ = placements_arrays(body.joint_placements(kp.joint, body.scratch(body.neutral())))
    across = world[pairs[:, 0]] - world[pairs[:, 1]]
    across *= np.sign(across @ across[np.argmax(np.linalg.norm(across, axis=1))])[:, None]
    n = across.sum(axis=0)
    n /= np.linalg.norm(n)
    S = np.eye(3) - 2.0 * np.outer(n, n)
    for i, (a, b) in enumerate(pairs):
        D[3 * i : 3 * i + 3, 3 * a : 3 * a + 3] = np.eye(3)
        D[3 * i : 3 * i + 3, 3 * b : 3 * b + 3] = -R[a].T @ S @ R[b]
    return D


def offset_precision(D: np.ndarray, spread: float) -> np.ndarray:
    """``(3 K, 3 K)``: the offsets' prior information, spread and symmetry (module docstring)."""
    return np.eye(D.shape[1]) / spread**2 + D.T @ D / SYMMETRY_STD**2


def offset_jacobian(
    body: Body, kp: BodyKeypoints, rig: PackedRig, q: np.ndarray, h: float = 1e-5
) -> np.ndarray:
    """``(C, K, 2, 3)``: each keypoint's pixel in each camera per metre of its offset.

    NaN where the keypoint is behind the camera.
    """
    world = kp.world_points(body, q)
    R, _ = placements_arrays(body.joint_placements(kp.joint, body.scratch(q)))
    out = np.empty((len(rig.rotation), len(kp), 2, 3))
    for a in range(3):
        step = h * R[:, :, a]  # the joint's axis a in the world, per keypoint
        plus = projected_keypoints(world + step, rig)
        minus = projected_keypoints(world - step, rig)
        out[..., a] = (plus - minus) / (2 * h)
    return out


def offset_spread(delta: np.ndarray, covariance: np.ndarray, spread: float) -> float:
    r"""The offsets' spread re-estimated from the images (MacKay's evidence update).

    With :math:`\Sigma` the offsets' posterior covariance under the spread
    :math:`\sigma` (every pose marginalised), :math:`\gamma = \sum_i (1 -
    \Sigma_{ii} / \sigma^2)` counts the offset components the images
    determine, and :math:`\sigma^2 \leftarrow \|\delta\|^2 / \gamma`. Where
    the keypoints sit at their landmarks the offsets fitted are noise, and the
    spread shrinks towards ``SPREAD_RANGE[0]``; where they do not, it stays.
    """
    gamma = float(np.sum(1.0 - np.diag(covariance) / spread**2))
    if gamma <= 1.0:
        return spread
    estimate = float(np.sqrt(np.sum(delta**2) / gamma))
    return float(np.clip(estimate, *SPREAD_RANGE))


def fitted_map(body: Body, kp: BodyKeypoints) -> KeypointMap:
    """The map whose offsets put each keypoint at ``kp.local`` of its joint on ``body``.

    Each keypoint keeps its frame (a joint or link name); its offset is
    ``kp.local`` expressed in that frame, so the map reads as the contract's
    keypoint map TOML (section 5) of the subject.
    """
    model = body.model
    offsets = []
    for frame, local in zip(kp.map.frames, kp.local, strict=True):
        f = model.frames[model.getFrameId(frame)]
        offsets.append(f.placement.actInv(np.asarray(local, dtype=float)))
    m = kp.map
    return KeypointMap(m.names, m.indices, m.frames, np.array(offsets).reshape(-1, 3), m.source)
