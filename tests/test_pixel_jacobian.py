"""The whole chain q -> distorted pixel (A of eq. 8) and its normal-equation form."""

from __future__ import annotations

import numpy as np
import pytest

from kctrack.motion.pixel_jacobian import (
    normal_equations,
    pixel_jacobian,
    project_and_differentiate,
    twist_to_pixel,
)
from kctrack.motion.point_velocity import placements_arrays, w_block, world_points
from kctrack.simulate.rig import ring_rig

H = 1e-6


def setup(body, seed, distortion):
    rng = np.random.default_rng(seed)
    q = body.random_configuration(rng, scale=0.5)
    if not body.fixed_base:
        q[:3] = rng.normal(0, 0.05, 3)
    rig = ring_rig(3, distance=3.0, distortion=distortion)
    part, local = body.sample_surface(6, seed)
    camera = rng.integers(0, len(rig), len(part))
    return q, rig, part, local, camera


def pixels_at(body, rig, q, part, local, camera):
    X = world_points(*placements_arrays(body.part_placements(q)), part, local)
    return project_and_differentiate(rig, camera, X)[0]


@pytest.mark.parametrize("distortion", [None, np.array([-0.15, 0.02, 1e-3, -1e-3, 0.0])])
def test_pixel_jacobian_matches_finite_differences(any_body, distortion):
    body = any_body
    q, rig, part, local, camera = setup(body, 7, distortion)
    data = body.kinematics(q)
    X = world_points(*placements_arrays(body.part_placements(data=data)), part, local)
    _, C = project_and_differentiate(rig, camera, X)
    A = pixel_jacobian(twist_to_pixel(C, X), part, body.part_jacobians(data))
    fd = np.empty_like(A)
    for k in range(body.nv):
        e = np.zeros(body.nv)
        e[k] = H
        plus = pixels_at(body, rig, body.integrate(q, e), part, local, camera)
        minus = pixels_at(body, rig, body.integrate(q, -e), part, local, camera)
        fd[:, k] = ((plus - minus) / (2 * H)).ravel()
    scale = np.abs(fd).max()
    assert np.abs(A - fd).max() < 1e-6 * scale


def test_twist_to_pixel_is_c_times_w():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(20, 3))
    C = rng.normal(size=(20, 2, 3))
    np.testing.assert_allclose(twist_to_pixel(C, X), C @ w_block(X), atol=1e-12)


def test_normal_equations_equal_dense_products(any_body):
    body = any_body
    q, rig, part, local, camera = setup(body, 11, np.array([-0.1, 0, 0, 0, 0]))
    data = body.kinematics(q)
    X = world_points(*placements_arrays(body.part_placements(data=data)), part, local)
    _, C = project_and_differentiate(rig, camera, X)
    B = twist_to_pixel(C, X)
    J = body.part_jacobians(data)
    rng = np.random.default_rng(1)
    residual = rng.normal(size=(len(X), 2))
    weights = rng.uniform(0.1, 1.0, len(X))
    shuffle = rng.permutation(len(X))  # the points need not be grouped by part
    B, part, residual, weights = B[shuffle], part[shuffle], residual[shuffle], weights[shuffle]
    ne = normal_equations(B, part, J, residual, weights, with_squared=True)
    A = pixel_jacobian(B, part, J)
    Lam = np.repeat(weights, 2)
    H_dense = A.T @ (Lam[:, None] * A)
    H2_dense = A.T @ (Lam[:, None] ** 2 * A)
    g_dense = A.T @ (Lam * residual.ravel())
    np.testing.assert_allclose(ne.H, H_dense, rtol=1e-10, atol=1e-8 * np.abs(H_dense).max())
    np.testing.assert_allclose(ne.H_squared, H2_dense, atol=1e-8 * np.abs(H2_dense).max())
    np.testing.assert_allclose(ne.g, g_dense, rtol=1e-10, atol=1e-8 * np.abs(g_dense).max())
