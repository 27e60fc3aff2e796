r"""Cameras refined from the tracked person: robust bundle adjustment with the body.

The unknowns are every camera's motion :math:`\epsilon_c` (rotation and
translation in its own frame, :meth:`Camera.moved`) and the body's pose
:math:`q_i` in each of a set of images spread over the trial. One robust
objective is minimised over both,

.. math::

    \sum_{i, c, k} w_{ick}\, \rho_c\big(\| \pi_c(X_k(q_i)) - u_{ick} \|\big)
    + \sum_c \| \log(R_c R_c^{0\,T}) \|^2 / \sigma_\theta^2
    + \| C_c - C_c^0 \|^2 / \sigma_C^2
    + \text{rest prior}(q_i),

with :math:`\rho_c` the Cauchy loss at the camera's own robust scale
(:mod:`kctrack.solver.robust`), :math:`w` the detector's confidences and
:math:`(R_c^0, C_c^0)` the given rotation and optical centre: the given
calibration is a prior. It is minimised by blocks (resection-intersection):
the poses with the cameras held (the start fit's keypoint loop, joint limits
included), then each camera with the poses held (Gauss-Newton, 6 unknowns,
Jacobian :func:`kctrack.camera.projection_jacobian.pixel_jacobian_wrt_camera`),
until no camera moves by more than 0.001 deg and 0.1 mm in a round, the
common motion of all cameras (below) taken out.

**The gauge.** The keypoints see the cameras only relative to the body: a
rigid motion of every camera together with the body changes no residual.
The body's segment lengths fix the scale; the rest is fixed after the last
round by moving the refined rig rigidly onto the given one (a robust Kabsch
on each camera's optical centre and the tips of its unit axes, :func:`align_to_given`),
so that the world frame is the given calibration's, no change common to all
cameras is made, and the cameras that did not move define the world.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from kctrack.body.body import Body
from kctrack.camera.camera import Camera
from kctrack.camera.projection_jacobian import (
    pixel_jacobian_wrt_camera,
    pixel_jacobian_wrt_focal_scale,
)
from kctrack.camera.rig import Rig
from kctrack.exceptions import KctrackError
from kctrack.fitting.start_pose import fit_keypoints, keypoint_term
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.selection import MIN_KEYPOINTS, best_person, sides_as_predicted
from kctrack.solver.robust import DEFAULT_K, median_and_scale, robust_weights

#: prior standard deviations of the given calibration: rotation [rad], optical centre [m]
PRIOR_ROTATION = np.radians(2.0)
PRIOR_CENTER = 0.05
#: prior standard deviation of the focal lengths' log scale (with ``focal``)
PRIOR_FOCAL = 0.05
#: a camera needs this many images with the person, and this many keypoints in them
MIN_IMAGES = 5
MIN_OBSERVATIONS = 40
#: rounds stop when no camera moves more than this in one [deg], [mm] (common motion removed)
TOLERANCE = (0.001, 0.1)


class CameraRefinementError(KctrackError):
    """The keypoints cannot determine a camera (it sees the person too little)."""


@dataclass(frozen=True)
class CameraRefinement:
    """Refined ``rig``; per camera the change and the median keypoint residual [px]."""

    rig: Rig
    rotation_deg: np.ndarray
    translation_mm: np.ndarray
    focal_percent: np.ndarray
    before_px: np.ndarray
    after_px: np.ndarray
    rounds: int
    poses: list[np.ndarray]


def camera_change(given: Camera, refined: Camera) -> tuple[float, float]:
    """The rotation [deg] from ``given``'s orientation to ``refined``'s; the centre's move [mm]."""
    angle = float(np.degrees(np.linalg.norm(cv2.Rodrigues(refined.R @ given.R.T)[0])))
    return angle, float(np.linalg.norm(refined.center - given.center) * 1000)


def chosen_views(
    kp: BodyKeypoints, rig: Rig, q: np.ndarray, body: Body, mapped: list[np.ndarray]
) -> list[np.ndarray | None]:
    """Per camera the person nearest the body's projection at ``q``, sides as predicted."""
    world = kp.world_points(body, q)
    views: list[np.ndarray | None] = []
    for camera, people in zip(rig, mapped, strict=True):
        if not people.shape[0] or not camera.in_front(world).all():
            views.append(None)
            continue
        predicted = camera.project(world)
        people, _ = sides_as_predicted(people, predicted, kp.map.mirror_pairs)
        k, _ = best_person(people, predicted)
        views.append(None if k < 0 else people[k])
    return views


def camera_rows(
    views: list[list[np.ndarray | None]], c: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Camera ``c``'s detected keypoints over the images: image, keypoint, uv, confidence."""
    image, index, uv, conf = [], [], [], []
    for i, per_camera in enumerate(views):
        view = per_camera[c]
        if view is None:
            continue
        rows = np.flatnonzero(view[:, 2] > 0)
        image.append(np.full(len(rows), i))
        index.append(rows)
        uv.append(view[rows, :2])
        conf.append(view[rows, 2])
    if not image:
        return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2)), np.zeros(0)
    return np.concatenate(image), np.concatenate(index), np.concatenate(uv), np.concatenate(conf)


def _residuals(camera: Camera, points: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Pixel residuals (N, 2) of world ``points`` against ``uv``; NaN behind the camera."""
    out = np.full(uv.shape, np.nan)
    front = camera.in_front(points)
    if front.any():
        out[front] = camera.project(points[front]) - uv[front]
    return out


def _camera_step(
    camera: Camera,
    given: Camera,
    points: np.ndarray,
    uv: np.ndarray,
    conf: np.ndarray,
    focal: bool = False,
) -> Camera:
    """``camera`` after one robust Gauss-Newton step (module doc); ``focal``: its focal too."""
    r = _residuals(camera, points, uv)
    ok = np.isfinite(r).all(axis=1)
    norms = np.linalg.norm(r[ok], axis=1)
    _, sigma = median_and_scale(norms, 0.05)
    w = conf[ok] * robust_weights(norms, DEFAULT_K["cauchy"] * sigma, "cauchy") / sigma**2
    J = pixel_jacobian_wrt_camera(camera, points[ok])  # (N, 2, 6)
    if focal:  # a 7th unknown: the log of the focal lengths' scale
        J = np.concatenate([J, pixel_jacobian_wrt_focal_scale(camera, points[ok])[:, :, None]], 2)
    H = np.einsum("n,nai,naj->ij", w, J, J)
    g = np.einsum("n,nai,na->i", w, J, r[ok])
    # the prior on the change from the given camera: rotation and optical centre
    # (to first order dlog(R R0^T)/d eps_theta = I and dC/d eps_t = -R^T)
    rot = cv2.Rodrigues(camera.R @ given.R.T)[0].ravel()
    dC = camera.center - given.center
    Jc = -camera.R.T
    H[:3, :3] += np.eye(3) / PRIOR_ROTATION**2
    g[:3] += rot / PRIOR_ROTATION**2
    H[3:6, 3:6] += Jc.T @ Jc / PRIOR_CENTER**2
    g[3:6] += Jc.T @ dC / PRIOR_CENTER**2
    if focal:
        phi = np.log(camera.matrix[0, 0] / given.matrix[0, 0])
        H[6, 6] += 1.0 / PRIOR_FOCAL**2
        g[6] += phi / PRIOR_FOCAL**2
    step = -np.linalg.solve(H, g)
    moved = camera.moved(step[:6])
    return moved.with_focal_scale(float(np.exp(step[6]))) if focal else moved


def align_to_given(rig: list[Camera], given: Rig) -> tuple[list[Camera], pin.SE3]:
    """``rig`` moved rigidly onto ``given`` (the gauge, module doc), and that world motion.

    Each camera's marks (its optical centre and the tips of its unit axes) are
    weighed by a Cauchy weight of how far they stay from the given ones, so
    that the cameras that did not move define the world and one camera that
    did shows its whole change (reweighted 10 times; the scale is the median
    misfit of the better half of the cameras, at least 1 mm, so that two
    moved cameras of four do not set it).
    """

    def marks(cameras: list[Camera]) -> np.ndarray:
        return np.stack([c.center + np.r_[np.zeros((1, 3)), c.R] for c in cameras])

    moved, target = marks(rig), marks(list(given))  # (C, 4, 3)
    weights = np.ones(len(rig))
    for _ in range(10):
        w = np.repeat(weights, 4)
        a, b = moved.reshape(-1, 3), target.reshape(-1, 3)
        mc, tc = np.average(a, axis=0, weights=w), np.average(b, axis=0, weights=w)
        turn, _ = Rotation.align_vectors(b - tc, a - mc, weights=w)
        Rg = turn.as_matrix()
        tg = tc - Rg @ mc  # world motion X -> Rg X + tg
        misfit = np.linalg.norm(moved @ Rg.T + tg - target, axis=2).mean(axis=1)
        scale = max(float(np.median(np.sort(misfit)[: max(2, (len(misfit) + 1) // 2)])), 1e-3)
        weights = 1.0 / (1.0 + (misfit / scale) ** 2)
    out = []
    for c in rig:
        R = c.R @ Rg.T
        center = Rg @ c.center + tg
        rvec = cv2.Rodrigues(R)[0].ravel()
        out.append(Camera(c.name, c.size, c.matrix, c.distortion, rvec, -R @ center))
    return out, pin.SE3(Rg, tg)


def _median_residuals(
    body: Body, kp: BodyKeypoints, rig: Rig, qs: list[np.ndarray], views: list[list]
) -> np.ndarray:
    """Per camera the median keypoint residual [px] over the images."""
    points = [kp.world_points(body, q) for q in qs]
    out = np.full(len(rig), np.nan)
    for c, camera in enumerate(rig):
        image, index, uv, _ = camera_rows(views, c)
        if len(image):
            world = np.array([points[i][k] for i, k in zip(image, index, strict=True)])
            r = _residuals(camera, world, uv)
            out[c] = float(np.nanmedian(np.linalg.norm(r, axis=1)))
    return out


def check_coverage(rig: Rig, views: list[list[np.ndarray | None]]) -> None:
    """Refuse (:class:`CameraRefinementError`) a camera the images cannot determine."""
    for c, camera in enumerate(rig):
        seen = [v[c] for v in views if v[c] is not None and (v[c][:, 2] > 0).sum() >= MIN_KEYPOINTS]
        count = int(sum((v[:, 2] > 0).sum() for v in seen))
        if len(seen) < MIN_IMAGES or count < MIN_OBSERVATIONS:
            raise CameraRefinementError(
                f"cannot refine camera {camera.name}: it sees the person in {len(seen)} of the "
                f"{len(views)} images used ({count} keypoints); refining needs {MIN_IMAGES} "
                f"images and {MIN_OBSERVATIONS} keypoints"
            )


def refine_cameras(
    body: Body,
    rig: Rig,
    kp: BodyKeypoints,
    detections: list[list[np.ndarray]],
    starts: list[np.ndarray],
    rounds: int = 40,
    focal: bool = False,
) -> CameraRefinement:
    """Refine ``rig``'s cameras and the poses ``starts`` of the images ``detections`` (module doc).

    ``detections`` per image, per camera, the mapped people ``(P, K, 3)``;
    ``focal``: each camera's focal lengths too (one scale for fx and fy, a
    5 % prior; the principal point and distortion kept).
    """
    given = rig
    cameras = list(rig)
    qs = [q.copy() for q in starts]
    views = [chosen_views(kp, rig, q, body, m) for q, m in zip(qs, detections, strict=True)]
    check_coverage(rig, views)
    before = _median_residuals(body, kp, rig, qs, views)
    done, previous = 0, cameras
    while done < rounds:
        done += 1
        current = Rig(cameras)
        for i, m in enumerate(detections):  # the poses, cameras held
            views[i] = chosen_views(kp, current, qs[i], body, m)
            qs[i] = fit_keypoints(body, keypoint_term(kp, current, views[i]), qs[i], rounds=2)[0]
        world = [kp.world_points(body, q) for q in qs]
        for c in range(len(cameras)):  # each camera, poses held
            image, index, uv, conf = camera_rows(views, c)
            points = np.array([world[i][k] for i, k in zip(image, index, strict=True)])
            for _ in range(3):
                cameras[c] = _camera_step(cameras[c], given.cameras[c], points, uv, conf, focal)
        # converged when the cameras, the common motion the keypoints cannot see removed, stay
        aligned = align_to_given(cameras, given)[0]
        moves = [camera_change(a, b) for a, b in zip(aligned, previous, strict=True)]
        previous = aligned
        if max(m[0] for m in moves) < TOLERANCE[0] and max(m[1] for m in moves) < TOLERANCE[1]:
            break
    after = _median_residuals(body, kp, Rig(cameras), qs, views)
    if body.fixed_base:  # the base, known in the world, fixes the gauge
        refined = Rig(cameras)
    else:
        aligned, motion = align_to_given(cameras, given)
        refined = Rig(aligned)
        for q in qs:  # the body moves with the cameras: no residual changes
            q[:7] = pin.SE3ToXYZQUAT(motion * pin.XYZQUATToSE3(q[:7]))
    change = np.array([camera_change(g, r) for g, r in zip(given, refined, strict=True)])
    pairs = zip(given, refined, strict=True)
    focal_change = [100 * (r.matrix[0, 0] / g.matrix[0, 0] - 1) for g, r in pairs]
    return CameraRefinement(
        refined,
        change[:, 0],
        change[:, 1],
        np.array(focal_change),
        before,
        after,
        done,
        qs,
    )
