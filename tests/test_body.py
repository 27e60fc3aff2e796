"""The body (kctrack.body): kinematics handed to readers, placements as copies, WORLD Jacobians."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest


def test_part_jacobians_equal_pinocchios_joint_jacobians(any_body):
    """The masked data.J shortcut gives getJointJacobian(WORLD) of each part's joint."""
    body = any_body
    if body._jacobian_columns is None:
        pytest.skip("Pinocchio's own mimic joints: part_jacobians calls getJointJacobian itself")
    data = body.kinematics(body.random_configuration(np.random.default_rng(3)))
    J = body.part_jacobians(data)
    for k, part in enumerate(body.parts):
        expected = np.zeros((6, body.nv))
        if part.joint_id:
            expected = pin.getJointJacobian(body.model, data, part.joint_id, pin.WORLD)
        for m in body.mimics:  # kctrack's own couplings fold onto the parent
            expected[:, m.parent_idx_v] += m.multiplier * expected[:, m.idx_v]
            expected[:, m.idx_v] = 0.0
        np.testing.assert_array_equal(J[k], expected)


def test_supports_and_scratch_leave_a_kinematics_data_alone(any_body):
    """part_support / joint_support read a generic pose in a Data of their own, and
    :meth:`Body.scratch` has its own: the data :meth:`Body.kinematics` handed out stays."""
    body = any_body
    q = body.random_configuration(np.random.default_rng(7), 0.5)
    data = body.kinematics(q)
    before = [M.homogeneous.copy() for M in body.part_placements(data=data)]
    J_before = body.part_jacobians(data).copy()
    assert body.part_support().shape == (len(body.parts), body.nv)
    assert body.joint_support().shape == (body.model.njoints, body.nv)
    body.scratch(body.neutral())
    for M, H in zip(body.part_placements(data=data), before, strict=True):
        np.testing.assert_array_equal(M.homogeneous, H)
    np.testing.assert_array_equal(body.part_jacobians(data), J_before)


def test_placements_are_copies_later_kinematics_leave_alone(body_cache):
    from conftest import load_body

    body = load_body(body_cache, "human")
    rng = np.random.default_rng(3)
    q0, q1 = (body.random_configuration(rng, 0.5) for _ in range(2))
    parts, joints = body.part_placements(q0), body.joint_placements(None, body.kinematics(q0))
    held = [M.homogeneous.copy() for M in parts + joints]
    body.kinematics(q1)
    body.scratch(q1)
    assert [M.homogeneous.tolist() for M in parts + joints] == [H.tolist() for H in held]
    assert not np.allclose(body.part_placements(q1)[1].homogeneous, held[1])
    with pytest.raises(TypeError, match="q or data"):
        body.part_placements()


def test_a_copied_body_has_a_model_and_data_of_its_own(body_cache):
    """Body.copy: moving the copy's joint placements or kinematics leaves the original alone."""
    from conftest import load_body

    body = load_body(body_cache, "human")
    copy = body.copy()
    q = body.random_configuration(np.random.default_rng(5))
    data = body.kinematics(q)
    before = [M.homogeneous for M in body.part_placements(data=data)]
    given = body.model.jointPlacements[3].translation.copy()
    copy.model.jointPlacements[3].translation = given + np.array([0.1, 0.0, 0.0])
    copy.kinematics(copy.neutral())
    for M, M0 in zip(body.part_placements(data=data), before, strict=True):
        np.testing.assert_array_equal(M.homogeneous, M0)
    np.testing.assert_array_equal(body.model.jointPlacements[3].translation, given)
    assert copy.parts is body.parts  # the meshes are shared, read-only
