"""A trial folder as Pose2Sim lays it out (contract section 7).

``videos/`` holds one video file or image folder per camera, ``pose/`` the
keypoint folders of section 5, and the calibration TOML sits in a
``calibration/`` folder of the trial or of the nearest parent that has one
(or, as Pose2Sim finds it, a folder whose name contains ``calib`` in the
trial, participant or session folder, such as its demo's
``S00_Calibration/``; of several TOMLs, the newest, as Pose2Sim
takes "the lastly created calibration file"). Pose2Sim's ``Config.toml``
files give the skeleton, the frame rate and the frame range (Pose2Sim's
``[start, end)`` images), each key from the trial's file or,
where that leaves it out, the nearest one above (participant, session), as
Pose2Sim reads them.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from kctrack.camera.rig import Rig
from kctrack.exceptions import InputError
from kctrack.io.openpose import pair_folders
from kctrack.keypoints.keypoint_map import skeleton_name

VIDEO_SUFFIXES = {".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm"}


class TrialError(InputError):
    """A trial folder that lacks what a run needs."""


#: how far above a trial Pose2Sim looks for its calibration folder (participant, session)
POSE2SIM_LEVELS = 2


def calibration_folder(trial: Path) -> Path | None:
    """The folder of the calibration TOML, searched from ``trial`` up.

    ``calibration/`` in the trial or its nearest parent that has one (with a
    TOML); failing that, as Pose2Sim finds it, a folder named ``*calib*``
    with a TOML in the trial, its participant or its session folder.
    """
    for folder in (trial, *trial.parents):
        if any((folder / "calibration").glob("*.toml")):
            return folder / "calibration"
    for folder in (trial, *trial.parents)[: POSE2SIM_LEVELS + 1]:
        try:
            named = sorted(
                p
                for p in folder.iterdir()
                if p.is_dir() and "calib" in p.name.lower() and any(p.glob("*.toml"))
            )
        except OSError:
            continue
        if named:
            return named[0]
    return None


def calibration_file(trial: Path) -> Path | None:
    """The trial's calibration TOML: the newest in :func:`calibration_folder` (then by name)."""
    folder = calibration_folder(trial)
    if folder is None:
        return None
    return max(folder.glob("*.toml"), key=lambda p: (p.stat().st_mtime, p.name))


def config_files(trial: Path) -> list[Path]:
    """The ``Config.toml`` files of ``trial`` and the folders above it, nearest first."""
    return [f / "Config.toml" for f in (trial, *trial.parents) if (f / "Config.toml").is_file()]


def pose2sim_configs(trial: Path) -> list[dict]:
    """The ``Config.toml`` files of ``trial`` and the folders above it, nearest first, parsed."""
    docs = []
    for config in config_files(trial):
        try:
            docs.append(tomllib.loads(config.read_text(encoding="utf-8-sig")))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise TrialError(f"Config.toml does not parse: {exc}", config) from None
    return docs


def pose2sim_setting(configs: list[dict], section: str, key: str) -> object | None:
    """``[section] key`` as Pose2Sim reads it, or None.

    From the nearest of ``configs`` that sets it: trial, participant, session.
    """
    for doc in configs:
        table = doc.get(section)
        if isinstance(table, dict) and key in table:
            return table[key]
    return None


def _frame_rate(value: object, root: Path) -> float | None:
    """Pose2Sim's ``frame_rate``: a positive number, or "auto" / absent for the videos' own."""
    if value is None or value == "auto":
        return None
    if isinstance(value, int | float) and not isinstance(value, bool) and 0 < value < 1e4:
        return float(value)
    raise TrialError(
        f"Config.toml [project] frame_rate = {value!r}: expected a positive number of images "
        "per second, or 'auto' for the videos' own",
        root,
    )


def _frame_range(value: object, root: Path) -> tuple[int, int] | None:
    """Pose2Sim's ``frame_range``: ``[start, end)`` images; ``[]``, "all" or "auto" for all."""
    if value is None or value in ("all", "auto", []):
        return None
    if (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        and 0 <= value[0] < value[1]
    ):
        return int(value[0]), int(value[1])
    raise TrialError(
        f"Config.toml [project] frame_range = {value!r}: expected [start, end] image "
        "numbers with 0 <= start < end, or [] / 'all' / 'auto' for every image",
        root,
    )


@dataclass
class Trial:
    """What a trial folder holds: calibration, per-camera video sources, keypoints, settings."""

    root: Path
    calibration: Path
    videos: dict[int, Path]
    pose: Path
    skeleton: str | None
    frame_rate: float | None
    pairing: str | None = None
    #: Pose2Sim's ``[project] frame_range``: images ``[start, end)``, None for all
    frame_range: tuple[int, int] | None = None
    #: Config.toml's ``[pose] pose_model`` as written (None when no Config.toml sets it)
    pose_model: str | None = None
    #: the other TOMLs beside the calibration used (not used)
    other_calibrations: tuple[Path, ...] = ()
    #: sources in ``videos/`` that pair with no camera (not used)
    unpaired_videos: tuple[Path, ...] = ()

    @classmethod
    def discover(cls, root: str | Path) -> Trial:
        """Find the trial's files; :class:`TrialError` names what is missing."""
        root = Path(root)
        if not root.is_dir():
            raise TrialError("trial folder not found", root)
        calibration = calibration_file(root)
        if calibration is None:
            raise TrialError(
                "no calibration TOML in a calibration/ folder (or one named *calib*) of the "
                "trial or of a parent",
                root,
            )
        if not (root / "pose").is_dir():
            raise TrialError("no pose/ folder of keypoints (OpenPose JSON per camera)", root)
        if not (root / "videos").is_dir():
            raise TrialError("no videos/ folder (a video or image folder per camera)", root)
        configs = pose2sim_configs(root)
        model = pose2sim_setting(configs, "pose", "pose_model")
        model = None if model is None else str(model)
        skeleton = skeleton_name(model) if model else None
        frame_rate = _frame_rate(pose2sim_setting(configs, "project", "frame_rate"), root)
        frames = _frame_range(pose2sim_setting(configs, "project", "frame_range"), root)
        others = tuple(sorted(p for p in calibration.parent.glob("*.toml") if p != calibration))
        return cls(
            root, calibration, {}, root / "pose", skeleton, frame_rate, None, frames, model, others
        )

    def in_range(self, frame: int) -> bool:
        """Whether image ``frame`` is in the trial's ``frame_range`` (every image without one)."""
        return self.frame_range is None or self.frame_range[0] <= frame < self.frame_range[1]

    def pair_videos(self, rig: Rig) -> None:
        """Pair each camera with its video or image folder (by name, else in sorted order)."""
        sources = sorted(
            p
            for p in (self.root / "videos").iterdir()
            if p.is_dir() or p.suffix.lower() in VIDEO_SUFFIXES
        )
        if not sources:
            raise TrialError("no video files or image folders in videos/", self.root)
        pairs, message = pair_folders(sources, rig, strip_suffix=True)
        missing = [c.name for k, c in enumerate(rig) if k not in pairs]
        if missing:
            raise TrialError(
                f"camera(s) {', '.join(missing)} have no video in videos/ "
                f"({len(sources)} found for {len(rig)} cameras)",
                self.root,
            )
        self.videos, self.pairing = pairs, message
        used = set(pairs.values())
        self.unpaired_videos = tuple(p for p in sources if p not in used)
