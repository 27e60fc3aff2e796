"""The compiled hot path equals the readable numpy maths and OpenCV."""

from __future__ import annotations

import numpy as np
import pytest

from kctrack.motion.fused_kernels import PackedRig, part_blocks, residuals_and_blocks
from kctrack.motion.pixel_jacobian import project_and_differentiate, twist_to_pixel
from kctrack.motion.point_velocity import placements_arrays, world_points
from kctrack.simulate.rig import ring_rig

DISTORTIONS = [np.zeros(5), np.array([-0.2, 0.05, 1e-3, -2e-3, 0.01])]


@pytest.mark.parametrize("distortion", DISTORTIONS, ids=["pinhole", "distorted"])
def test_residuals_and_blocks_equal_opencv_and_the_numpy_jacobian(any_body, distortion):
    body = any_body
    rng = np.random.default_rng(3)
    q = body.random_configuration(rng, scale=0.5)
    rig = ring_rig(3, distance=3.0, distortion=distortion)
    part, local = body.sample_surface(8, 5)
    camera = rng.integers(0, len(rig), len(part))
    R, t = placements_arrays(body.part_placements(q))
    X = world_points(R, t, part, local)
    target = rng.uniform(0, 640, (len(part), 2))

    out = residuals_and_blocks(R, t, part, local, camera, PackedRig.from_rig(rig), target)

    assert out.valid.all()
    pixels, C = project_and_differentiate(rig, camera, X)  # OpenCV's projectPoints
    np.testing.assert_allclose(out.residual, target - pixels, atol=1e-9)
    np.testing.assert_allclose(out.norm, np.linalg.norm(target - pixels, axis=1), atol=1e-9)
    np.testing.assert_allclose(out.B, twist_to_pixel(C, X), rtol=1e-12, atol=1e-9)


def test_points_behind_a_camera_are_flagged_with_zero_rows():
    rig = ring_rig(2, distance=3.0)
    cam = rig.cameras[1]
    local = np.array([[0.0, 0.0, 0.0], 2 * cam.center])  # the rig centre; behind camera 1
    R, t = np.eye(3)[None], np.zeros((1, 3))
    out = residuals_and_blocks(
        R, t, np.zeros(2, int), local, np.array([1, 1]), PackedRig.from_rig(rig), np.ones((2, 2))
    )
    assert out.valid.tolist() == [True, False]
    assert not out.residual[1].any() and not out.norm[1] and not out.B[1].any()


def test_part_blocks_equal_dense_sums_in_any_point_order():
    rng = np.random.default_rng(0)
    n, n_parts = 500, 7
    B = rng.normal(size=(n, 2, 6))
    part = rng.integers(0, n_parts, n)
    residual = rng.normal(size=(n, 2))
    w = rng.uniform(0.0, 2.0, n)
    w[::10] = 0.0  # zero weights drop out

    G, b, G2 = part_blocks(B, part, residual, w, n_parts, with_squared=True)

    for k in range(n_parts):
        sel = part == k
        Bk = B[sel].reshape(-1, 6)
        wk = np.repeat(w[sel], 2)
        np.testing.assert_allclose(G[k], Bk.T @ (wk[:, None] * Bk), atol=1e-10)
        np.testing.assert_allclose(G2[k], Bk.T @ (wk[:, None] ** 2 * Bk), atol=1e-10)
        np.testing.assert_allclose(b[k], Bk.T @ (wk * residual[sel].ravel()), atol=1e-10)
    assert not part_blocks(B, part, residual, w, n_parts)[2].any()  # not asked for
