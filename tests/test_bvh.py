"""BVH output read back by bvhio: the hierarchy, and every joint where Pinocchio puts it."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_body

from kctrack.io.bvh import write_bvh

bvhio = pytest.importorskip("bvhio")

P = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # world -> Y-up


@pytest.mark.parametrize("name", ["human", "panda", "toy_continuous"])
def test_bvh_joints_are_where_pinocchio_puts_them(tmp_path, body_cache, name):
    body = load_body(body_cache, name)
    rng = np.random.default_rng(2)
    qs = [body.random_configuration(rng, 0.5) for _ in range(3)]
    write_bvh(tmp_path / "b.bvh", body, qs, 30.0)
    root = bvhio.readAsHierarchy(str(tmp_path / "b.bvh"))
    joints = {j.Name: j for j, _, _ in root.layout()}
    first = 1 if not body.fixed_base else 0
    assert len(joints) == body.model.njoints - first
    for f, q in enumerate(qs):
        root.loadPose(f)
        oMi = body.joint_placements(None, body.scratch(q))
        for j in range(first + 1, body.model.njoints):
            got = np.array(joints[body.model.names[j]].PositionWorld)
            np.testing.assert_allclose(got, P @ oMi[j].translation, atol=1e-4)


def test_the_bvh_rest_pose_stands_as_the_urdf_stands(tmp_path, body_cache):
    """The bind pose (offsets only) is the neutral body seen Y-up: feet down, head up."""
    body = load_body(body_cache, "human")
    write_bvh(tmp_path / "b.bvh", body, [body.neutral()], 30.0)
    root = bvhio.readAsHierarchy(str(tmp_path / "b.bvh"))
    root.loadRestPose()
    joints = {j.Name: np.array(j.PositionWorld) for j, _, _ in root.layout()}
    neutral = body.joint_placements(None, body.scratch(body.neutral()))
    base = neutral[1].translation
    for j in range(2, body.model.njoints):  # every joint at its neutral place, Y-up
        expected = P @ (neutral[j].translation - base)
        np.testing.assert_allclose(joints[body.model.names[j]], expected, atol=1e-6)
    ankle = next(n for n in joints if "ankle" in n.lower())
    head = max(joints, key=lambda n: joints[n][1])
    assert joints[ankle][1] < -0.7 and joints[head][1] > 0.4  # metres, from the pelvis
