"""Where the detectors' keypoints sit on kctrack's known bodies.

A landmark is a point fixed in a Pinocchio frame (a URDF joint or link name)
at an offset [m] in that frame. Joint keypoints (hips, knees, ankles,
shoulders, elbows, wrists) are the joint centres; head, face, feet and
knuckle keypoints sit on the surface of the part's mesh where a detector
places them: the top of the head, the tip of the nose, the back of the heel,
the tips of the big and small toes, the index and pinky knuckles.

The bundled ``human.urdf`` is z-up with x forward and y to the left;
example-robot-data's human is y-up with x forward and z to the right in its
neutral pose.
"""

from __future__ import annotations

Landmark = tuple[str, tuple[float, float, float]]


def _mirror(side: dict[str, Landmark], axis: int, rename: dict[str, str]) -> dict[str, Landmark]:
    """The other side's landmarks: frame names renamed, offsets mirrored along ``axis``."""
    out = {}
    for name, (frame, offset) in side.items():
        for a, b in rename.items():
            frame = frame.replace(a, b)
        mirrored = list(offset)
        mirrored[axis] = -mirrored[axis]
        out["L" + name[1:]] = (frame, (mirrored[0], mirrored[1], mirrored[2]))
    return out


_HUMAN_RIGHT: dict[str, Landmark] = {
    "RShoulder": ("arm_flex_r", (0.0, 0.0, 0.0)),
    "RElbow": ("elbow_flex_r", (0.0, 0.0, 0.0)),
    "RWrist": ("wrist_flex_r", (0.0, 0.0, 0.0)),
    "RIndex": ("hand_r", (0.0, -0.03, -0.11)),
    "RPinky": ("hand_r", (0.0, 0.03, -0.11)),
    "RHip": ("hip_flexion_r", (0.0, 0.0, 0.0)),
    "RKnee": ("knee_angle_r", (0.0, 0.0, 0.0)),
    "RAnkle": ("ankle_angle_r", (0.0, 0.0, 0.0)),
    "RHeel": ("calcn_r", (-0.05, 0.0, -0.075)),
    "RBigToe": ("calcn_r", (0.17, 0.02, -0.07)),
    "RSmallToe": ("calcn_r", (0.15, -0.03, -0.07)),
    "REye": ("head", (0.1, -0.035, 0.15)),
    "REar": ("head", (0.01, -0.08, 0.13)),
}

_ERD_RIGHT: dict[str, Landmark] = {
    "RShoulder": ("right_shoulder_Z", (0.0, 0.0, 0.0)),
    "RElbow": ("right_elbow_Z", (0.0, 0.0, 0.0)),
    "RWrist": ("right_wrist_Z", (0.0, 0.0, 0.0)),
    "RIndex": ("right_wrist_X", (0.01, -0.1, 0.035)),
    "RPinky": ("right_wrist_X", (0.01, -0.1, -0.035)),
    "RHip": ("right_hip_Z", (0.0, 0.0, 0.0)),
    "RKnee": ("right_knee_Z", (0.0, 0.0, 0.0)),
    "RAnkle": ("right_ankle_Z", (0.0, 0.0, 0.0)),
    "RHeel": ("right_ankle_X", (-0.055, -0.06, 0.0)),
    "RBigToe": ("right_ankle_X", (0.2, -0.06, -0.025)),
    "RSmallToe": ("right_ankle_X", (0.18, -0.06, 0.035)),
    "REye": ("middle_cervical_Y", (0.075, 0.15, 0.035)),
    "REar": ("middle_cervical_Y", (0.0, 0.13, 0.085)),
}

#: landmarks per known body, keyed by the name kctrack knows the body by
LANDMARKS: dict[str, dict[str, Landmark]] = {
    "human": _HUMAN_RIGHT
    | _mirror(_HUMAN_RIGHT, 1, {"_r": "_l"})
    | {
        "Hip": ("pelvis", (0.0, 0.0, -0.07)),
        "Neck": ("neck_flexion", (0.0, 0.0, 0.0)),
        "Head": ("head", (0.02, 0.0, 0.25)),
        "Nose": ("head", (0.12, 0.0, 0.12)),
    },
    "erd_human": _ERD_RIGHT
    | _mirror(_ERD_RIGHT, 2, {"right_": "left_"})
    | {
        "Hip": ("root_joint", (0.023, -0.1, 0.0)),
        "Neck": ("middle_cervical_Z", (0.0, 0.0, 0.0)),
        "Head": ("middle_cervical_Y", (0.0, 0.25, 0.0)),
        "Nose": ("middle_cervical_Y", (0.09, 0.12, 0.0)),
    },
}
