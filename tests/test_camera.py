"""Projection, distortion and their Jacobians (C^c of eq. 7) against finite differences."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kctrack.camera import Camera
from kctrack.camera.projection_jacobian import (
    distort_normalized,
    dx_distort,
    dx_project_z1,
    pixel_jacobian_wrt_point,
)
from kctrack.exceptions import PointsBehindCamera
from kctrack.simulate.rig import ring_rig

DISTORTIONS = {
    "none": np.zeros(5),
    "k1": np.array([-0.15, 0.0, 0.0, 0.0, 0.0]),
    "full": np.array([-0.2, 0.05, 1e-3, -2e-3, 0.01]),
}


def points_in_view(cam: Camera, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    w, h = cam.size
    pix = np.stack([rng.uniform(0, w - 1, n), rng.uniform(0, h - 1, n)], axis=1)
    origin, d = cam.rays(pix)
    return origin + d * rng.uniform(2.0, 4.0, (n, 1))


@pytest.mark.parametrize("dist", sorted(DISTORTIONS))
def test_pixel_jacobian_wrt_point_matches_finite_differences(dist):
    cam = ring_rig(3, distortion=DISTORTIONS[dist]).cameras[1]
    X = points_in_view(cam, 200, 0)
    C = pixel_jacobian_wrt_point(cam, X)
    h = 1e-6
    fd = np.empty_like(C)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd[:, :, k] = (cam.project(X + e) - cam.project(X - e)) / (2 * h)
    np.testing.assert_allclose(C, fd, rtol=1e-6, atol=1e-4)


def test_projection_blocks_match_finite_differences():
    rng = np.random.default_rng(1)
    Xc = np.column_stack([rng.uniform(-1, 1, (50, 2)), rng.uniform(1, 3, 50)])
    h = 1e-7
    P = dx_project_z1(Xc)
    dist = DISTORTIONS["full"]
    xn = Xc[:, :2] / Xc[:, 2:]
    D = dx_distort(xn, dist)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd = ((Xc + e)[:, :2] / (Xc + e)[:, 2:] - (Xc - e)[:, :2] / (Xc - e)[:, 2:]) / (2 * h)
        np.testing.assert_allclose(P[:, :, k], fd, atol=1e-7)
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        fd = (distort_normalized(xn + e, dist) - distort_normalized(xn - e, dist)) / (2 * h)
        np.testing.assert_allclose(D[:, :, k], fd, atol=1e-7)


@pytest.mark.parametrize("dist", sorted(DISTORTIONS))
def test_projection_equals_opencvs(dist):
    """``Camera.project`` (numpy) gives ``cv2.projectPoints``'s pixels, the reference."""
    cam = ring_rig(1, distortion=DISTORTIONS[dist]).cameras[0]
    X = points_in_view(cam, 300, 2)
    expected, _ = cv2.projectPoints(X, cam.rvec, cam.tvec, cam.matrix, cam.distortion)
    np.testing.assert_allclose(cam.project(X), expected.reshape(-1, 2), rtol=0, atol=1e-9)
    Xc = cam.to_camera(X)
    xd = distort_normalized(Xc[:, :2] / Xc[:, 2:], cam.distortion)
    ours = xd @ cam.matrix[:2, :2].T + cam.matrix[:2, 2]
    np.testing.assert_allclose(ours, cam.project(X), atol=1e-9)


@pytest.mark.parametrize("dist", sorted(DISTORTIONS))
def test_undistort_inverts_distort_to_sub_micropixel(dist):
    cam = ring_rig(1, distortion=DISTORTIONS[dist]).cameras[0]
    w, h = cam.size
    u, v = np.meshgrid(np.linspace(0, w - 1, 41), np.linspace(0, h - 1, 31))
    pixels = np.column_stack([u.ravel(), v.ravel()])
    xn = cam.undistort(pixels)
    back = distort_normalized(xn, cam.distortion) @ cam.matrix[:2, :2].T + cam.matrix[:2, 2]
    assert np.abs(back - pixels).max() < 1e-6


def test_rays_pass_through_the_projected_point():
    cam = ring_rig(2, distortion=DISTORTIONS["k1"]).cameras[1]
    X = points_in_view(cam, 100, 5)
    origin, d = cam.rays(cam.project(X))
    to_point = X - origin
    along = np.einsum("ni,ni->n", to_point, d)
    off_ray = np.linalg.norm(to_point - along[:, None] * d, axis=1)
    assert off_ray.max() < 1e-9 and along.min() > 0


def test_points_behind_camera_are_reported():
    cam = ring_rig(1).cameras[0]
    X = points_in_view(cam, 5, 0)
    behind = 2 * cam.center - X  # mirrored through the optical centre
    assert not cam.in_front(behind).any()
    with pytest.raises(PointsBehindCamera, match="5 of 10"):
        cam.project(np.concatenate([X, behind]))


STRONG = np.array([-0.35, 0.12, 2e-3, -1e-3, -0.02])  # wide angle


@pytest.mark.parametrize("dist", [DISTORTIONS["k1"], DISTORTIONS["full"], STRONG])
def test_newton_undistortion_equals_opencvs(dist):
    import cv2

    from kctrack.camera.undistortion import undistort_normalized

    cam = ring_rig(1, distortion=dist).cameras[0]
    w, h = cam.size
    u, v = np.meshgrid(np.linspace(-0.5, w - 0.5, 57), np.linspace(-0.5, h - 0.5, 43))
    pixels = np.column_stack([u.ravel(), v.ravel()])
    ours, ok = undistort_normalized(pixels, cam.matrix, cam.distortion)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 500, 1e-14)
    theirs = cv2.undistortPoints(
        pixels.reshape(-1, 1, 2), cam.matrix, cam.distortion, None, None, None, criteria
    ).reshape(-1, 2)
    assert ok.all()  # the whole image is on the model's valid branch
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=5e-12)  # 4e-9 px at f = 800 px


def test_pixels_newton_cannot_invert_go_to_opencv():
    import cv2

    from kctrack.camera.undistortion import undistort_normalized

    cam = ring_rig(1, distortion=np.array([-0.6, 0.0, 0.0, 0.0, 0.0])).cameras[0]
    # far outside the image the barrel model folds over: no inverse on the valid branch
    pixels = np.array([[320.0, 240.0], [3000.0, 2400.0], [np.nan, 5.0]])
    _, ok = undistort_normalized(pixels, cam.matrix, cam.distortion)
    assert ok.tolist() == [True, False, False]
    got = cam.undistort(pixels)
    opencv = cv2.undistortPoints(
        pixels[1:2].reshape(-1, 1, 2), cam.matrix, cam.distortion, None, None, None,
        (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 60, 1e-9),
    ).reshape(2)  # fmt: skip
    np.testing.assert_array_equal(got[1], opencv)
    assert np.isnan(got[2]).all()


def test_skew_is_ignored_as_opencv_ignores_it():
    import cv2

    K = np.array([[800.0, 5.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])
    with pytest.warns(UserWarning, match="skew"):
        cam = Camera("c", (640.0, 480.0), K, np.array([-0.1, 0.0, 0.0, 0.0, 0.0]))
    assert cam.matrix[0, 1] == 0.0 and K[0, 1] == 5.0  # the caller's array is untouched
    X = np.array([[0.3, 0.2, 2.0]])
    expected, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, cam.distortion)
    np.testing.assert_allclose(cam.project(X), expected.reshape(1, 2))
    np.testing.assert_allclose(cam.undistort(cam.project(X)), [[0.15, 0.1]], atol=1e-12)
