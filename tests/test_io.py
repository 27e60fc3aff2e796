"""Calibration TOML, pose CSV and observation table: round trips and clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_body

from kctrack import (
    Body,
    PoseTable,
    read_calibration,
    read_pose_csv,
    write_calibration,
    write_pose_csv,
)
from kctrack.exceptions import (
    CalibrationError,
    ObservationError,
    PoseTableError,
    UnknownName,
)
from kctrack.io.observations import Observations, read_observations, write_observations
from kctrack.simulate.rig import ring_rig

TOY_URDF = (Path(__file__).resolve().parent / "data" / "toy_continuous.urdf").read_text()


@pytest.fixture
def toy_body(tmp_path) -> Body:
    path = tmp_path / "toy.urdf"
    path.write_text(TOY_URDF)
    return Body.from_urdf(path)


def test_calibration_round_trip(tmp_path):
    rig = ring_rig(4, distortion=np.array([-0.15, 0.01, 1e-3, 2e-3, 0.001]))
    write_calibration(tmp_path / "calib.toml", rig)
    back = read_calibration(tmp_path / "calib.toml")
    assert back.names == rig.names
    for a, b in zip(rig, back, strict=True):
        np.testing.assert_allclose(a.matrix, b.matrix)
        np.testing.assert_allclose(a.distortion, b.distortion)
        np.testing.assert_allclose(a.rvec, b.rvec)
        np.testing.assert_allclose(a.tvec, b.tvec)
        assert a.size == b.size


def test_calibration_reads_aniposelib_layout(tmp_path):
    (tmp_path / "c.toml").write_text(
        '[cam_0]\nname = "left"\nsize = [ 1280, 720,]\n'
        "matrix = [ [ 900.0, 0.0, 639.5,], [ 0.0, 900.0, 359.5,], [ 0.0, 0.0, 1.0,],]\n"
        "distortions = [ -0.1, 0.01, 0.0, 0.0,]\nrotation = [ 0.1, 0.2, 0.3,]\n"
        "translation = [ 0.0, 0.1, 3.0,]\nfisheye = false\n\n"
        "[metadata]\nadjusted = false\nerror = 0.3\n"
    )
    rig = read_calibration(tmp_path / "c.toml")
    assert rig.names == ["left"]
    assert rig["left"].size == (1280.0, 720.0)
    np.testing.assert_allclose(rig["left"].distortion, [-0.1, 0.01, 0, 0, 0])


@pytest.mark.parametrize(
    "text, message",
    [
        ("[cam1\nmatrix = 1", "malformed TOML"),
        (
            "[c]\nmatrix = [[1,0,0],[0,1,0],[0,0,1]]\nsize=[2,2]\ndistortions=[0,0,0,0]\n"
            "rotation=[0,0,0]\ntranslation=[0,0,0]\nfisheye = true\n",
            "fisheye",
        ),
        (
            "[c]\nmatrix = [[1,0,0],[0,1,0],[0,0,1]]\nsize=[2,2]\ndistortions=[0,0,0]\n"
            "rotation=[0,0,0]\ntranslation=[0,0,0]\n",
            "distortions",
        ),
        (
            "[c]\nmatrix = [[1,0,0],[0,1,0],[0,0,1]]\nsize=[2,2]\ndistortions=[0,0,0,0]\n"
            "translation=[0,0,0]\n",
            "missing 'rotation'",
        ),
        ("[metadata]\nx = 1\n", "no camera"),
    ],
)
def test_calibration_errors(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(CalibrationError, match=message) as info:
        read_calibration(path)
    assert "bad.toml" in str(info.value)


def test_unknown_camera_name_lists_known_ones():
    rig = ring_rig(2)
    with pytest.raises(UnknownName, match="cam1, cam2"):
        rig["cam9"]


def test_pose_csv_round_trip_with_continuous_and_mimic(tmp_path, toy_body):
    body = toy_body
    assert sorted(body.joint_names) == ["slide", "spin"]  # the mimic joint is no column
    kinds = {c.name: c.kind for c in body.coordinates}
    assert kinds == {"spin": "angle", "slide": "scalar"}
    rng = np.random.default_rng(0)
    qs = [body.random_configuration(rng) for _ in range(5)]
    table = PoseTable.from_configurations(body, range(5), qs)
    write_pose_csv(tmp_path / "p.csv", body, table)
    back = read_pose_csv(tmp_path / "p.csv", body)
    for r, q in enumerate(qs):  # equal on the manifold (a quaternion and its negative agree)
        diff = pin.difference(body.model, back.configuration(body, r), q)
        np.testing.assert_allclose(diff, 0.0, atol=1e-12)
    spin = back.joints[:, body.joint_names.index("spin")]
    assert abs(spin[0]) <= np.pi and np.all(np.abs(np.diff(spin)) <= np.pi)


def test_pose_rows_are_continuous_and_start_as_written(toy_body):
    """A continuous joint crossing pi and a base turning through 180 deg: no jumps.

    A configuration fixes an angle only modulo 2 pi and a quaternion only up to
    its sign; the rows follow the start row as it was written (here 2 pi above
    the principal angle, and with qw < 0) and then move without jumps.
    """
    body = toy_body
    k = body.joint_names.index("spin")
    angles = np.linspace(2.8, 3.6, 9)  # crosses pi
    turns = np.linspace(2.6, 3.8, 9)  # the base's yaw, through pi
    qs = []
    for a, yaw in zip(angles, turns, strict=True):
        q = body.neutral()
        body.set_base_pose(q, [0, 0, 0, 0, 0, np.sin(yaw / 2), np.cos(yaw / 2)])
        values = np.zeros(len(body.joint_names))
        values[k] = a
        body.set_joint_values(q, values)
        qs.append(q)
    table = PoseTable.from_configurations(body, range(9), qs)
    np.testing.assert_allclose(table.joints[:, k], angles, atol=1e-12)
    quat = table.base[:, 3:]
    assert np.all(np.einsum("ij,ij->i", quat[1:], quat[:-1]) > 0.9)
    start = PoseTable.from_configurations(body, [0], qs[:1])
    start.joints[0, k] += 2 * np.pi
    start.base[0, 3:] *= -1.0
    follows = PoseTable.from_configurations(body, range(9), qs, like=start)
    np.testing.assert_allclose(follows.joints[:, k], angles + 2 * np.pi, atol=1e-12)
    np.testing.assert_allclose(follows.base[:, 3:], -quat, atol=1e-12)


def test_pose_errors_wrap_only_continuous_joints(tmp_path, toy_body):
    """2 pi + 0.1 on the continuous joint is 0.1; 4 m on the prismatic one stays 4 m."""
    from kctrack.evaluation import pose_errors

    body = toy_body
    truth = PoseTable.from_configurations(body, [0], [body.neutral()])
    write_pose_csv(tmp_path / "t.csv", body, truth)
    estimate = read_pose_csv(tmp_path / "t.csv", body)
    estimate.joints[0, body.joint_names.index("spin")] += 2 * np.pi + 0.1
    estimate.joints[0, body.joint_names.index("slide")] += 4.0
    err = pose_errors(truth, estimate)
    np.testing.assert_allclose(err.joints[0, body.joint_names.index("spin")], 0.1, atol=1e-12)
    np.testing.assert_allclose(err.joints[0, body.joint_names.index("slide")], 4.0, atol=1e-12)


def test_pose_csv_mimic_panda(tmp_path, body_cache):
    body = load_body(body_cache, "panda")
    assert "panda_finger_joint2" not in body.joint_names
    assert "panda_finger_joint1" in body.joint_names
    q = body.random_configuration(np.random.default_rng(1))
    write_pose_csv(tmp_path / "p.csv", body, PoseTable.from_configurations(body, [3], [q]))
    back = read_pose_csv(tmp_path / "p.csv", body)
    np.testing.assert_allclose(back.configuration(body, 0), q, atol=1e-12)
    assert back.frames.tolist() == [3]


def test_pose_csv_any_column_order_and_extras(tmp_path, toy_body):
    (tmp_path / "p.csv").write_text(
        "slide,extra,frame,base_qw,base_x,base_y,base_z,base_qx,base_qy,base_qz,spin\n"
        "0.1,zzz,7,1,0.5,0,0,0,0,0,3.0\n"
    )
    table = read_pose_csv(tmp_path / "p.csv", toy_body)
    assert table.frames.tolist() == [7]
    values = dict(zip(toy_body.joint_names, table.joints[0], strict=True))
    assert values == {"spin": 3.0, "slide": 0.1}
    np.testing.assert_allclose(table.base[0], [0.5, 0, 0, 0, 0, 0, 1])


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "frame,base_x,base_y,base_z,base_qx,base_qy,base_qz,base_qw,spin\n0,0,0,0,0,0,0,1,0\n",
            "missing column.*slide",
        ),
        (
            "frame,base_x,base_y,base_z,base_qx,base_qy,base_qz,base_qw,spin,slide\n"
            "0,0,0,0,0,0,0,1,nan,0\n",
            "not finite",
        ),
        (
            "frame,base_x,base_y,base_z,base_qx,base_qy,base_qz,base_qw,spin,slide\n"
            "0,0,0,0,0,0,0,1,abc,0\n",
            "not a number",
        ),
        (
            "frame,base_x,base_y,base_z,base_qx,base_qy,base_qz,base_qw,spin,slide\n"
            "0,0,0,0,0,0,0,2,0,0\n",
            "quaternion",
        ),
        ("frame,base_x\n", "at least one pose row"),
    ],
)
def test_pose_csv_errors(tmp_path, toy_body, text, message):
    (tmp_path / "p.csv").write_text(text)
    with pytest.raises(PoseTableError, match=message) as info:
        read_pose_csv(tmp_path / "p.csv", toy_body)
    assert "p.csv" in str(info.value)


def test_unknown_joint_name(toy_body):
    with pytest.raises(UnknownName, match="unknown joint 'knee'.*slide, spin"):
        toy_body.coordinate("knee")


def test_observations_round_trip_and_errors(tmp_path):
    rig = ring_rig(2)
    rng = np.random.default_rng(0)
    n = 50
    obs = Observations(
        rng.integers(0, 4, n),
        rng.integers(0, 2, n),
        rng.uniform(0, 400, (n, 2)),
        rng.normal(size=(n, 2)),
        rng.uniform(0.1, 1, n),
        rig.names,
    )
    for suffix in ("npz", "csv"):
        write_observations(tmp_path / f"o.{suffix}", obs)
        back = read_observations(tmp_path / f"o.{suffix}", rig)
        np.testing.assert_array_equal(back.frame, obs.frame)
        np.testing.assert_array_equal(back.camera, obs.camera)
        np.testing.assert_allclose(back.uv, obs.uv)
        np.testing.assert_allclose(back.weight, obs.weight)
    assert back.rows(2).stop - back.rows(2).start == np.count_nonzero(obs.frame == 2)
    (tmp_path / "bad.csv").write_text("frame,camera,u,v,du,dv\n0,camX,1,2,3,4\n")
    with pytest.raises(ObservationError, match="unknown camera name.*'camX'.*cam1, cam2"):
        read_observations(tmp_path / "bad.csv", rig)
    (tmp_path / "nan.csv").write_text("frame,camera,u,v,du,dv\n0,cam1,1,2,nan,4\n")
    with pytest.raises(ObservationError, match="'du'.*not finite"):
        read_observations(tmp_path / "nan.csv", rig)
    np.savez(tmp_path / "short.npz", frame=[0], camera=["cam1"], u=[1.0], v=[1.0], du=[0.0])
    with pytest.raises(ObservationError, match="missing column.*dv"):
        read_observations(tmp_path / "short.npz", rig)


def test_observation_csv_quoted_names_and_extra_columns(tmp_path):
    rig = ring_rig(2)
    (tmp_path / "q.csv").write_text(
        'frame,camera,u,v,du,dv\n1,"cam2",10,20,0.5,-0.5\n0,"cam1",11,21,0.25,0\n'
    )
    obs = read_observations(tmp_path / "q.csv", rig)
    assert obs.frame.tolist() == [0, 1] and obs.camera.tolist() == [0, 1]
    (tmp_path / "x.csv").write_text(
        "frame,camera,u,v,du,dv,note\n0,cam1,1,2,3,4,hello\n0,cam2,1,2,3,4,world\n"
    )
    obs = read_observations(tmp_path / "x.csv", rig)
    np.testing.assert_allclose(obs.duv, [[3, 4], [3, 4]])


class _Planted:
    """Pickles as a call that would leave a file behind if it ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_observation_npz_object_columns_are_read_without_running_pickles(tmp_path):
    """Object arrays (pandas' to_numpy()) of strings and numbers load; other pickles don't."""
    rig = ring_rig(2)
    columns = {
        "frame": np.array([1, 0], dtype=object),
        "camera": np.array(["cam2", b"cam1"], dtype=object),
        "u": np.array([10.0, np.float64(11.0)], dtype=object),
        "v": np.array([20.0, 21.0]),
        "du": np.array([0.5, 0.25]),
        "dv": np.array([-0.5, 0.0]),
    }
    np.savez(tmp_path / "o.npz", **columns)
    obs = read_observations(tmp_path / "o.npz", rig)
    assert obs.frame.tolist() == [0, 1] and obs.camera.tolist() == [0, 1]
    np.testing.assert_allclose(obs.uv, [[11, 21], [10, 20]])

    marker = tmp_path / "ran"
    planted = np.empty(2, dtype=object)
    planted[:] = [_Planted(marker), "cam1"]
    np.savez(tmp_path / "evil.npz", **{**columns, "camera": planted})
    with pytest.raises(ObservationError, match=r"evil.npz.*'camera'.*refusing to load"):
        read_observations(tmp_path / "evil.npz", rig)
    assert not marker.exists()
    np.savez(tmp_path / "odd.npz", **{**columns, "u": np.array([[1.0], "a"], dtype=object)})
    with pytest.raises(ObservationError, match="'u' holds Python objects"):
        read_observations(tmp_path / "odd.npz", rig)


def test_files_saved_by_spreadsheets_read_the_same(tmp_path, toy_body):
    """A UTF-8 byte-order mark (Excel's 'CSV UTF-8') and Windows line ends change nothing."""
    rig = ring_rig(2)
    write_calibration(tmp_path / "c.toml", rig)
    bom = "\ufeff".encode()
    (tmp_path / "bom.toml").write_bytes(bom + (tmp_path / "c.toml").read_bytes())
    assert read_calibration(tmp_path / "bom.toml").names == rig.names
    table = "frame,camera,u,v,du,dv\r\n0,cam1,1,2,3,4\r\n1,cam2,5,6,7,8\r\n"
    (tmp_path / "o.csv").write_bytes(bom + table.encode())
    obs = read_observations(tmp_path / "o.csv", rig)
    np.testing.assert_allclose(obs.duv, [[3, 4], [7, 8]])
    assert obs.camera.tolist() == [0, 1]
    pose = "frame,base_x,base_y,base_z,base_qx,base_qy,base_qz,base_qw,spin,slide\r\n"
    (tmp_path / "p.csv").write_bytes(bom + (pose + "3,0.5,0,0,0,0,0,1,0.2,0.1\r\n").encode())
    poses = read_pose_csv(tmp_path / "p.csv", toy_body)
    assert poses.frames.tolist() == [3]
    np.testing.assert_allclose(poses.base[0], [0.5, 0, 0, 0, 0, 0, 1])
