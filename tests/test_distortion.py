"""The one distortion model (kctrack.camera.distortion): OpenCV's, compiled and as numpy."""

from __future__ import annotations

import cv2
import numpy as np

from kctrack.camera.distortion import distort

DIST = np.array([-0.28, 0.09, 1e-3, -5e-4, -0.01])


def test_compiled_and_numpy_forms_agree_with_opencv():
    rng = np.random.default_rng(0)
    xn = rng.uniform(-0.6, 0.6, (200, 2))
    K = np.array([[800.0, 0.0, 320.0], [0.0, 810.0, 240.0], [0.0, 0.0, 1.0]])
    points = np.c_[xn, np.ones(len(xn))]
    pixels, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), K, DIST)
    xd, yd, _, _, _ = distort.py_func(xn[:, 0], xn[:, 1], *DIST)
    ours = np.c_[800.0 * xd + 320.0, 810.0 * yd + 240.0]
    np.testing.assert_allclose(ours, pixels.reshape(-1, 2), atol=1e-9)
    for (x, y), expected in zip(xn[:20], np.c_[xd, yd][:20], strict=True):
        np.testing.assert_allclose(distort(x, y, *DIST)[:2], expected, rtol=0, atol=1e-15)


def test_jacobian_against_central_differences():
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-0.6, 0.6, (2, 50))
    _, _, a, b, d = distort.py_func(x, y, *DIST)
    h = 1e-6
    dx = (np.array(distort.py_func(x + h, y, *DIST)[:2]) - distort.py_func(x - h, y, *DIST)[:2]) / (
        2 * h
    )
    dy = (np.array(distort.py_func(x, y + h, *DIST)[:2]) - distort.py_func(x, y - h, *DIST)[:2]) / (
        2 * h
    )
    np.testing.assert_allclose(np.c_[a, b], dx.T, atol=1e-8)  # d(x_d, y_d)/dx
    np.testing.assert_allclose(np.c_[b, d], dy.T, atol=1e-8)  # d(x_d, y_d)/dy
