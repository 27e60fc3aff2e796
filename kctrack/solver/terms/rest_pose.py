r"""The rest-pose prior: among poses that fit the cues equally, the one nearest rest.

:math:`F = \tfrac{w}{2} \sum_j (q_j - \bar q_j)^2 / \sigma_j^2` over the
joints (not the base), :math:`\bar q` the neutral pose and :math:`\sigma_j`
= :data:`REST_STD`, or :data:`SPINE_STD` for a spine joint (:func:`rest_stds`),
a :class:`~kctrack.solver.terms.gaussian.GaussianTerm`.
Keypoints leave some directions unseen: an upper arm's twist when the
forearm is straight, how a bend splits between lumbar and thoracic joints, a
pelvis tilt that the hips and the lumbar joint undo. The prior decides those
and is weak elsewhere: its weight :func:`rest_weight` follows the keypoints'
noise, so exact keypoints still give the exact pose.

The start fit (:mod:`kctrack.fitting.start_pose`) and the scale fit use it
on single images. The tracker adds it to every keypoint update
(``TrackerOptions.rest``): the pose filter's posterior keeps what each
frame's prior said, so after k frames an unseen direction sits at the
average over those frames of the pose nearest rest, with variance about
:math:`\sigma_r^2 / k`, until the filter's random walk (``drift`` per frame)
forgets as fast as it learns, near :math:`k = \sigma_r / \text{drift}`
(700 frames at the defaults, by that arithmetic). Where a cue sees a joint,
its information is many times the prior's and the pull is small.

**The spine is held closer to neutral.** Hips and shoulders show how far
the trunk leans, but hardly how the lean splits between the pelvis's tilt
and the lumbar joint's flexion: the lumbar joint sits 10-15 cm above the hip
centres, so tilting the pelvis moves it a few centimetres, which the
shoulders' lever of half a metre takes up. With one spread for every joint
the split drifts (on the shared balancing trial the pelvis leaned 20-30 deg
back and the lumbar joint flexed 35 deg to undo it). OpenSim's inverse
kinematics as Pose2Sim sets it up decides it the same way a tighter spread
does: a coordinate task holds the lumbar flexion at neutral (weight 0.1 per
rad^2 beside 1-2 per m^2 of marker error, about a 0.1 rad spread at 3 cm of
marker noise), so the lean goes to the pelvis and the hips. The spread
:data:`SPINE_STD` for joints named as the spine's (:data:`SPINE_NAMES`) does
the same, so ``hip_flexion_*`` and ``lumbar_*`` mean what OpenSim's do;
lumbar motion the keypoints do see (a bend with the pelvis held by the
legs) still moves it.
"""

from __future__ import annotations

import numpy as np

from kctrack.body.body import Body
from kctrack.solver.manifold_gaussian import ManifoldGaussian
from kctrack.solver.terms.gaussian import GaussianTerm
from kctrack.solver.terms.keypoints import MIN_SCALE

#: spread of each joint around the neutral pose [rad or m]
REST_STD = 0.7
#: spread of a spine joint around neutral [rad]: about 9 deg (module docstring)
SPINE_STD = 0.15
#: a joint whose name holds one of these words (any case) is a spine joint
SPINE_NAMES = ("lumbar", "thoracic", "spine")


def rest_stds(body: Body, std: float = REST_STD) -> np.ndarray:
    """(nv,): each tangent coordinate's spread around neutral; the base's is unused."""
    stds = np.full(body.nv, std)
    for c in body.coordinates:
        if any(word in c.name.lower() for word in SPINE_NAMES):
            stds[c.idx_v] = min(std, SPINE_STD)
    return stds


def rest_weight(scale: float) -> float:
    """The prior's weight for the keypoints' unfloored robust scale ``scale`` [px].

    ``(scale / MIN_SCALE)^2``, at most 1: keypoints noisier than the 1 px
    floor give 1; exact ones drive it to 0, so they still give the exact pose.
    """
    return min(scale / MIN_SCALE, 1.0) ** 2


def rest_prior(body: Body, weight: float = 1.0, std: float = REST_STD) -> GaussianTerm:
    """The prior of the module docstring: joints around neutral, the base free."""
    W = np.diag(weight / rest_stds(body, std) ** 2)
    if not body.fixed_base:
        W[:6, :6] = 0.0
    return GaussianTerm(ManifoldGaussian(body.model, body.neutral(), W), "rest pose")
