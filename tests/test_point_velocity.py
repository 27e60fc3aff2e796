"""W, E and M blocks (eqs. 3-6) against central finite differences on the manifold."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from kctrack.motion.point_velocity import placements_arrays, point_jacobian, w_block, world_points

H = 1e-6


def positions(body, q, part, local):
    R, t = placements_arrays(body.part_placements(q))
    return world_points(R, t, part, local)


@pytest.mark.parametrize("seed", [0, 1])
def test_point_jacobian_matches_finite_differences(any_body, seed):
    body = any_body
    rng = np.random.default_rng(seed)
    q = body.random_configuration(rng)
    if body.fixed_base:  # the fixed base sits anywhere in the world
        body.set_base_placement(pin.SE3.Random())
    part, local = body.sample_surface(5, seed)
    data = body.kinematics(q)
    X = world_points(*placements_arrays(body.part_placements(data=data)), part, local)
    M = point_jacobian(X, part, body.part_jacobians(data))
    fd = np.empty_like(M)
    for k in range(body.nv):
        e = np.zeros(body.nv)
        e[k] = H
        plus = positions(body, body.integrate(q, e), part, local)
        minus = positions(body, body.integrate(q, -e), part, local)
        fd[:, :, k] = (plus - minus) / (2 * H)
    assert body.model.nq != body.model.nv or body.fixed_base
    np.testing.assert_allclose(M, fd, atol=1e-7)
    if body.fixed_base:
        body.set_base_placement(pin.SE3.Identity())


def test_base_columns_move_points_as_a_rigid_twist(body_cache):
    """With the base at the world frame, a base twist (v, w) moves every point by v + w x X.

    Checked against ``np.cross`` and against finite differences of ``pin.integrate``,
    not against ``w_block`` (which ``point_jacobian`` is built from).
    """
    from conftest import load_body

    body = load_body(body_cache, "human")
    rng = np.random.default_rng(3)
    q = body.random_configuration(rng)
    q[:7] = [0, 0, 0, 0, 0, 0, 1]
    part, local = body.sample_surface(4, 3)
    data = body.kinematics(q)
    X = world_points(*placements_arrays(body.part_placements(data=data)), part, local)
    M = point_jacobian(X, part, body.part_jacobians(data))
    twist = rng.normal(size=6)
    expected = twist[:3] + np.cross(twist[3:], X)
    np.testing.assert_allclose(M[:, :, :6] @ twist, expected, atol=1e-12)
    h = 1e-6
    step = np.zeros(body.nv)
    step[:6] = h * twist
    moved = [
        world_points(*placements_arrays(body.part_placements(body.integrate(q, s))), part, local)
        for s in (step, -step)
    ]
    np.testing.assert_allclose((moved[0] - moved[1]) / (2 * h), expected, atol=1e-7)
    np.testing.assert_allclose(w_block(X) @ twist, expected, atol=1e-12)


def test_e_block_is_zero_for_non_ancestor_joints(body_cache):
    from conftest import load_body

    body = load_body(body_cache, "paper_chain")
    q = body.random_configuration(np.random.default_rng(4))
    part, local = body.sample_surface(3, 4)
    data = body.kinematics(q)
    X = world_points(*placements_arrays(body.part_placements(data=data)), part, local)
    M = point_jacobian(X, part, body.part_jacobians(data))
    base_points = part == 0  # the base part is an ancestor of no joint
    assert np.all(M[base_points][:, :, 6:] == 0.0)
    assert np.abs(M[~base_points][:, :, 6:]).max() > 0.01
