"""What the keypoint commands share: the keypoint folder, its map and the start frame."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

import numpy as np

from kctrack.exceptions import InputError

if TYPE_CHECKING:
    from kctrack.body.body import Body
    from kctrack.camera.rig import Rig
    from kctrack.io.openpose import KeypointFolders
    from kctrack.keypoints.keypoint_map import BodyKeypoints


def add_keypoint_args(p: argparse.ArgumentParser, required: bool) -> None:
    """``--keypoints DIR`` and ``--keypoint-map MAP|NAME``."""
    p.add_argument(
        "--keypoints",
        required=required,
        metavar="DIR",
        help="OpenPose JSON detections, one subfolder per camera (Pose2Sim's pose/ folder)",
    )
    p.add_argument(
        "--keypoint-map",
        metavar="MAP",
        help="keypoint map TOML, or a bundled skeleton: HALPE_26, BODY_25B, BODY_25, COCO_17, "
        "COCO_133, HALPE_136 (default: from the keypoint count)",
    )


def open_keypoints(
    args: argparse.Namespace, body: Body, rig: Rig
) -> tuple[KeypointFolders, BodyKeypoints]:
    """The keypoint folders and the map on ``body``; the skeleton is said when guessed."""
    from kctrack.io.keypoint_map_toml import load_keypoint_map
    from kctrack.io.openpose import KeypointFolders, print_pairing

    folders = KeypointFolders.open(args.keypoints, rig)
    print_pairing(folders)
    spec = args.keypoint_map
    if spec is None:
        spec = folders.skeleton()
        print(
            f"kctrack: {folders.keypoint_count()} keypoints per person: skeleton {spec}",
            file=sys.stderr,
        )
    kmap = load_keypoint_map(spec, body)
    return folders, kmap.on_body(body)


def first_frame_with_two_cameras(folders: KeypointFolders) -> int:
    """The first image with keypoints in at least two cameras (contract section 6)."""
    for frame in folders.frames:
        if folders.cameras_with_detections(frame) >= 2:
            return frame
    raise InputError("no image has keypoints in two cameras: nothing to start from", folders.root)


def residual_summary(camera: np.ndarray, residuals: np.ndarray, rig: Rig) -> str:
    """``cam: median / 90th percentile px`` per camera with keypoints."""
    parts = []
    for k, cam in enumerate(rig):
        r = residuals[camera == k]
        if len(r):
            parts.append(f"{cam.name} {np.median(r):.1f}/{np.percentile(r, 90):.1f}")
    return ", ".join(parts) if parts else "none"
