"""A trial's inputs checked before any work: each used, or refused or dropped out loud.

``kctrack run`` reads whole folders of real recordings, where a camera
missing from the calibration, a detector of another skeleton or a video cut
short would otherwise give a result that is cut down or wrong without a
word. Before the size fit, :func:`survey_detections` reads every keypoint
file once and :func:`check_inputs` refuses (:class:`TrialError`, exit 2)
what cannot give a right result:

- people with another number of keypoints than the skeleton has (Config.toml's
  ``pose_model`` or the keypoint map);
- a ``pose_model`` kctrack does not know, unless ``--keypoint-map`` says
  which keypoint is which;

and returns a warning for each input that is dropped or assumed: data of
no calibration camera, a camera without keypoints, keypoints that cannot be
one (non-finite, a confidence outside (0, 1], far off the image), a second
calibration TOML. :class:`Used` says at the end what the run used.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.io.openpose import KeypointFolders, read_openpose_raw, unusable
from kctrack.keypoints.keypoint_map import BodyKeypoints, KeypointMap, skeleton_name
from kctrack.keypoints.skeletons import KEYPOINT_COUNTS
from kctrack.tracking.frame_result import FrameResult
from kctrack.trial.layout import Trial, TrialError


@dataclass
class Survey:
    """Per rig camera: keypoint files, files with a person, keypoints per person, unusable ones."""

    files: list[int]
    frames: list[set[int]]  # the images with a person
    counts: list[dict[int, Path]]  # keypoints per person -> the first file with that count
    unusable: list[int]
    unusable_files: list[int]


def survey_detections(folders: KeypointFolders) -> Survey:
    """Read every keypoint file once (contract section 5); what each camera's files hold."""
    n = len(folders.files)
    survey = Survey([0] * n, [set() for _ in range(n)], [{} for _ in range(n)], [0] * n, [0] * n)
    for k, files in enumerate(folders.files):
        size = folders.sizes[k] if folders.sizes else None
        for frame, path in files.items():
            people = read_openpose_raw(path)
            survey.files[k] += 1
            if not len(people):
                continue
            survey.frames[k].add(frame)
            survey.counts[k].setdefault(people.shape[1], path)
            bad = int(unusable(people, size).sum())
            survey.unusable[k] += bad
            survey.unusable_files[k] += bad > 0
    return survey


def skeleton_of(trial: Trial, folders: KeypointFolders, spec: str | None) -> tuple[str, str]:
    """The keypoint map to read the detections with, and where that came from.

    ``--keypoint-map``, else Config.toml's ``pose_model`` (refused if kctrack
    does not know it), else the keypoint count (contract section 7).
    """
    if spec:
        return spec, "--keypoint-map"
    if trial.pose_model is not None:
        if trial.skeleton is None:
            raise TrialError(
                f"Config.toml [pose] pose_model = {trial.pose_model!r} is no skeleton kctrack "
                f"knows ({', '.join(KEYPOINT_COUNTS)}); give --keypoint-map for its keypoints",
                trial.root,
            )
        return trial.skeleton, "Config.toml's pose_model"
    name = folders.skeleton()
    return name, f"{folders.keypoint_count()} keypoints per person"


def span(a: int, b: int) -> str:
    """``image 7`` or ``images 7-9``."""
    return f"image {a}" if a == b else f"images {a}-{b}"


def _relative(path: Path, root: Path) -> str:
    try:
        return str(path.relative_to(root))
    except ValueError:
        return str(path)


def check_inputs(
    trial: Trial,
    rig: Rig,
    folders: KeypointFolders,
    survey: Survey,
    kmap: KeypointMap,
    skeleton: str,
    skeleton_source: str,
) -> list[str]:
    """Refuse what cannot give a right result (module docstring); the warnings for the rest.

    ``skeleton`` is the keypoint map's name or file, ``skeleton_source`` where it came from.
    """
    seen: dict[int, Path] = {}
    for counts in survey.counts:
        for count, path in counts.items():
            seen.setdefault(count, path)
    if len(seen) > 1:
        shown = ", ".join(f"{c} in {_relative(p, trial.root)}" for c, p in sorted(seen.items()))
        raise TrialError(f"people with different numbers of keypoints ({shown})", trial.pose)
    if seen:
        count, path = next(iter(seen.items()))
        expected = KEYPOINT_COUNTS.get(skeleton_name(skeleton) or "")
        if expected is not None and count != expected:
            raise TrialError(
                f"{count} keypoints per person in {_relative(path, trial.root)}, but "
                f"{skeleton} ({skeleton_source}) has {expected}: another detector's "
                "keypoints? (set pose_model, or give --keypoint-map)",
                trial.pose,
            )
        if int(kmap.indices.max()) >= count:
            raise TrialError(
                f"{count} keypoints per person in {_relative(path, trial.root)}, but the "
                f"keypoint map ({skeleton_source}) reads keypoint {int(kmap.indices.max())}",
                trial.pose,
            )
    warnings = []
    for source in (*trial.unpaired_videos, *folders.unpaired):
        warnings.append(
            f"{_relative(source, trial.root)} pairs with no camera of the calibration: not used"
        )
    for k, camera in enumerate(rig):
        if not survey.files[k]:
            warnings.append(
                f"{camera.name}: no keypoint files in pose/: tracked on its displacements only"
            )
        elif not survey.frames[k]:
            warnings.append(
                f"{camera.name}: nobody detected in its {survey.files[k]} keypoint files: "
                "tracked on its displacements only"
            )
        if survey.unusable[k]:
            warnings.append(
                f"{camera.name}: {survey.unusable[k]} keypoint(s) in {survey.unusable_files[k]} "
                "file(s) with a non-finite value, a confidence outside (0, 1] or a place over "
                "an image off the image: taken as undetected"
            )
    if trial.pose_model is not None and trial.skeleton is None:
        warnings.append(
            f"Config.toml's pose_model {trial.pose_model!r} is no skeleton kctrack knows: "
            f"the keypoints read with {skeleton} ({skeleton_source})"
        )
    if trial.other_calibrations:
        others = ", ".join(p.name for p in trial.other_calibrations)
        warnings.append(
            f"{trial.calibration.parent.name}/ holds {len(trial.other_calibrations) + 1} "
            f"calibration TOMLs: the newest, {trial.calibration.name}, used (as Pose2Sim "
            f"takes it); not used: {others}"
        )
    return warnings


def image_warnings(
    start: int, last: int, images: int, folders: KeypointFolders, trial: Trial
) -> list[str]:
    """What tracking images ``start..last`` leaves out of the videos and the detections."""
    first = 0 if trial.frame_range is None else trial.frame_range[0]
    end = images if trial.frame_range is None else min(images, trial.frame_range[1])
    warnings = []
    if start > first:
        warnings.append(f"{span(first, start - 1)} not tracked: none has keypoints in two cameras")
    dets = folders.last_frame
    if dets > last and end == images:
        warnings.append(
            f"the detections of {span(last + 1, dets)} not used: the videos hold {images} images"
        )
    if last > dets:
        warnings.append(f"{span(dets + 1, last)}: no keypoint files, tracked on displacements only")
    return warnings


#: the widest angle [deg] between two detecting cameras' rays below which depth is said
NARROW_DEG = 20.0
#: the share of images a keypoint must be so seen in to be named
NARROW_SHARE = 0.1


def depth_warning(
    rig: Rig, names: list[str], points: np.ndarray, detected: np.ndarray
) -> str | None:
    """The keypoints that the cameras detecting them see along nearly one line, or None.

    ``points`` (F, K, 3) [m, world] the tracked keypoints, ``detected`` (F,
    C, K) which camera's detection each image's fit used. Only cameras off a
    keypoint's line of sight measure its depth along it: where the widest
    angle between two detecting cameras' rays is under :data:`NARROW_DEG`,
    triangulation's error along the line is three times or more the error
    across, and the body may slide along it (on the shared trial's cam_02
    and cam_04 alone the right wrist, 10-14 deg there, ends up to half a
    metre off). Named: keypoints so seen in more than :data:`NARROW_SHARE`
    of the images, with the pair of cameras most often the widest.
    """
    C = len(rig)
    if C < 2 or not len(points):
        return None
    eyes = np.array([c.center for c in rig])
    rays = points[:, None] - eyes[None, :, None]  # (F, C, K, 3)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    pairs = [(a, b) for a in range(C) for b in range(a + 1, C)]
    sines = np.stack(
        [
            np.where(
                detected[:, a] & detected[:, b],
                np.linalg.norm(np.cross(rays[:, a], rays[:, b]), axis=-1),
                -1.0,
            )
            for a, b in pairs
        ]
    )  # (pairs, F, K); -1 where not both detected
    widest, which = sines.max(axis=0), sines.argmax(axis=0)
    seen = widest >= 0.0
    narrow = seen & (widest < np.sin(np.radians(NARROW_DEG)))
    share = narrow.sum(axis=0) / np.maximum(seen.sum(axis=0), 1)
    named = sorted(np.flatnonzero(share > NARROW_SHARE), key=lambda k: -share[k])
    if not named:
        return None
    by_pair: dict[str, list[str]] = {}  # the shown keypoints under their widest pair
    for k in named[:5]:
        a, b = pairs[int(np.bincount(which[narrow[:, k], k]).argmax())]
        pair = f"{rig.cameras[a].name} and {rig.cameras[b].name}"
        by_pair.setdefault(pair, []).append(f"{names[k]} {100 * share[k]:.0f} %")
    shown = "; ".join(f"({pair}) {', '.join(kps)}" for pair, kps in by_pair.items())
    more = f" and {len(named) - 5} more" if len(named) > 5 else ""
    return (
        f"depth hardly measured where the cameras detecting a keypoint see it within "
        f"{NARROW_DEG:g} deg of one line, in this share of its images: {shown}{more}; the "
        "body may slide along those lines there, and a camera off them would measure it"
    )


def seen_keypoints(
    results: list[FrameResult], body: Body, kp: BodyKeypoints, cameras: int
) -> tuple[np.ndarray, np.ndarray]:
    """The tracked keypoints ``(F, K, 3)`` of steps' ``results`` and the detections used.

    ``detected`` ``(F, C, K)``: which camera's detection of each keypoint the
    step's keypoint update used (:class:`~kctrack.tracking.frame_result.FrameResult`).
    """
    points = np.array([kp.world_points(body, r.q) for r in results]).reshape(-1, len(kp), 3)
    detected = np.zeros((len(results), cameras, len(kp)), bool)
    for f, r in enumerate(results):
        detected[f, r.keypoint_camera, r.keypoint_index] = True
    return points, detected


@dataclass
class Used:
    """What a run used, said in one line at its end."""

    cameras: list[str]
    calibration: Path
    skeleton: str
    skeleton_source: str
    fps: float
    fps_source: str
    detected: list[int]  # per camera, images with a person
    images: tuple[int, int]  # the first and the last tracked

    def line(self) -> str:
        """``used: ...`` (cameras, images, detections per camera, skeleton, rate, calibration)."""
        a, b = self.images
        per = " / ".join(str(d) for d in self.detected)
        return (
            f"used: {len(self.cameras)} cameras ({', '.join(self.cameras)}); {span(a, b)} "
            f"({b - a + 1}); images with a person per camera {per}; skeleton {self.skeleton} "
            f"({self.skeleton_source}); {self.fps:g} images/s ({self.fps_source}); "
            f"calibration {self.calibration}"
        )
