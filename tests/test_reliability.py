"""Inputs that used to lose data or give garbage with exit 0: each now exits 2, with one line."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from test_cli import simulate_args, track_args

from kctrack.cli import main


@pytest.fixture(scope="module")
def sequence(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("seq")
    assert main(simulate_args(out)) == 0
    return out


def one_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.mark.parametrize("name", ["observations.npz", "start.csv", "calibration.toml"])
def test_out_naming_an_input_is_refused_and_the_input_kept(tmp_path, sequence, capsys, name):
    before = (sequence / name).read_bytes()
    assert main(track_args(sequence, sequence / name)) == 2
    assert "would overwrite the input" in one_error(capsys)
    assert (sequence / name).read_bytes() == before


def test_out_that_is_not_a_regular_file_is_refused(tmp_path, sequence, capsys):
    target = tmp_path / "target.csv"
    target.write_text("keep me")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    assert main(track_args(sequence, link)) == 2
    assert "not a regular file" in one_error(capsys)
    assert link.is_symlink() and target.read_text() == "keep me"
    assert main(track_args(sequence, Path("/dev/full"))) == 2
    assert "not a regular file" in one_error(capsys)


def test_an_output_that_cannot_be_written_fails_before_the_work(tmp_path, sequence, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = tmp_path / "poses.csv"
    assert main([*track_args(sequence, out), "--plot", str(blocker / "run.png")]) == 2
    assert "is not a folder" in one_error(capsys)
    assert not out.exists()


def test_outputs_are_written_all_or_none(tmp_path, sequence, capsys, monkeypatch):
    import kctrack.plots as plots

    def broken_plot(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "run.png"))

    monkeypatch.setattr(plots, "plot_track_report", broken_plot)
    out = tmp_path / "poses.csv"
    assert main([*track_args(sequence, out), "--plot", str(tmp_path / "run.png")]) == 2
    assert "run.png" in one_error(capsys)
    assert not out.exists()  # the pose CSV was ready, but is not left alone
    assert not list(tmp_path.glob(".*.tmp"))


def test_outputs_follow_the_umask(tmp_path, sequence):
    old = os.umask(0o022)
    try:
        assert main(track_args(sequence, tmp_path / "poses.csv")) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "poses.csv").stat().st_mode) == 0o644


def test_a_frame_number_far_beyond_the_others_is_refused(tmp_path, sequence, capsys):
    obs = dict(np.load(sequence / "observations.npz", allow_pickle=True))
    obs["frame"] = obs["frame"].copy()
    obs["frame"][-1] = 10**9
    np.savez(tmp_path / "far.npz", **obs)
    out = tmp_path / "poses.csv"
    assert main(track_args(sequence, out, **{"--observations": str(tmp_path / "far.npz")})) == 2
    assert "1000000000" in one_error(capsys) and not out.exists()


def test_a_start_pose_no_pixel_sees_is_refused(tmp_path, sequence, capsys):
    lines = (sequence / "start.csv").read_text().splitlines()
    header, row = lines[0].split(","), lines[1].split(",")
    row[header.index("base_x")] = str(float(row[header.index("base_x")]) + 10.0)
    (tmp_path / "far.csv").write_text(lines[0] + "\n" + ",".join(row) + "\n")
    out = tmp_path / "poses.csv"
    assert main(track_args(sequence, out, **{"--initial": str(tmp_path / "far.csv")})) == 2
    assert "projects onto none" in one_error(capsys) and not out.exists()


def calibration_with(sequence: Path, tmp_path: Path, camera: str, **values: object) -> str:
    """The sequence's calibration with ``values`` set in table ``camera`` (None: removed)."""
    doc = tomllib.loads((sequence / "calibration.toml").read_text())
    for key, value in values.items():
        if value is None:
            del doc[camera][key]
        else:
            doc[camera][key] = value
    (tmp_path / "calib.toml").write_text(tomli_w.dumps(doc))
    return str(tmp_path / "calib.toml")


K = [[800.0, 0.0, 319.5], [0.0, 800.0, 239.5]]


@pytest.mark.parametrize(
    "values, needle",
    [
        ({"matrix": [*K, [0.0, 0.0, 0.0]]}, "last row"),
        ({"matrix": [*K, [0.0, 0.0, 2.0]]}, "last row"),
        ({"size": [0.0, 0.0]}, "'size' must be positive"),
        ({"size": [100.0, 100.0]}, "principal point"),
    ],
)
def test_calibrations_that_cannot_be_right_are_refused(tmp_path, sequence, capsys, values, needle):
    calib = calibration_with(sequence, tmp_path, "cam_1", **values)
    assert main(track_args(sequence, tmp_path / "o.csv", **{"--cameras": calib})) == 2
    assert needle in one_error(capsys)


def test_a_camera_table_without_matrix_is_named(tmp_path, sequence, capsys):
    calib = calibration_with(sequence, tmp_path, "cam_2", matrix=None)
    assert main(track_args(sequence, tmp_path / "o.csv", **{"--cameras": calib})) == 2
    err = one_error(capsys)
    assert "'cam2'" in err and "[cam_2]" in err and "no 'matrix'" in err and "np.str_" not in err


def test_a_urdf_link_with_two_parents_is_refused(tmp_path, capsys):
    from kctrack import Body
    from kctrack.exceptions import UrdfError

    (tmp_path / "dag.urdf").write_text(
        "<robot name='r'><link name='a'><visual><geometry><box size='1 1 1'/></geometry></visual>"
        "</link><link name='b'/><link name='c'/>"
        "<joint name='j1' type='fixed'><parent link='a'/><child link='b'/></joint>"
        "<joint name='j2' type='fixed'><parent link='a'/><child link='c'/></joint>"
        "<joint name='j3' type='fixed'><parent link='b'/><child link='c'/></joint></robot>"
    )
    with pytest.raises(UrdfError, match="child of two joints"):
        Body.from_urdf(tmp_path / "dag.urdf")


def test_nothing_to_track_is_a_usage_error(tmp_path, sequence, capsys):
    (tmp_path / "empty.csv").write_text("frame,camera,u,v,du,dv\n")
    out = tmp_path / "o.csv"
    assert main(track_args(sequence, out, **{"--observations": str(tmp_path / "empty.csv")})) == 2
    assert "no rows" in one_error(capsys) and not out.exists()
    lines = (sequence / "start.csv").read_text().splitlines()
    (tmp_path / "late.csv").write_text(lines[0] + "\n" + lines[1].replace("0,", "50,", 1) + "\n")
    assert main(track_args(sequence, out, **{"--initial": str(tmp_path / "late.csv")})) == 2
    assert "nothing to track" in one_error(capsys) and not out.exists()


def test_random_bytes_as_npz_are_called_what_they_are(tmp_path, sequence, capsys):
    (tmp_path / "junk.npz").write_bytes(os.urandom(256))
    assert (
        main(
            track_args(
                sequence, tmp_path / "o.csv", **{"--observations": str(tmp_path / "junk.npz")}
            )
        )
        == 2
    )
    err = one_error(capsys)
    assert "not a valid .npz" in err and "allow_pickle" not in err


def test_native_libraries_print_nothing_before_kctracks_line(tmp_path, sequence):
    (tmp_path / "bad.urdf").write_text(
        "<robot name='r'><link name='a'/><joint name='j' type='revolute'>"
        "<parent link='a'/><child link='zz'/></joint></robot>"
    )
    args = track_args(sequence, tmp_path / "o.csv", **{"--urdf": str(tmp_path / "bad.urdf")})
    proc = subprocess.run([sys.executable, "-m", "kctrack", *args], capture_output=True, text=True)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_the_command_line_starts_without_the_numerical_libraries():
    heavy = "{'pinocchio', 'numba', 'cv2', 'trimesh'}"
    code = f"import sys, kctrack.cli; print(sorted({heavy} & set(sys.modules)))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"


def errors_and_warnings(capsys) -> list[str]:
    return capsys.readouterr().err.strip().splitlines()


def test_a_start_pose_outside_the_limits_is_clipped_with_a_warning(tmp_path, sequence, capsys):
    lines = (sequence / "start.csv").read_text().splitlines()
    header, row = lines[0].split(","), lines[1].split(",")
    row[header.index("j1_x")] = "9.0"
    (tmp_path / "wide.csv").write_text(lines[0] + "\n" + ",".join(row) + "\n")
    out = tmp_path / "o.csv"
    main(track_args(sequence, out, **{"--initial": str(tmp_path / "wide.csv")}))
    err = errors_and_warnings(capsys)
    assert any("outside the joint limits of j1_x; clipped" in line for line in err)


def test_joints_that_move_no_geometry_are_named(tmp_path, capsys):
    urdf = tmp_path / "bare.urdf"
    urdf.write_text(
        "<robot name='r'><link name='a'><visual><geometry><box size='0.4 0.4 0.4'/></geometry>"
        "</visual></link><link name='b'/>"
        "<joint name='hidden' type='revolute'><parent link='a'/><child link='b'/>"
        "<axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>"
    )
    seq = tmp_path / "seq"
    assert main(["simulate", "--urdf", str(urdf), "--out", str(seq), "--frames", "2"]) == 0
    capsys.readouterr()
    args = ["track", "--urdf", str(urdf), "--cameras", str(seq / "calibration.toml"),
            "--observations", str(seq / "observations.npz"), "--initial", str(seq / "start.csv"),
            "--out", str(tmp_path / "o.csv"), "--quiet"]  # fmt: skip
    assert main(args) == 0
    err = errors_and_warnings(capsys)
    assert any("move no geometry" in line and "hidden" in line for line in err)


def test_after_run_warnings_name_joints_frames_and_solves(capsys):
    from types import SimpleNamespace

    from kctrack.commands.track import _warn_after

    def frame(f, pinned=(), n_used=10):
        return SimpleNamespace(
            frame=f,
            pinned=list(pinned),
            n_pixels=10,
            n_used=n_used,
            keypoint_residuals=[],
            keypoint_camera=np.zeros(0, int),
            sides_exchanged=np.zeros(0, int),
        )

    seq = SimpleNamespace(
        results=[frame(0, ["j3_x"]), frame(1, ["j3_x"]), frame(2, n_used=0)],
        inexact_solves=2,
        restarts=[2],
        relaxed_steps=3,
    )
    _warn_after(seq, SimpleNamespace(unobserved="coast"), SimpleNamespace(names=["cam1"]))
    err = errors_and_warnings(capsys)
    assert len(err) == 5
    assert "too few pixels" in err[0] and "coasting" in err[0] and "j3_x (2)" in err[0]
    assert "lost" in err[1] and "(2)" in err[1]
    assert "fitted afresh" in err[2] and "image(s) 2" in err[2]
    assert "3 step(s) could not meet the constraints" in err[3]
    assert "2 step QP(s)" in err[4]


def test_a_skewed_calibration_warns_in_one_line(tmp_path, sequence, capsys):
    doc = tomllib.loads((sequence / "calibration.toml").read_text())
    doc["cam_1"]["matrix"][0][1] = 0.5
    (tmp_path / "calib.toml").write_text(tomli_w.dumps(doc))
    assert (
        main(
            track_args(sequence, tmp_path / "o.csv", **{"--cameras": str(tmp_path / "calib.toml")})
        )
        == 0
    )
    err = errors_and_warnings(capsys)
    assert err == [
        "kctrack: warning: camera 'cam1': skew K[0, 1] = 0.5 ignored, as OpenCV's camera model does"
    ]


def test_a_urdf_with_only_collision_geometry_tracks_on_it(tmp_path):
    from kctrack import Body
    from kctrack.exceptions import UrdfError

    body = (
        "<link name='a'><collision><geometry><sphere radius='0.2'/></geometry></collision></link>"
    )
    (tmp_path / "c.urdf").write_text(f"<robot name='r'>{body}</robot>")
    with pytest.warns(UserWarning, match="using the collision geometry"):
        parts = Body.from_urdf(tmp_path / "c.urdf").parts
    assert len(parts) == 1 and abs(parts[0].radius - 0.2) < 0.01
    (tmp_path / "none.urdf").write_text("<robot name='r'><link name='a'/></robot>")
    with pytest.raises(UrdfError, match="no visual geometry"):
        Body.from_urdf(tmp_path / "none.urdf")


def test_pixels_outside_their_camera_are_counted(tmp_path, sequence, capsys):
    (tmp_path / "obs.csv").write_text(
        "frame,camera,u,v,du,dv\n0,cam1,5000,10,0,0\n0,cam2,10,10,0,0\n"
    )
    main(track_args(sequence, tmp_path / "o.csv", **{"--observations": str(tmp_path / "obs.csv")}))
    err = errors_and_warnings(capsys)
    assert any("1 row(s) lie outside their camera's image (cam1 1)" in line for line in err)


def test_the_report_marks_poorly_fitted_frames():
    from kctrack.plots import poorly_fitted

    poor = poorly_fitted({"a": [5.0, 5.2, 30.0, 4.9, float("nan")], "b": [3.0, 3.1, 3.0, 9.0, 3.0]})
    assert poor.tolist() == [False, False, True, True, False]
