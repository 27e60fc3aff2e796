"""2D keypoint detections in OpenPose JSON, laid out as Pose2Sim lays them out (contract 5).

A keypoint folder holds one subfolder per camera, each with one JSON file per
image; the image index is the last group of digits of the file name. Files
are read when their frame is asked for, so a long recording is never held in
memory.
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kctrack.camera.rig import Rig
from kctrack.exceptions import InputError


class KeypointError(InputError):
    """A keypoint folder or OpenPose JSON file that is malformed."""


def _normalized(name: str) -> str:
    """A camera or folder name with a ``_json`` suffix dropped, lower case, alphanumerics only."""
    name = re.sub(r"_json$", "", name, flags=re.IGNORECASE)
    return re.sub(r"[^0-9a-z]", "", name.lower())


def _frame_index(path: Path) -> int | None:
    groups = re.findall(r"\d+", path.stem)
    return int(groups[-1]) if groups else None


def pair_folders(
    folders: list[Path], rig: Rig, strip_suffix: bool = False
) -> tuple[dict[int, Path], str | None]:
    """Camera (rig index) -> subfolder (or file), and a message when paired in sorted order.

    A subfolder pairs with the camera whose normalised name it equals (a
    file's suffix dropped with ``strip_suffix``); when none does, they are
    paired with the cameras in sorted order, as Pose2Sim pairs them.
    """
    by_name = {_normalized(c.name): k for k, c in enumerate(rig)}

    def key(f: Path) -> str:
        return _normalized(f.stem if strip_suffix and f.is_file() else f.name)

    matched = {by_name[key(f)]: f for f in folders if key(f) in by_name}
    if matched:
        return matched, None
    cameras = sorted(range(len(rig)), key=lambda k: rig.cameras[k].name)
    pairs = dict(zip(cameras, sorted(folders, key=lambda f: f.name), strict=False))
    text = ", ".join(f"{pairs[k].name} -> {rig.cameras[k].name}" for k in sorted(pairs))
    return pairs, f"keypoint folders paired with cameras in sorted order: {text}"


def read_openpose_raw(path: Path) -> np.ndarray:
    """The people of one OpenPose file as written, ``(P, K, 3)`` (u, v, c); shorter rows padded."""
    try:
        with open(path, encoding="utf-8-sig") as handle:
            doc = json.load(handle)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise KeypointError(f"not a readable OpenPose JSON file ({exc})", path) from None
    people = doc.get("people") if isinstance(doc, dict) else None
    if not isinstance(people, list):
        raise KeypointError("no 'people' list (OpenPose JSON)", path)
    rows = []
    for k, person in enumerate(people):
        values = person.get("pose_keypoints_2d") if isinstance(person, dict) else None
        if values is None:
            raise KeypointError(f"person {k} has no 'pose_keypoints_2d'", path)
        try:
            flat = np.asarray(values, dtype=float).ravel()
        except (TypeError, ValueError):
            raise KeypointError(f"person {k}: 'pose_keypoints_2d' must be numbers", path) from None
        if flat.size % 3:
            raise KeypointError(
                f"person {k}: 'pose_keypoints_2d' holds {flat.size} numbers, not (u, v, c) triples",
                path,
            )
        rows.append(flat.reshape(-1, 3))
    if not rows:
        return np.zeros((0, 0, 3))
    count = max(len(r) for r in rows)
    out = np.zeros((len(rows), count, 3))
    for k, r in enumerate(rows):
        out[k, : len(r)] = r
    return out


def unusable(people: np.ndarray, size: tuple[float, float] | None = None) -> np.ndarray:
    """``(P, K)``: keypoints given as detected (c != 0) that cannot be one.

    A non-finite value, a confidence outside (0, 1], or (with the image's
    ``size``) a position more than an image's width or height off the image.
    """
    u, v, c = people[..., 0], people[..., 1], people[..., 2]
    given = c != 0
    bad = ~np.all(np.isfinite(people), axis=-1) | (c < 0) | (c > 1)
    if size is not None:
        w, h = size
        with np.errstate(invalid="ignore"):
            bad |= (u < -w) | (u > 2 * w) | (v < -h) | (v > 2 * h)
    return given & bad


def read_openpose_json(path: Path, size: tuple[float, float] | None = None) -> np.ndarray:
    """The people of one OpenPose file, ``(P, K, 3)`` as (u, v, c), usable keypoints only.

    What :func:`unusable` flags, NaNs and ``c <= 0`` become undetected
    (``c = 0``); a confidence just over 1 is clipped to 1.
    """
    out = read_openpose_raw(path)
    bad = unusable(out, size) | ~np.all(np.isfinite(out), axis=2) | ~(out[:, :, 2] > 0.0)
    out[bad] = 0.0
    out[:, :, 2] = np.minimum(out[:, :, 2], 1.0)
    return out


@dataclass
class KeypointFolders:
    """The keypoint files of a folder, per rig camera: ``files[k]`` maps frame -> JSON path."""

    root: Path
    files: list[dict[int, Path]]
    pairing: str | None = None
    #: per camera, the image size (w, h) beyond which a keypoint is dropped (:func:`unusable`)
    sizes: list[tuple[float, float]] | None = None
    #: subfolders that pair with no camera of the rig (not used)
    unpaired: tuple[Path, ...] = ()

    @classmethod
    def open(cls, root: str | Path, rig: Rig) -> KeypointFolders:
        """Index ``root``'s camera subfolders (contract section 5); no file is parsed yet."""
        root = Path(root)
        if not root.is_dir():
            raise KeypointError("keypoint folder not found", root)
        folders = sorted(p for p in root.iterdir() if p.is_dir())
        if not folders:
            raise KeypointError("no camera subfolders (one folder of JSON files per camera)", root)
        pairs, message = pair_folders(folders, rig)
        files: list[dict[int, Path]] = [{} for _ in rig]
        for k, folder in pairs.items():
            for path in sorted(folder.glob("*.json")):
                frame = _frame_index(path)
                if frame is None:
                    raise KeypointError("file name holds no frame number", path)
                if frame in files[k]:
                    raise KeypointError(
                        f"frame {frame} appears twice ({files[k][frame].name})", path
                    )
                files[k][frame] = path
        if not any(files):
            raise KeypointError("no JSON files in the camera subfolders", root)
        used = set(pairs.values())
        unpaired = tuple(f for f in folders if f not in used)
        sizes = [(float(c.size[0]), float(c.size[1])) for c in rig]
        return cls(root, files, message, sizes, unpaired)

    @property
    def frames(self) -> list[int]:
        """Frames with a file in at least one camera, sorted."""
        return sorted(set().union(*(f.keys() for f in self.files)))

    @property
    def last_frame(self) -> int:
        """The last frame with a file (-1 if none)."""
        frames = self.frames
        return frames[-1] if frames else -1

    def detections(self, frame: int) -> list[np.ndarray]:
        """Per rig camera, the people detected in image ``frame``, ``(P, K, 3)`` (P may be 0)."""
        out = []
        for k, files in enumerate(self.files):
            path = files.get(frame)
            size = self.sizes[k] if self.sizes else None
            out.append(read_openpose_json(path, size) if path is not None else np.zeros((0, 0, 3)))
        return out

    def camera_detections(self, camera: int, frame: int) -> np.ndarray:
        """Camera ``camera``'s people in its image ``frame``, ``(P, K, 3)`` (P may be 0)."""
        path = self.files[camera].get(frame)
        size = self.sizes[camera] if self.sizes else None
        return read_openpose_json(path, size) if path is not None else np.zeros((0, 0, 3))

    def keypoint_count(self) -> int:
        """Keypoints per person in the first file with a person (contract section 7's guess)."""
        for frame in self.frames:
            for people in self.detections(frame):
                if people.size:
                    return people.shape[1]
        raise KeypointError("no person detected in any keypoint file", self.root)

    def skeleton(self) -> str:
        """The bundled skeleton the keypoint count implies (26, 25, 17, 133, 136)."""
        from kctrack.keypoints.skeletons import skeleton_from_count

        count = self.keypoint_count()
        name = skeleton_from_count(count)
        if name is None:
            raise KeypointError(
                f"{count} keypoints per person match no bundled skeleton; give --keypoint-map",
                self.root,
            )
        return name

    def cameras_with_detections(self, frame: int) -> int:
        """How many cameras have at least one person with a keypoint in image ``frame``."""
        return sum(
            1 for people in self.detections(frame) if people.size and (people[:, :, 2] > 0).any()
        )


def write_openpose_json(path: Path, people: list[np.ndarray]) -> None:
    """One OpenPose file: ``people`` a list of ``(K, 3)`` arrays (u, v, c)."""
    doc = {
        "version": 1.3,
        "people": [{"person_id": [-1], "pose_keypoints_2d": p.ravel().tolist()} for p in people],
    }
    path.write_text(json.dumps(doc))


def print_pairing(folders: KeypointFolders) -> None:
    """Say how keypoint folders were paired with cameras, when it was by sorted order."""
    if folders.pairing:
        print(f"kctrack: {folders.pairing}", file=sys.stderr)
