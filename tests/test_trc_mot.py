"""TRC and MOT outputs read back with plain parsers that follow Pose2Sim's and OpenSim's layout."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_body
from scipy.spatial.transform import Rotation

from kctrack.io.mot import write_mot
from kctrack.io.pose_table import PoseTable
from kctrack.io.trc import write_trc


def read_trc(path):
    """A TRC as Pose2Sim writes it: names on line 4, data from line 6, Y-up metres."""
    lines = path.read_text().splitlines()
    meta = dict(zip(lines[1].split("\t"), lines[2].split("\t"), strict=True))
    names = [n for n in lines[3].split("\t")[2:] if n]
    rows = np.array([line.split("\t") for line in lines[5:]], dtype=float)
    return meta, names, rows[:, 0], rows[:, 1], rows[:, 2:].reshape(len(rows), -1, 3)


def read_mot(path):
    """OpenSim storage: key=value header lines up to endheader, then a tab table."""
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    header = dict(line.split("=", 1) for line in lines[1:end] if "=" in line)
    columns = lines[end + 1].split("\t")
    values = np.array([line.split("\t") for line in lines[end + 2 :]], dtype=float)
    return header, columns, values


def test_trc_is_pose2sims_layout_and_axes(tmp_path):
    rng = np.random.default_rng(0)
    world = rng.normal(size=(4, 3, 3))
    write_trc(tmp_path / "k.trc", ["RHip", "LHip", "Neck"], np.arange(4) + 10, world, 60.0)
    meta, names, frame, time, xyz = read_trc(tmp_path / "k.trc")
    assert names == ["RHip", "LHip", "Neck"]
    assert meta["NumFrames"] == "4" and meta["NumMarkers"] == "3" and meta["Units"] == "m"
    np.testing.assert_array_equal(frame, np.arange(4) + 11)  # Frame# k is image k - 1
    np.testing.assert_allclose(time, frame / 60.0, atol=1e-6)
    # TRC X, Y, Z = world Y, Z, X
    np.testing.assert_allclose(xyz, world[..., [1, 2, 0]], atol=1e-6)


def test_trc_matches_the_shared_pose2sim_file_layout():
    from pathlib import Path

    shared = Path(__file__).resolve().parents[2] / "shared" / "data" / "pose2sim_static_trial"
    theirs = next((shared / "pose-3d").glob("*_0-12.trc"), None)
    if theirs is None:
        pytest.skip("the shared Pose2Sim trial is not beside the checkout")
    meta, names, frame, time, xyz = read_trc(theirs)
    assert "RHip" in names and frame[0] == 1 and abs(time[0] - 1 / 60) < 1e-9


def test_mot_holds_degrees_and_the_base_in_opensims_axes(tmp_path, body_cache):
    body = load_body(body_cache, "toy_continuous")
    rng = np.random.default_rng(1)
    qs = [body.random_configuration(rng) for _ in range(3)]
    table = PoseTable.from_configurations(body, [0, 1, 2], qs)
    write_mot(tmp_path / "a.mot", body, table, 30.0)
    header, columns, values = read_mot(tmp_path / "a.mot")
    assert header["inDegrees"] == "yes" and header["nRows"] == "3"
    assert int(header["nColumns"]) == len(columns) == values.shape[1]
    np.testing.assert_allclose(values[:, 0], np.arange(3) / 30.0)
    for k, c in enumerate(body.coordinates):
        col = values[:, columns.index(c.name)]
        expected = table.joints[:, k] if body.is_prismatic(c) else np.degrees(table.joints[:, k])
        np.testing.assert_allclose(col, expected, atol=1e-6)
    root = body.root_link
    np.testing.assert_allclose(
        values[:, [columns.index(f"{root}_t{a}") for a in "xyz"]],
        table.base[:, [1, 2, 0]],
        atol=1e-7,
    )
    # the base rotation back from the Euler angles: ground (Y-up) axes, OpenSim's body axes
    e = np.radians(values[:, [columns.index(f"{root}_{n}") for n in ("tilt", "list", "rotation")]])
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # W -> ground
    B = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # root -> OpenSim body
    for row, quat in zip(e, table.base[:, 3:7], strict=True):
        R = A.T @ Rotation.from_euler("ZXY", row).as_matrix() @ B
        np.testing.assert_allclose(R, pin.Quaternion(quat).toRotationMatrix(), atol=1e-6)


@pytest.mark.parametrize(
    ("turn", "expected"),
    [
        (np.eye(3), (0.0, 0.0, 0.0)),  # upright, facing W's +y: OpenSim's zero
        (Rotation.from_euler("y", 20, degrees=True).as_matrix(), (-20.0, 0.0, 0.0)),  # nose down
        (Rotation.from_euler("x", 15, degrees=True).as_matrix(), (0.0, 15.0, 0.0)),  # right hip low
        (Rotation.from_euler("z", 30, degrees=True).as_matrix(), (0.0, 0.0, 30.0)),  # turned left
    ],
)
def test_mot_pelvis_angles_mean_opensims(tmp_path, body_cache, turn, expected):
    """An anterior tilt is negative, a list lowers the right hip, a rotation turns left."""
    body = load_body(body_cache, "human")
    q = body.neutral()
    facing_y = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    q[3:7] = Rotation.from_matrix(facing_y @ turn).as_quat()  # pinocchio's x, y, z, w
    table = PoseTable.from_configurations(body, [0], [q])
    write_mot(tmp_path / "a.mot", body, table, 30.0)
    _, columns, values = read_mot(tmp_path / "a.mot")
    got = [values[0, columns.index(f"pelvis_{n}")] for n in ("tilt", "list", "rotation")]
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_mot_writes_the_bundled_humans_neck_flexion_with_opensims_sign(tmp_path, body_cache):
    """The URDF's neck_flexion > 0 bends the head forward; Pose2Sim's OpenSim model's, back."""
    from kctrack.keypoints.keypoint_map import named_map

    body = load_body(body_cache, "human")
    kp = named_map("BODY_25B", body).on_body(body)
    nose = kp.map.names.index("Nose")
    q = body.neutral()
    before = kp.world_points(body, q)[nose]
    q[body.model.joints[body.model.getJointId("neck_flexion")].idx_q] = 0.3
    assert kp.world_points(body, q)[nose][0] > before[0] + 0.01  # forward (x)
    write_mot(tmp_path / "a.mot", body, PoseTable.from_configurations(body, [0], [q]), 30.0)
    _, columns, values = read_mot(tmp_path / "a.mot")
    np.testing.assert_allclose(values[0, columns.index("neck_flexion")], -np.degrees(0.3))
    np.testing.assert_allclose(values[0, columns.index("neck_bending")], 0.0)


def test_streamed_rows_match_the_whole_table_writers(tmp_path, body_cache):
    """``kctrack run`` writes rows as they come; the files equal the whole-table writers'."""
    from kctrack.io.pose_table import write_pose_csv
    from kctrack.io.track_stream import TrackWriter
    from kctrack.outputs import outputs

    body = load_body(body_cache, "human")
    rng = np.random.default_rng(3)
    qs = [body.random_configuration(rng) for _ in range(5)]
    for q in qs:
        q[:3] = rng.normal(size=3)
    frames = list(range(7, 12))
    points = rng.normal(size=(5, 2, 3))
    table = PoseTable.from_configurations(body, frames, qs)
    whole = tmp_path / "whole"
    write_pose_csv(whole / "poses.csv", body, table)
    write_trc(whole / "keypoints.trc", ["A", "B"], np.array(frames), points, 30.0)
    write_mot(whole / "angles.mot", body, table, 30.0)
    for expected in (5, 9):  # 9: the headers first announce too many rows, then are rewritten
        streamed = tmp_path / f"streamed{expected}"
        with outputs(), TrackWriter(streamed, body, ["A", "B"], 30.0, expected) as rows:
            for f, q, p in zip(frames, qs, points, strict=True):
                rows.add(f, q, p)
            assert not (streamed / "poses.csv").exists()  # staged until the block ends
        for name in ("poses.csv", "keypoints.trc", "angles.mot"):
            assert (streamed / name).read_text() == (whole / name).read_text(), name
