"""``kctrack run --sync``: the trial's cameras put on the first camera's clock.

The offsets are estimated on at most :data:`IMAGES` images from the first
image every camera has (:mod:`kctrack.fitting.time_offsets`), their
detections read once and kept for the rounds. The trial is then tracked
where every camera has images: at the first camera's image t, camera c's
image t - round(offset_c) is decoded and its keypoints are interpolated to
t - offset_c (:class:`kctrack.keypoints.shifted.ShiftedKeypoints`); the
fraction of an image left, at most half, is not taken out of its
displacements.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.fitting.time_offsets import MIN_IMAGES, SyncError, TimeOffsets, estimate_offsets
from kctrack.io.openpose import KeypointFolders
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.shifted import ShiftedKeypoints
from kctrack.trial.layout import Trial, TrialError

#: images the offsets are estimated on at most
IMAGES = 300


def check_sync_inputs(rig: Rig, counts: list[int]) -> None:
    """Refuse, before anything is fitted, a camera with too few images to synchronise."""
    for name, count in zip(rig.names, counts, strict=True):
        if count < MIN_IMAGES:
            raise SyncError(
                f"cannot synchronise camera {name}: its video holds {count} images; "
                f"synchronising needs {MIN_IMAGES}"
            )


def synchronise(
    body: Body,
    rig: Rig,
    kp: BodyKeypoints,
    folders: KeypointFolders,
    counts: list[int],
    say: Callable[[str], None],
) -> tuple[TimeOffsets, ShiftedKeypoints]:
    """The cameras' offsets and the detections on the first camera's clock (module doc)."""
    kept: dict[tuple[int, int], np.ndarray] = {}

    def source(c: int, j: int) -> np.ndarray:
        if (c, j) not in kept:
            kept[c, j] = folders.camera_detections(c, j)
        return kept[c, j]

    found = estimate_offsets(body, rig, kp, source, counts, images=IMAGES)
    shown = ", ".join(
        f"{n} {o:+.2f} +- {s:.2f}"
        for n, o, s in zip(rig.names[1:], found.offsets[1:], found.std[1:], strict=True)
    )
    say(
        f"cameras synchronised on {min(IMAGES, min(counts))} images in {found.rounds} rounds "
        f"(sync.csv; images, against {rig.names[0]}): {shown}"
    )
    return found, ShiftedKeypoints(folders.camera_detections, counts, found.offsets)


def synced_range(folders: ShiftedKeypoints, trial: Trial, last: int) -> tuple[int, int, list[int]]:
    """The first image with keypoints in two cameras, the last, and the images between."""
    frames = [f for f in folders.frames if trial.in_range(f) and f <= last]
    start = next((f for f in frames if folders.cameras_with_detections(f) >= 2), None)
    if start is None:
        raise TrialError("no image where every camera has one has keypoints in two cameras")
    return start, frames[-1], [f for f in frames if f >= start]
