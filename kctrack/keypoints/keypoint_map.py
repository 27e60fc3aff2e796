"""Keypoint maps: which point of the body each detector keypoint is (contract section 5).

A map lists, per keypoint, its position ``index`` in ``pose_keypoints_2d``,
a Pinocchio ``frame`` (a URDF joint or link name) and an ``offset`` [m] in
that frame. On a body it becomes :class:`BodyKeypoints`: each keypoint as a
point fixed in a Pinocchio joint frame, ``p_j = jMf offset``, ready for the
reprojection kernels.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kctrack.body.body import Body
from kctrack.exceptions import InputError, UnknownName
from kctrack.keypoints.landmarks import LANDMARKS
from kctrack.keypoints.skeletons import ALIASES, SKELETONS
from kctrack.motion.point_velocity import placements_arrays

#: a side in a keypoint name: ``left_knee`` / ``RIGHT_WRIST``, ``LHip``, ``knee_l``
_SIDE = re.compile(
    r"(?<![A-Za-z])(?:[Ll]eft|[Rr]ight|LEFT|RIGHT)(?![a-z])|^[LR](?=[A-Z])|(?<=_)[lr]$"
)
_OTHER = {"L": "R", "R": "L", "l": "r", "r": "l", "left": "right", "right": "left",
          "Left": "Right", "Right": "Left", "LEFT": "RIGHT", "RIGHT": "LEFT"}  # fmt: skip


def mirror_name(name: str) -> str | None:
    """The name of ``name``'s other side (``LHip`` -> ``RHip``), or None for a midline point."""
    m = _SIDE.search(name)
    return None if m is None else name[: m.start()] + _OTHER[m[0]] + name[m.end() :]


@dataclass(frozen=True)
class KeypointMap:
    """Keypoints ``names`` (K,), detector ``indices`` (K,), ``frames`` (K,), ``offsets`` (K, 3)."""

    names: tuple[str, ...]
    indices: np.ndarray
    frames: tuple[str, ...]
    offsets: np.ndarray
    source: str = ""

    def __post_init__(self) -> None:
        dup = {i for i in self.indices.tolist() if list(self.indices).count(i) > 1}
        if dup:
            raise InputError(f"keypoint map lists index {sorted(dup)[0]} twice", self.source)
        if np.any(self.indices < 0):
            raise InputError("keypoint indices must be >= 0", self.source)

    def __len__(self) -> int:
        return len(self.names)

    @functools.cached_property
    def mirror_pairs(self) -> np.ndarray:
        """``(n, 2)`` indices of the keypoints that are each other's mirror image.

        Pairs by name: ``LHip``/``RHip``, ``left_knee``/``right_knee``,
        ``wrist_l``/``wrist_r`` (what detectors call their sides).
        """
        index = {n: k for k, n in enumerate(self.names)}
        pairs = [(k, index[m]) for k, n in enumerate(self.names)
                 if (m := mirror_name(n)) is not None and m in index and index[m] > k]  # fmt: skip
        return np.array(pairs, dtype=np.int64).reshape(-1, 2)

    def on_body(self, body: Body) -> BodyKeypoints:
        """The keypoints as points of Pinocchio joints; unknown frame names are refused."""
        model = body.model
        joints, local = [], []
        for name, frame, offset in zip(self.names, self.frames, self.offsets, strict=True):
            if not model.existFrame(frame):
                known = [f.name for f in model.frames if f.type in (pin.JOINT, pin.BODY)]
                raise InputError(
                    f"keypoint {name!r}: {UnknownName('frame', frame, known)}", self.source
                )
            f = model.frames[model.getFrameId(frame)]
            joints.append(f.parentJoint)
            local.append(f.placement.act(np.asarray(offset, dtype=float)))
        return BodyKeypoints(self, np.array(joints, dtype=np.int64), np.array(local).reshape(-1, 3))


@dataclass(frozen=True)
class BodyKeypoints:
    """A map on a body: ``joint`` (K,) Pinocchio joint ids, ``local`` (K, 3) points in them [m]."""

    map: KeypointMap
    joint: np.ndarray
    local: np.ndarray

    def __len__(self) -> int:
        return len(self.joint)

    def world_points(self, body: Body, q: np.ndarray) -> np.ndarray:
        """The keypoints' world positions (K, 3) [m] at ``q``."""
        R, t = placements_arrays(body.joint_placements(self.joint, body.scratch(q)))
        return np.einsum("kij,kj->ki", R, self.local) + t

    def select(self, people: np.ndarray) -> np.ndarray:
        """The mapped keypoints of detections ``(P, N, 3)`` -> ``(P, K, 3)``; absent -> c = 0."""
        out = np.zeros((people.shape[0], len(self), 3))
        inside = self.map.indices < people.shape[1]
        out[:, inside] = people[:, self.map.indices[inside]]
        return out


def body_kind(body: Body) -> str | None:
    """The known body whose landmark frames all exist in ``body`` (a scaled one too), or None."""
    for kind, landmarks in LANDMARKS.items():
        if all(body.model.existFrame(frame) for frame, _ in landmarks.values()):
            return kind
    return None


def skeleton_name(name: str) -> str | None:
    """The canonical skeleton name of ``name`` (case-insensitive, Pose2Sim aliases), or None."""
    upper = name.upper()
    if upper in SKELETONS:
        return upper
    for canonical, aliases in ALIASES.items():
        if upper in aliases:
            return canonical
    return None


@functools.lru_cache(maxsize=4)
def _reference_sizes(kind: str) -> dict[str, float]:
    """Bounding-box diagonal [m] of each part of the known body ``kind``, by joint name."""
    from kctrack.data import body_urdf

    ref = Body.from_urdf(body_urdf(kind))
    return {p.name: float(np.linalg.norm(np.ptp(p.mesh.vertices, axis=0))) for p in ref.parts}


def _size_factors(body: Body, kind: str) -> dict[int, float]:
    """Per Pinocchio joint of ``body``, its part's size over the known body's (1 if unknown).

    A body written by ``kctrack scale`` has its meshes scaled with its
    segments, so a landmark's offset scales by its part's factor.
    """
    sizes = _reference_sizes(kind)
    out = {}
    for p in body.parts:
        if p.name in sizes and sizes[p.name] > 0:
            out[p.joint_id] = float(np.linalg.norm(np.ptp(p.mesh.vertices, axis=0))) / sizes[p.name]
    return out


def named_map(skeleton: str, body: Body) -> KeypointMap:
    """The bundled map of ``skeleton`` on ``body`` (the bundled human or example-robot-data's).

    On a scaled body (``kctrack scale``) each landmark offset is scaled with
    the mesh of the part it sits on.
    """
    canonical = skeleton_name(skeleton)
    if canonical is None:
        raise UnknownName("skeleton", skeleton, SKELETONS)
    kind = body_kind(body)
    if kind is None:
        raise InputError(
            f"no bundled keypoint map fits this body (known: {', '.join(LANDMARKS)}); "
            "give a keypoint map TOML (--keypoint-map)",
            body.urdf_path,
        )
    landmarks = LANDMARKS[kind]
    entries = [(i, n) for i, n in sorted(SKELETONS[canonical].items()) if n in landmarks]
    factors = _size_factors(body, kind)
    model = body.model
    frames = tuple(landmarks[n][0] for _, n in entries)
    scale = [factors.get(model.frames[model.getFrameId(f)].parentJoint, 1.0) for f in frames]
    offsets = np.array([landmarks[n][1] for _, n in entries], dtype=float).reshape(-1, 3)
    return KeypointMap(
        names=tuple(n for _, n in entries),
        indices=np.array([i for i, _ in entries], dtype=np.int64),
        frames=frames,
        offsets=offsets * np.array(scale)[:, None],
        source=f"{kind}/{canonical}",
    )
