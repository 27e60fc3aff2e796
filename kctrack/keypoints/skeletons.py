"""Keypoint orders of the common 2D pose detectors, as Pose2Sim's skeletons name them.

Each skeleton maps a position in ``pose_keypoints_2d`` (0-based) to a
keypoint name. Only the keypoints with an anatomical landmark on the body
(:mod:`kctrack.keypoints.landmarks`) are listed; face and finger points that
a body model cannot place are left out (a user's own map can add them).
"""

from __future__ import annotations

_COCO_17 = {
    0: "Nose",
    1: "LEye",
    2: "REye",
    3: "LEar",
    4: "REar",
    5: "LShoulder",
    6: "RShoulder",
    7: "LElbow",
    8: "RElbow",
    9: "LWrist",
    10: "RWrist",
    11: "LHip",
    12: "RHip",
    13: "LKnee",
    14: "RKnee",
    15: "LAnkle",
    16: "RAnkle",
}

#: position -> name, per skeleton (Pose2Sim's ``pose_model`` names).
SKELETONS: dict[str, dict[int, str]] = {
    "COCO_17": dict(_COCO_17),
    "HALPE_26": _COCO_17
    | {
        17: "Head",
        18: "Neck",
        19: "Hip",
        20: "LBigToe",
        21: "RBigToe",
        22: "LSmallToe",
        23: "RSmallToe",
        24: "LHeel",
        25: "RHeel",
    },
    "BODY_25B": _COCO_17
    | {
        17: "Neck",
        18: "Head",
        19: "LBigToe",
        20: "LSmallToe",
        21: "LHeel",
        22: "RBigToe",
        23: "RSmallToe",
        24: "RHeel",
    },
    "BODY_25": {
        0: "Nose",
        1: "Neck",
        2: "RShoulder",
        3: "RElbow",
        4: "RWrist",
        5: "LShoulder",
        6: "LElbow",
        7: "LWrist",
        8: "Hip",
        9: "RHip",
        10: "RKnee",
        11: "RAnkle",
        12: "LHip",
        13: "LKnee",
        14: "LAnkle",
        15: "REye",
        16: "LEye",
        17: "REar",
        18: "LEar",
        19: "LBigToe",
        20: "LSmallToe",
        21: "LHeel",
        22: "RBigToe",
        23: "RSmallToe",
        24: "RHeel",
    },
    # COCO-WholeBody (RTMW, RTMPose wholebody): body, feet, and the index and pinky
    # knuckles (MCP joints) of each hand
    "COCO_133": _COCO_17
    | {
        17: "LBigToe",
        18: "LSmallToe",
        19: "LHeel",
        20: "RBigToe",
        21: "RSmallToe",
        22: "RHeel",
        96: "LIndex",
        108: "LPinky",
        117: "RIndex",
        129: "RPinky",
    },
}
SKELETONS["HALPE_136"] = (
    SKELETONS["HALPE_26"]
    | {99: "LIndex", 111: "LPinky"}
    | {
        120: "RIndex",
        132: "RPinky",
    }
)
SKELETONS["COCO"] = SKELETONS["COCO_17"]

#: Pose2Sim's other spellings (its RTMPose models: body_with_feet, whole_body, body)
ALIASES = {
    "BODY_25B": ("OPENPOSE_BODY_25B",),
    "HALPE_26": ("BODY_WITH_FEET",),
    "COCO_133": ("WHOLE_BODY", "WHOLE_BODY_WRIST", "COCO_133_WRIST"),
    "COCO_17": ("BODY",),
}


#: how many keypoints each skeleton's detector lists per person
KEYPOINT_COUNTS = {
    "HALPE_26": 26,
    "BODY_25B": 25,
    "BODY_25": 25,
    "COCO_17": 17,
    "COCO": 17,
    "COCO_133": 133,
    "HALPE_136": 136,
}


def skeleton_from_count(count: int) -> str | None:
    """The skeleton implied by a keypoint count (contract section 7), None if none is.

    The first of :data:`KEYPOINT_COUNTS` with that count: 25 is BODY_25B,
    Pose2Sim's OpenPose model; 17 is COCO_17.
    """
    return next((name for name, n in KEYPOINT_COUNTS.items() if n == count), None)
