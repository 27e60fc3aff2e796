"""``kctrack run --refine-cameras``: the trial's images that refine the cameras, and the report.

Up to :data:`IMAGES` images spread evenly over the tracked range (those with
keypoints in two cameras) are fitted one by one (the start fit,
:mod:`kctrack.fitting.start_pose`, or its keypoint loop from the last
image's pose while that fits as well), then the cameras and those poses are
refined together (:mod:`kctrack.fitting.cameras`). The trial is then tracked
with the refined cameras.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.fitting.cameras import (
    MIN_IMAGES,
    CameraRefinement,
    CameraRefinementError,
    chosen_views,
    refine_cameras,
)
from kctrack.fitting.start_pose import StartPoseError, fit_keypoints, fit_start_pose, keypoint_term
from kctrack.io.openpose import KeypointFolders
from kctrack.keypoints.keypoint_map import BodyKeypoints

#: images the refinement uses at most, spread over the trial
IMAGES = 50
#: an image's pose starts from the last one's when its keypoint scale stays within this
#: factor of the last fresh start fit's (otherwise a fresh start fit)
WARM = 1.5


def refinement_images(folders: KeypointFolders, candidates: list[int]) -> list[int]:
    """Up to :data:`IMAGES` of ``candidates`` with keypoints in two cameras, evenly spread."""
    usable = [f for f in candidates if folders.cameras_with_detections(f) >= 2]
    if len(usable) <= IMAGES:
        return usable
    picks = np.linspace(0, len(usable) - 1, IMAGES).round().astype(int)
    return [usable[k] for k in picks]


def check_refinement_inputs(rig: Rig, folders: KeypointFolders, candidates: list[int]) -> None:
    """Refuse, before anything is fitted, images or a camera too few to refine from."""
    frames = refinement_images(folders, candidates)
    if len(frames) < MIN_IMAGES:
        raise CameraRefinementError(
            f"cannot refine the cameras: {len(frames)} image(s) with keypoints in two cameras; "
            f"refining needs {MIN_IMAGES}"
        )
    seen = np.zeros(len(rig), int)
    for f in frames:
        for c, people in enumerate(folders.detections(f)):
            seen[c] += bool(people.size) and bool(((people[:, :, 2] > 0).sum(axis=1) >= 3).any())
    for c in np.flatnonzero(seen < MIN_IMAGES):
        raise CameraRefinementError(
            f"cannot refine camera {rig.names[c]}: it sees a person in {seen[c]} of the "
            f"{len(frames)} images used; refining needs {MIN_IMAGES}"
        )


def refine_trial_cameras(
    body: Body,
    rig: Rig,
    kp: BodyKeypoints,
    folders: KeypointFolders,
    candidates: list[int],
    say: Callable[[str], None],
    focal: bool = False,
) -> CameraRefinement:
    """The refined cameras of the trial (module doc); says what changed."""
    frames, starts, mapped = [], [], []
    q, scale = None, np.inf
    for f in refinement_images(folders, candidates):
        detections = folders.detections(f)
        people = [kp.select(p) if p.size else np.zeros((0, len(kp), 3)) for p in detections]
        if q is not None:  # from the last image's pose, kept when it fits as well as a fresh one
            term = keypoint_term(kp, rig, chosen_views(kp, rig, q, body, people))
            warm, objective, _ = fit_keypoints(body, term, q, rounds=2)
            if objective.terms[0].sigma < WARM * scale:
                q = warm
            else:
                q = None
        if q is None:
            try:
                fit = fit_start_pose(body, rig, kp, detections, starts=2)
            except StartPoseError:
                continue
            q, scale = fit.q, fit.scale
        starts.append(q)
        frames.append(f)
        mapped.append(people)
    if len(frames) < MIN_IMAGES:
        raise CameraRefinementError(
            f"cannot refine the cameras: {len(frames)} image(s) with a person fitted in two "
            f"cameras; refining needs {MIN_IMAGES}"
        )
    result = refine_cameras(body, rig, kp, mapped, starts, focal=focal)
    rows = zip(rig.names, result.rotation_deg, result.translation_mm, result.focal_percent,
               result.before_px, result.after_px, strict=True)  # fmt: skip
    changes = ", ".join(
        f"{name} {angle:.2f} deg {shift:.0f} mm" + (f" focal {focal_pct:+.2f} %" if focal else "")
        + f" ({before:.1f} -> {after:.1f} px)"
        for name, angle, shift, focal_pct, before, after in rows
    )  # fmt: skip
    say(
        f"cameras refined on {len(frames)} images in {result.rounds} rounds (calibration.toml, "
        f"cameras.csv): {changes}"
    )
    return result
