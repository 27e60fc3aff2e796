"""A Pose2Sim session tree made from the shared static trial, for batch tests and benchmarks.

``make_session(root, participants, trials, frames)``: ``root/calibration/``,
then per participant ``P0k/P0k_static/`` and ``P0k/T0j/``, each a trial of
the shared static trial's first ``frames`` images (videos and keypoints).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2

TRIAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "pose2sim_static_trial"


def copy_videos(source: Path, target: Path, frames: int, first: int = 0) -> None:
    """Images ``first`` .. ``first + frames - 1`` of each of ``source/videos`` in ``target``."""
    (target / "videos").mkdir(parents=True)
    for video in sorted((source / "videos").glob("*.mp4")):
        capture = cv2.VideoCapture(str(video))
        capture.set(cv2.CAP_PROP_POS_FRAMES, first)
        images = [capture.read()[1] for _ in range(frames)]
        capture.release()
        h, w = images[0].shape[:2]
        writer = cv2.VideoWriter(
            str(target / "videos" / video.name), cv2.VideoWriter_fourcc(*"mp4v"), 60, (w, h)
        )
        for image in images:
            writer.write(image)
        writer.release()


def copy_trial(target: Path, frames: int) -> Path:
    """The shared trial's first ``frames`` images and keypoint files in ``target``."""
    copy_videos(TRIAL, target, frames)
    for folder in sorted((TRIAL / "pose").iterdir()):
        (target / "pose" / folder.name).mkdir(parents=True)
        for path in sorted(folder.glob("*.json"))[:frames]:
            shutil.copy(path, target / "pose" / folder.name / path.name)
    return target


def make_session(root: Path, participants: int = 2, trials: int = 1, frames: int = 3) -> Path:
    """A session tree (module docstring); returns ``root``."""
    shutil.copytree(TRIAL / "calibration", root / "calibration")
    shutil.copy(TRIAL / "Config.toml", root / "Config.toml")
    for p in range(1, participants + 1):
        copy_trial(root / f"P0{p}" / f"P0{p}_static", frames)
        for t in range(1, trials + 1):
            copy_trial(root / f"P0{p}" / f"T0{t}", frames)
    return root
