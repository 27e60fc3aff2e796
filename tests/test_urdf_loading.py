"""URDF bodies as kctrack reads them: parse errors, meshes, packages, mimic joints, limits."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_body

from kctrack import (
    Body,
    PoseTable,
    read_pose_csv,
    write_pose_csv,
)
from kctrack.exceptions import (
    MeshNotFound,
    UrdfError,
)


def test_urdf_that_does_not_parse(tmp_path):
    (tmp_path / "bad.urdf").write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(UrdfError, match="bad.urdf.*does not parse"):
        Body.from_urdf(tmp_path / "bad.urdf")


def test_missing_mesh(tmp_path):
    (tmp_path / "m.urdf").write_text(
        '<robot name="m"><link name="a"><visual><geometry>'
        '<mesh filename="package://nowhere/meshes/a.stl"/></geometry></visual></link></robot>'
    )
    with pytest.raises(MeshNotFound, match="package://nowhere/meshes/a.stl"):
        Body.from_urdf(tmp_path / "m.urdf")


def test_package_dir_resolves_meshes(tmp_path):
    import shutil

    from kctrack.data import urdf_dir

    pkg = tmp_path / "share" / "mypkg" / "meshes"
    pkg.mkdir(parents=True)
    shutil.copy(urdf_dir() / "meshes" / "unit_sphere.stl", pkg / "s.stl")
    (tmp_path / "m.urdf").write_text(
        '<robot name="m"><link name="a"><visual><geometry>'
        '<mesh filename="package://mypkg/meshes/s.stl" scale="0.1 0.2 0.3"/></geometry></visual>'
        "</link></robot>"
    )
    body = Body.from_urdf(tmp_path / "m.urdf", package_dirs=[tmp_path / "share"])
    np.testing.assert_allclose(body.parts[0].mesh.extents, [0.2, 0.4, 0.6], rtol=1e-2)


def test_meshes_trimesh_cannot_read_come_through_assimp(recwarn):
    # anymal's foot .dae has a broken texture reference: pycollada drops its geometry
    from kctrack.body.packages import default_package_dirs

    robots = default_package_dirs()[0] / "example-robot-data" / "robots"
    body = Body.from_urdf(robots / "anymal_b_simple_description" / "robots" / "anymal.urdf")
    shank = next(p for p in body.parts if p.name == "LF_KFE")
    assert "LF_ADAPTER" in shank.links  # the foot mesh, fixed to the shank
    assert shank.mesh.bounds[0, 2] < -0.3  # it reaches down to the foot
    assert not [w for w in recwarn if "holds no triangles" in str(w.message)]


def test_joints_that_move_no_geometry_are_named(tmp_path):
    sphere = '<visual><geometry><sphere radius="0.1"/></geometry></visual>'
    joint = (
        '<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/>'
        '<origin xyz="0 0 0.3"/><axis xyz="1 0 0"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )
    (tmp_path / "t.urdf").write_text(
        f'<robot name="t"><link name="a">{sphere}</link><link name="b">{sphere}</link>'
        '<link name="c"/>'
        + joint.format("j1", "a", "b")
        + joint.format("j2", "b", "c")
        + "</robot>"
    )
    body = Body.from_urdf(tmp_path / "t.urdf")
    assert body.coordinates_without_geometry() == ["j2"]
    support = body.part_support()
    assert support.shape == (len(body.parts), body.nv) and not support[:, -1].any()


def test_mimic_joint_ordered_before_its_parent_is_coupled(body_cache, tmp_path):
    """Pinocchio refuses such a mimic joint; kctrack couples it itself."""
    body = load_body(body_cache, "mimic_toy")
    assert body.joint_names == ["zslide"] and [m.name for m in body.mimics] == ["atwin_joint"]
    q = body.random_configuration(np.random.default_rng(2))
    m = body.mimics[0]
    assert q[m.idx_q] == pytest.approx(-1.5 * q[m.parent_idx_q] + 0.01)
    write_pose_csv(tmp_path / "p.csv", body, PoseTable.from_configurations(body, [0], [q]))
    back = read_pose_csv(tmp_path / "p.csv", body).configuration(body, 0)
    np.testing.assert_allclose(pin.difference(body.model, back, q), 0.0, atol=1e-12)
    assert np.all(
        body.part_jacobians(body.kinematics(q))[:, :, m.idx_v] == 0.0
    )  # folded onto the parent


def test_clip_and_limit_gaps_follow_the_urdf_limits(body_cache):
    body = load_body(body_cache, "panda")
    lo, hi = body.model.lowerPositionLimit, body.model.upperPositionLimit
    q = body.neutral()
    q[0], q[3] = hi[0] + 1.0, lo[3] - 1.0
    clipped = body.clip(q)
    assert clipped[0] == hi[0] and clipped[3] == lo[3] and q[0] == hi[0] + 1.0  # a copy
    gap_lo, gap_hi = body.limit_gaps(clipped)
    np.testing.assert_allclose(gap_lo, lo - clipped)
    np.testing.assert_allclose(gap_hi, hi - clipped)


def test_bundled_human_at_zero_stands_as_pose2sims_model():
    """Coordinates named as OpenSim's mean the same posture at 0: each aligned segment of the
    bundled landmarks (trunk, head, thighs, shanks, upper arms) points, with every coordinate 0,
    where Pose2Sim's OpenSim model's markers do (tests/data/pose2sim_model_zero.json), in the
    pelvis frame; before the alignment they were 3.5-16 deg apart."""
    import json
    from pathlib import Path

    from kctrack.data import bundled_urdf
    from kctrack.keypoints.landmarks import LANDMARKS

    fixture = Path(__file__).parent / "data" / "pose2sim_model_zero.json"
    theirs = {k: np.array(v) for k, v in json.loads(fixture.read_text())["markers"].items()}
    body = Body.from_urdf(bundled_urdf("human"))
    data = body.model.createData()
    pin.framesForwardKinematics(body.model, data, body.neutral())
    to_opensim = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    ours = {}
    for name, (frame, offset) in LANDMARKS["human"].items():
        ours[name] = to_opensim @ data.oMf[body.model.getFrameId(frame)].act(np.array(offset))
    for P in (ours, theirs):
        P["MidHip"] = (P["RHip"] + P["LHip"]) / 2
    segments = [("MidHip", "Neck"), ("RShoulder", "LShoulder"), ("Neck", "Nose"), ("REye", "LEye")]
    limbs = (("Hip", "Knee"), ("Knee", "Ankle"), ("Shoulder", "Elbow"))
    segments += [(f"{s}{a}", f"{s}{b}") for s in "RL" for a, b in limbs]
    for a, b in segments:
        u, v = ours[b] - ours[a], theirs[b] - theirs[a]
        gap = np.degrees(np.arccos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1)))
        assert gap < 0.2, (a, b, gap)
