"""``kctrack run`` on trial folders with random defects: each used, or refused out loud.

A rendered trial (3 cameras, 8 images as MP4 videos, HALPE_26 detections,
a session Config.toml) is made once; each example copies it, applies a few
defects drawn from the reliability probe's list, and runs the command. The
oracle: exit 2 with one line naming a refused defect and no output, or exit
0 with every output and a warning naming each defect that dropped or assumed
something. No input file is ever changed.
"""

from __future__ import annotations

import functools
import hashlib
import json
import shutil
import tempfile
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kctrack.cli import main

IMAGES, CAMERAS = 8, ("cam1", "cam2", "cam3")


@functools.cache
def base_session() -> Path:
    """``session/{Config.toml, calibration/, trial/}`` rendered once; ``frames/`` keeps the PNGs."""
    from kctrack import Body
    from kctrack.data import bundled_urdf
    from kctrack.io.calibration import write_calibration
    from kctrack.simulate.keypoints import DetectorSettings
    from kctrack.simulate.sequence import SimulationSettings, simulate
    from kctrack.simulate.trial import write_rendered_trial

    root = Path(tempfile.mkdtemp(prefix="kctrack-inputs-"))
    session = root / "session"
    body = Body.from_urdf(bundled_urdf("human"))
    sim = simulate(body, SimulationSettings(frames=IMAGES - 1, stride=50.0, seed=3, amplitude=0.2))
    write_calibration(session / "calibration" / "calibration.toml", sim.rig)
    detector = DetectorSettings(noise=1.0, missing=0.0, junk=0.0)
    trial = write_rendered_trial(
        session / "trial", body, sim.qs, sim.rig, "HALPE_26",
        np.random.default_rng(0), blur=0.0, noise=0.0, detector=detector,
    )  # fmt: skip
    shutil.move(trial / "videos", root / "frames")
    (trial / "videos").mkdir()
    for cam in CAMERAS:
        write_video(trial / "videos" / f"{cam}.mp4", root / "frames" / cam, IMAGES)
    config = {"project": {"frame_rate": 30}, "pose": {"pose_model": "HALPE_26"}}
    (session / "Config.toml").write_text(tomli_w.dumps(config))
    return root


def write_video(path: Path, frames: Path, count: int) -> None:
    images = [cv2.imread(str(p)) for p in sorted(frames.glob("*.png"))[:count]]
    h, w = images[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30, (w, h))
    for image in images:
        writer.write(image)
    writer.release()


def edit_json(folder: Path, change: Callable[[list], list]) -> None:
    for path in sorted(folder.glob("*.json")):
        doc = json.loads(path.read_text())
        doc["people"] = change(doc["people"])
        path.write_text(json.dumps(doc))


@dataclass(frozen=True)
class Defect:
    name: str
    refused: bool
    needle: str  # in the refusal's line, or in a warning
    apply: Callable[[Path, Path], Path | None]  # (session, out) -> another --out, or None


def _cut_keypoints(s: Path, out: Path) -> None:
    for cam in CAMERAS:
        edit_json(
            s / "trial" / "pose" / f"{cam}_json",
            lambda people: [{"pose_keypoints_2d": p["pose_keypoints_2d"][:21]} for p in people],
        )


def _config(key: str, value: object) -> Callable[[Path, Path], None]:
    def apply(s: Path, out: Path) -> None:
        doc = tomllib.loads((s / "Config.toml").read_text())
        section = "pose" if key == "pose_model" else "project"
        doc[section][key] = value
        (s / "Config.toml").write_text(tomli_w.dumps(doc))

    return apply


def _overlay_file(s: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)  # out may be the trial, another defect's
    (out / "overlay").write_text("a file where the overlay folder goes")


def _zero_byte_video(s: Path, out: Path) -> None:
    (s / "trial" / "videos" / "cam2.mp4").write_bytes(b"")


def _videos_shorter(s: Path, out: Path) -> None:
    for cam in CAMERAS:
        write_video(s / "trial" / "videos" / f"{cam}.mp4", s.parent / "frames" / cam, IMAGES - 2)


def _videos_longer(s: Path, out: Path) -> None:
    for cam in CAMERAS:
        for path in sorted((s / "trial" / "pose" / f"{cam}_json").glob("*.json"))[-2:]:
            path.unlink()


def _second_calibration(s: Path, out: Path) -> None:
    shutil.copy(s / "calibration" / "calibration.toml", s / "calibration" / "recalibrated.toml")


def _camera_not_calibrated(s: Path, out: Path) -> None:
    path = s / "calibration" / "calibration.toml"
    doc = tomllib.loads(path.read_text())
    del doc["cam_3"]
    path.write_text(tomli_w.dumps(doc))


def _nobody_detected(s: Path, out: Path) -> None:
    edit_json(s / "trial" / "pose" / "cam3_json", lambda people: [])


def _no_keypoint_files(s: Path, out: Path) -> None:
    for path in (s / "trial" / "pose" / "cam3_json").glob("*.json"):
        path.unlink()


def _unusable_keypoints(s: Path, out: Path) -> None:
    def spoil(people: list) -> list:
        values = people[0]["pose_keypoints_2d"]
        values[0:3] = [1e7, -1e7, 0.95]  # far off the image
        values[3:6] = [100.0, 100.0, -0.5]  # a negative confidence
        values[6:9] = [100.0, 100.0, 7.0]  # a confidence over 1
        return people

    edit_json(s / "trial" / "pose" / "cam1_json", spoil)


REFUSED = [
    Defect("keypoints cut to 7", True, "7 keypoints per person", _cut_keypoints),
    Defect("frame_rate 0", True, "frame_rate", _config("frame_rate", 0)),
    Defect("frame_rate text", True, "frame_rate", _config("frame_rate", "abc")),
    Defect("unknown pose_model", True, "pose_model", _config("pose_model", "FOO_99")),
    Defect("out is the trial", True, "inside the trial", lambda s, out: s / "trial"),
    Defect("out in the trial", True, "inside the trial", lambda s, out: s / "trial" / "videos"),
    Defect("overlay a file", True, "overlay", _overlay_file),
    Defect("zero-byte video", True, "cam2.mp4", _zero_byte_video),
]
LENGTHS = [
    Defect("videos shorter", False, "not used: the videos hold 6 images", _videos_shorter),
    Defect("videos longer", False, "no keypoint files, tracked on displacements", _videos_longer),
]
CAMERA = [
    Defect("camera not calibrated", False, "pairs with no camera", _camera_not_calibrated),
    Defect("nobody detected", False, "cam3: nobody detected", _nobody_detected),
    Defect("no keypoint files", False, "cam3: no keypoint files", _no_keypoint_files),
]
OTHER = [
    Defect("second calibration", False, "calibration TOMLs", _second_calibration),
    Defect("unusable keypoints", False, "taken as undetected", _unusable_keypoints),
]


def digests(root: Path, skip: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and skip not in p.parents
    }


defects = st.tuples(  # the videos rewritten first: the other defects then apply to them
    st.lists(st.sampled_from(LENGTHS), max_size=1),
    st.lists(st.sampled_from(REFUSED), max_size=2, unique=True),
    st.lists(st.sampled_from(CAMERA), max_size=1),
    st.lists(st.sampled_from(OTHER), max_size=2, unique=True),
).map(lambda groups: [d for group in groups for d in group])


@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(drawn=defects)
def test_each_defect_is_refused_or_said_and_no_input_changes(tmp_path_factory, capsys, drawn):
    work = tmp_path_factory.mktemp("case")
    shutil.copytree(base_session(), work, dirs_exist_ok=True)
    session, out = work / "session", work / "out"
    for defect in drawn:
        out = defect.apply(session, out) or out
    before = digests(session, skip=work / "out")
    capsys.readouterr()
    code = main(["run", str(session / "trial"), "--no-scale", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert digests(session, skip=work / "out") == before  # no input changed or added
    refused = [d for d in drawn if d.refused]
    if refused:
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1, (drawn, err)
        assert any(d.needle in lines[0] for d in refused), (drawn, lines)
        left = [p for p in out.rglob("*") if p.is_file() and p.name != "overlay"]
        assert not out.is_relative_to(work / "out") or left == []
        return
    assert code == 0, (drawn, err)
    names = ("poses.csv", "keypoints.trc", "angles.mot", "body.bvh", "viewer.html", "report.png")
    assert all((out / n).is_file() for n in names)
    calibrated = CAMERAS[:2] if any(d.name == "camera not calibrated" for d in drawn) else CAMERAS
    assert sorted(p.stem for p in (out / "overlay").iterdir()) == sorted(calibrated)
    for defect in drawn:
        assert defect.needle in err, (defect.name, err)
    rows = (out / "poses.csv").read_text().strip().splitlines()[1:]
    shorter = any(d.name == "videos shorter" for d in drawn)
    assert len(rows) == (IMAGES - 2 if shorter else IMAGES)
    assert "kctrack: used: " in err and not any(p.name.endswith(".tmp") for p in out.rglob("*"))


def test_a_video_that_decodes_short_of_its_header_is_said(tmp_path, capsys, monkeypatch):
    """A video whose container says 8 images but decodes 5: tracked to image 4, said."""
    import kctrack.trial.videos as videos

    shutil.copytree(base_session(), tmp_path, dirs_exist_ok=True)
    read = videos.read_frames

    def short(source, colour=False, threads=None):  # noqa: ANN001, ANN202
        frames = read(source, colour=colour, threads=threads)
        for k, image in enumerate(frames):
            if source.stem == "cam2" and k == 5:
                return
            yield image

    monkeypatch.setattr(videos, "read_frames", short)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "session" / "trial"), "--no-scale", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "the video of cam2 ends after image 4 although its header says 8 images" in err
    assert len((out / "poses.csv").read_text().strip().splitlines()) == 1 + 5


def test_frame_rate_auto_takes_the_videos(tmp_path, capsys):
    shutil.copytree(base_session(), tmp_path, dirs_exist_ok=True)
    _config("frame_rate", "auto")(tmp_path / "session", tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "session" / "trial"), "--no-scale", "--out", str(out)]) == 0
    assert "30 images/s (cam1.mp4's)" in capsys.readouterr().err


@pytest.mark.parametrize("overlays", [True, False])
def test_overlays_are_written_whole_or_not_at_all(tmp_path, capsys, overlays):
    """Every camera's overlay, as many images as poses and readable; none with --no-overlays."""
    shutil.copytree(base_session(), tmp_path, dirs_exist_ok=True)
    out = tmp_path / "out"
    args = ["run", str(tmp_path / "session" / "trial"), "--no-scale", "--out", str(out), "--quiet"]
    assert main(args + ([] if overlays else ["--no-overlays"])) == 0
    assert (out / "poses.csv").is_file() and (out / "viewer.html").is_file()
    if not overlays:
        assert not (out / "overlay").exists()
        return
    for cam in CAMERAS:
        capture = cv2.VideoCapture(str(out / "overlay" / f"{cam}.mp4"))
        assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == IMAGES
        count = 0
        while capture.read()[0]:
            count += 1
        assert count == IMAGES


def test_keypoints_seen_along_one_line_are_said_with_their_cameras():
    """Two cameras facing each other across a wrist: its depth along their line is unmeasured.

    A third camera off that line measures it; a keypoint only one camera
    detects counts for nothing.
    """
    from kctrack.camera import Camera, Rig
    from kctrack.trial.inputs import NARROW_DEG, depth_warning

    def camera(name: str, eye: list[float]) -> Camera:
        return Camera.look_at(name, np.array(eye), np.array([0.0, 0.0, 1.0]))

    facing = Rig([camera("cam_a", [3.0, 0.0, 1.0]), camera("cam_b", [-3.0, 0.3, 1.0])])
    wrist = np.array([0.0, 0.0, 1.0])  # on the line between them, 5.7 deg off it
    hip = np.array([0.0, 1.5, 1.0])  # 1.5 m aside: the rays cross at 48 deg
    points = np.tile(np.array([wrist, hip]), (10, 1, 1))  # (F, K, 3)
    detected = np.ones((10, 2, 2), bool)
    message = depth_warning(facing, ["RWrist", "RHip"], points, detected)
    assert message is not None and "(cam_a and cam_b) RWrist 100 %" in message
    assert "RHip" not in message and f"{NARROW_DEG:g} deg" in message
    detected[:, 1, 0] = False  # cam_b never detects the wrist: no pair to judge it by
    assert depth_warning(facing, ["RWrist", "RHip"], points, detected) is None
    third = Rig([*facing.cameras, camera("cam_c", [0.0, -3.0, 1.0])])
    assert depth_warning(third, ["RWrist", "RHip"], points, np.ones((10, 3, 2), bool)) is None
