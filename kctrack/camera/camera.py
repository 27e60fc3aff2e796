"""A calibrated pinhole camera with OpenCV lens distortion.

Frames: ``o`` the world, ``c`` the camera (x right, y down, z forward). The
calibration stores ``cMo`` as a Rodrigues vector ``rvec`` and ``tvec``:
``X_c = R X_o + t``. Pixels follow OpenCV (origin at the top-left pixel's
centre, u right, v down) and are *distorted* coordinates.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import cv2
import numpy as np

from kctrack.camera.distortion import distort
from kctrack.camera.undistortion import undistort_normalized
from kctrack.exceptions import PointsBehindCamera

#: Points closer than this to the image plane (metres along z) count as behind.
MIN_DEPTH = 1e-6

#: Iterate OpenCV's undistortion until the reprojection error is below 1e-9 px.
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 60, 1e-9)


def _undistort_iter(pixels: np.ndarray, K: np.ndarray, dist: np.ndarray) -> np.ndarray:
    if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4.x
        return cv2.undistortPointsIter(pixels, K, dist, None, None, _UNDISTORT_CRITERIA)
    return cv2.undistortPoints(pixels, K, dist, None, None, None, _UNDISTORT_CRITERIA)


@dataclass
class Camera:
    """One camera of a rig.

    Attributes:
        name: identity, as used in observation tables.
        size: (width, height) in [px].
        matrix: intrinsic matrix K (3, 3) in [px]; no skew (OpenCV's model has none,
            so a nonzero K[0, 1] is set to 0 with a warning).
        distortion: OpenCV coefficients (k1, k2, p1, p2, k3), shape (5,).
        rvec: Rodrigues vector of the world -> camera rotation R.
        tvec: world -> camera translation t in [m].
    """

    name: str
    size: tuple[float, float]
    matrix: np.ndarray
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(5))
    rvec: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tvec: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        self.matrix = np.array(self.matrix, dtype=float).reshape(3, 3)
        if self.matrix[0, 1] != 0.0:
            # OpenCV's camera model has no skew: projectPoints and undistortPoints ignore
            # K[0, 1], so data made with OpenCV from this calibration ignore it too
            warnings.warn(
                f"camera {self.name!r}: skew K[0, 1] = {self.matrix[0, 1]:g} ignored, "
                "as OpenCV's camera model does",
                stacklevel=2,
            )
            self.matrix[0, 1] = 0.0
        dist = np.zeros(5)
        given = np.asarray(self.distortion, dtype=float).ravel()
        dist[: given.size] = given
        self.distortion = dist
        self.rvec = np.asarray(self.rvec, dtype=float).reshape(3)
        self.tvec = np.asarray(self.tvec, dtype=float).reshape(3)
        self.R = cv2.Rodrigues(self.rvec)[0]

    @classmethod
    def look_at(
        cls,
        name: str,
        eye: np.ndarray,
        target: np.ndarray,
        size: tuple[float, float] = (640.0, 480.0),
        focal: float = 800.0,
        distortion: np.ndarray | None = None,
        up: np.ndarray | None = None,
    ) -> Camera:
        """A camera at ``eye`` looking at ``target`` with world ``up`` (default +z) up."""
        eye, target = np.asarray(eye, float), np.asarray(target, float)
        up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float)
        z = target - eye
        z /= np.linalg.norm(z)
        x = np.cross(z, up)
        if np.linalg.norm(x) < 1e-9:
            x = np.cross(z, [1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        R = np.stack([x, y, z])  # rows: camera axes in the world
        K = np.array([[focal, 0, (size[0] - 1) / 2], [0, focal, (size[1] - 1) / 2], [0, 0, 1]])
        rvec = cv2.Rodrigues(R)[0].ravel()
        return cls(name, size, K, np.zeros(5) if distortion is None else distortion, rvec, -R @ eye)

    def moved(self, epsilon: np.ndarray) -> Camera:
        r"""The camera moved by ``epsilon`` (6,) = (rotation [rad], translation [m]) in its frame.

        :math:`X_c' = \exp([\epsilon_\theta]_\times) X_c + \epsilon_t`, i.e.
        :math:`R' = \exp([\epsilon_\theta]_\times) R` and
        :math:`t' = \exp([\epsilon_\theta]_\times) t + \epsilon_t`; the
        intrinsics and distortion are kept.
        """
        turn = cv2.Rodrigues(np.asarray(epsilon[:3], float).reshape(3, 1))[0]
        R = turn @ self.R
        t = turn @ self.tvec + np.asarray(epsilon[3:], float)
        return Camera(self.name, self.size, self.matrix.copy(), self.distortion.copy(),
                      cv2.Rodrigues(R)[0].ravel(), t)  # fmt: skip

    def with_focal_scale(self, scale: float) -> Camera:
        """The camera with both focal lengths times ``scale``, all else kept."""
        K = self.matrix.copy()
        K[0, 0] *= scale
        K[1, 1] *= scale
        return Camera(self.name, self.size, K, self.distortion.copy(), self.rvec.copy(),
                      self.tvec.copy())  # fmt: skip

    # ------------------------------------------------------------- geometry
    @property
    def center(self) -> np.ndarray:
        """Optical centre in the world frame [m]."""
        return -self.R.T @ self.tvec

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> camera-frame points (..., 3)."""
        return points @ self.R.T + self.tvec

    def in_front(self, points: np.ndarray) -> np.ndarray:
        """Mask (...,) of world points strictly in front of the image plane."""
        return self.to_camera(points)[..., 2] > MIN_DEPTH

    def in_image(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Mask of pixels (N, 2) inside the image (OpenCV convention)."""
        w, h = self.size
        u, v = pixels[..., 0], pixels[..., 1]
        return (
            (u >= -0.5 + margin)
            & (u <= w - 0.5 - margin)
            & (v >= -0.5 + margin)
            & (v <= h - 0.5 - margin)
        )

    def project(self, points: np.ndarray) -> np.ndarray:
        """Distorted pixels (N, 2) of world points (N, 3): ``cv2.projectPoints``'s model.

        The model of :mod:`kctrack.camera.distortion`, in numpy: the same
        pixels as OpenCV's ``projectPoints`` to 1e-9 px (``tests/test_camera.py``)
        at a tenth of its time for the thousands of mesh vertices a frame's
        boxes, part labels and overlays project. Raises
        :class:`PointsBehindCamera` if any point is at or behind the image
        plane (OpenCV would silently project it).
        """
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if points.shape[0] == 0:
            return np.zeros((0, 2))
        local = self.to_camera(points)
        behind = local[:, 2] <= MIN_DEPTH
        if behind.any():
            raise PointsBehindCamera(
                f"camera {self.name!r}: {np.count_nonzero(behind)} of {len(points)} points "
                "are at or behind the image plane"
            )
        x, y = local[:, 0] / local[:, 2], local[:, 1] / local[:, 2]
        if np.any(self.distortion):
            x, y, _, _, _ = distort.py_func(x, y, *self.distortion)
        K = self.matrix
        return np.column_stack([K[0, 0] * x + K[0, 2], K[1, 1] * y + K[1, 2]])

    def undistort(self, pixels: np.ndarray) -> np.ndarray:
        """Normalised undistorted image coordinates (N, 2) of distorted pixels (N, 2).

        To a 1e-9 px reprojection error: Newton's method on OpenCV's model
        (:mod:`kctrack.camera.undistortion`), and OpenCV's own iterative
        undistortion for any pixel where Newton does not converge.
        """
        pixels = np.ascontiguousarray(pixels, dtype=float).reshape(-1, 1, 2)
        if pixels.shape[0] == 0:
            return np.zeros((0, 2))
        if not np.any(self.distortion):  # closed form, 10 us faster per call than Newton's
            K = self.matrix
            xy = pixels.reshape(-1, 2)
            y = (xy[:, 1] - K[1, 2]) / K[1, 1]
            x = (xy[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
            return np.stack([x, y], axis=1)
        xy, ok = undistort_normalized(pixels, self.matrix, self.distortion)
        if not ok.all():
            xy[~ok] = _undistort_iter(pixels[~ok], self.matrix, self.distortion).reshape(-1, 2)
        return xy

    def directions(self, normalized: np.ndarray) -> np.ndarray:
        """Unit world directions (N, 3) of undistorted normalised image points (N, 2)."""
        d_o = normalized @ self.R[:2] + self.R[2]  # R^T (x, y, 1), row-wise
        return d_o / np.sqrt(np.einsum("ij,ij->i", d_o, d_o))[:, None]

    def rays(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rays through distorted pixels: origin (3,) and unit directions (N, 3)."""
        return self.center, self.directions(self.undistort(pixels))
