r"""The subject's segment lengths and keypoint placement from keypoints (``kctrack scale``).

The segment groups and what each factor moves: :mod:`kctrack.fitting.segments`.

The factors are fitted to several images of a trial (a static one is
typical): each image's pose starts from :mod:`kctrack.fitting.start_pose`,
then the log-factors and every image's pose are refined together by the
Levenberg-Marquardt step of :mod:`kctrack.solver.levenberg_marquardt` on the
robust (Cauchy) reprojection residuals, with analytic Jacobians (the poses'
on the manifold, the factors' through the chain, :meth:`BodyScaling.point_jacobian`), under a
weak prior :math:`\log s_g \sim N(\overline{\log s}, 0.15^2)`
that keeps segments no keypoint delimits (a lumbar split) with the rest.
Each image's pose carries the start fit's rest-pose prior
(:mod:`kctrack.solver.terms.rest_pose`, scaled by the keypoints'
noise against its floor so that it vanishes on exact data): without it a
longer spine bent in a zig-zag fits hips and shoulders as well as the true
one held straight.

Each factor comes with its standard deviation: the covariance of the
log-factors is their block of the inverse of the last Gauss-Newton matrix
(every image's pose marginalised, the priors included), times the factor.
A segment that keypoints delimit (a thigh, a forearm) is known to about a
percent (0.5-1.1 % on ``benchmarks/run_accuracy.py``'s renders, 0.7-1.7 % on
Pose2Sim's static trial); one that they do not (the lumbar / thorax split, a
clavicle) keeps much of the prior's spread (4-11 %), which tells what a
fitted size can be trusted for.

With ``landmarks`` the keypoints' offsets from their landmarks are fitted
too (:mod:`kctrack.fitting.landmarks`), in stages: the factors alone, then
the offsets with the factors held (an offset along a segment is the
segment's length: fitted together from the start, the two trade one for the
other and the lengths take the offsets' errors), then both together from
there. The factors' standard deviations are the first stage's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.fitting.landmarks import (
    LANDMARK_STD,
    mirror_difference,
    offset_jacobian,
    offset_precision,
    offset_spread,
    with_offsets,
)
from kctrack.fitting.segments import BodyScaling, ScaleError
from kctrack.fitting.start_pose import fit_start_pose, view_rows
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.selection import projected_keypoints
from kctrack.keypoints.visibility import KeypointVisibility
from kctrack.motion.fused_kernels import PackedRig, residuals_and_blocks
from kctrack.motion.point_velocity import placements_arrays
from kctrack.solver.blas import one_blas_thread
from kctrack.solver.levenberg_marquardt import Damping, damped_step
from kctrack.solver.manifold_gaussian import ManifoldGaussian
from kctrack.solver.robust import robust_cost, robust_weights, scale_from_median
from kctrack.solver.terms.keypoints import MIN_SCALE
from kctrack.solver.terms.rest_pose import rest_prior, rest_weight

#: a fitted factor outside this range is refused
PLAUSIBLE = (0.6, 1.6)
#: spread of the log-factors around their mean (the prior)
PRIOR_STD = 0.15
STAGES = [(True, False), (False, True), (True, True)]


@dataclass
class ScaleFit:
    """Fitted factors per group and their standard deviations, the images used."""

    scaling: BodyScaling
    factors: np.ndarray
    frames: list[int]
    residual_median: float
    #: each factor's standard deviation (module docstring; NaN without an iteration)
    factor_std: np.ndarray
    #: each keypoint's offset from its scaled landmark (K, 3) [m, joint frame]
    #: (:mod:`kctrack.fitting.landmarks`); zeros when not fitted
    offsets: np.ndarray
    #: the keypoints on the fitted subject: scaled landmarks plus offsets
    keypoints: BodyKeypoints
    #: the offsets' spread the images gave (:func:`~kctrack.fitting.landmarks.offset_spread`)
    spread: float = 0.0
    #: the fitted subject: a new body with the fitted placements (the one fitted is unchanged)
    body: Body | None = None

    def segments(self) -> list[tuple[str, str, float, float, float, float]]:
        """``(group, link, original [m], fitted [m], factor, factor_std)`` per segment group.

        A group's length is the mean over its joints' offsets.
        """
        sc, out = self.scaling, []
        for g, (name, link) in enumerate(zip(sc.names, sc.links, strict=True)):
            L = float(np.mean(np.linalg.norm(sc.t0[sc.group == g], axis=1)))
            factor = float(self.factors[g])
            out.append((name, link, L, L * factor, factor, float(self.factor_std[g])))
        return out


@dataclass
class _Image:
    """One image's chosen detections: keypoint ``rows``, ``camera``, ``target`` pixels, weights."""

    rows: np.ndarray
    camera: np.ndarray
    target: np.ndarray
    weight: np.ndarray

    @classmethod
    def of(cls, views: list[np.ndarray | None]) -> _Image:
        camera, rows, target, weight = view_rows(views)
        return cls(rows, camera, target, weight)


def _scaled(
    body: Body, scaling: BodyScaling, kp: BodyKeypoints, log_s: np.ndarray
) -> BodyKeypoints:
    """Set ``body``'s placements to factors ``exp(log_s)``; the keypoints scaled with them.

    ``body`` is the fit's own working copy.
    """
    s = np.exp(log_s)
    scaling.place(body, s)
    return scaling.keypoints(kp, s)


def _residuals(
    body: Body,
    scaling: BodyScaling,
    kp: BodyKeypoints,
    rig: PackedRig,
    log_s: np.ndarray,
    poses: list[np.ndarray],
    images: list[_Image],
    delta: np.ndarray,
    kps: BodyKeypoints | None = None,
) -> np.ndarray:
    """All images' keypoint residuals ``(M, 2)`` [px] at factors ``exp(log_s)`` (0 if behind).

    ``delta`` (K, 3): the keypoints' offsets from their scaled landmarks.
    ``kps``: the keypoints already scaled to ``exp(log_s)`` and offset, the
    body's placements already set (:func:`_scaled`), to skip both.
    """
    if kps is None:
        kps = with_offsets(_scaled(body, scaling, kp, log_s), delta)
    out = []
    for q, im in zip(poses, images, strict=True):
        pred = projected_keypoints(kps.world_points(body, q), rig)[im.camera, im.rows]
        out.append(np.nan_to_num(im.target - pred, nan=0.0))
    return np.concatenate(out)


def _image_jacobians(
    body: Body,
    scaling: BodyScaling,
    kp: BodyKeypoints,
    kps: BodyKeypoints,
    rig: PackedRig,
    q: np.ndarray,
    im: _Image,
    s: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    r"""``(2M, nv)`` and ``(2M, G)``: an image's residuals per step of its pose and log-factor.

    The residual is :math:`x - \pi(X)`, so its Jacobians are :math:`-B\, J`
    with :math:`B = C^c W(X)` (eqs. 7-8, :func:`residuals_and_blocks`) and
    :math:`J` the WORLD Jacobian of the keypoint's joint, the tracker's
    chain, and :math:`-C^c\, \partial X / \partial \log s`
    (:meth:`BodyScaling.point_jacobian`; :math:`C^c` is the first three
    columns of :math:`B`). ``kp``: the keypoints before scaling, ``kps`` at
    the factors ``s`` with their offsets, ``body`` placed at ``s``; zero
    where the keypoint is behind its camera.
    """
    joints = np.unique(kps.joint)
    data = body.kinematics(q)
    R, t = placements_arrays(body.joint_placements(joints, data))
    J = body.joint_jacobians(joints, data)
    rows = np.searchsorted(joints, kps.joint[im.rows])
    points = residuals_and_blocks(R, t, rows, kps.local[im.rows], im.camera, rig, im.target)
    pose = -np.einsum("nij,njv->niv", points.B, J[rows])
    dX = scaling.point_jacobian(body, data, kp.joint[im.rows], kp.local[im.rows], s)
    factors = -np.einsum("nij,njg->nig", points.B[:, :, :3], dX)
    pose[~points.valid], factors[~points.valid] = 0.0, 0.0
    return pose.reshape(-1, body.nv), factors.reshape(-1, len(s))


def _cost(
    norms: np.ndarray,
    conf: np.ndarray,
    sigma: float,
    log_s: np.ndarray,
    C: np.ndarray,
    delta: np.ndarray,
    precision: np.ndarray,
) -> float:
    """The robust objective the factors minimise: Cauchy reprojection plus the priors.

    ``precision``: the offsets' prior information (:func:`offset_precision`).
    """
    d, x = C @ log_s, delta.ravel()
    return (
        robust_cost(norms, 4.0 * sigma, "cauchy", conf) / sigma**2
        + float(0.5 * d @ d / PRIOR_STD**2)
        + float(0.5 * x @ precision @ x)
    )


def _normal_matrix(
    J: np.ndarray, w: np.ndarray, shared: int, nv: int, image_rows: list[slice]
) -> np.ndarray:
    r""":math:`J^T \operatorname{diag}(w) J`, by blocks: image i's pose moves its rows only.

    The first ``shared`` columns (factors, offsets) are dense; then each
    image's ``nv`` pose columns, non-zero in ``image_rows[i]`` alone.
    """
    wJ = w[:, None] * J
    A = np.zeros((J.shape[1], J.shape[1]))
    A[:shared, :shared] = J[:, :shared].T @ wJ[:, :shared]
    for i, rows in enumerate(image_rows):
        cols = slice(shared + i * nv, shared + (i + 1) * nv)
        cross = J[rows, :shared].T @ wJ[rows, cols]
        A[:shared, cols], A[cols, :shared] = cross, cross.T
        A[cols, cols] = J[rows, cols].T @ wJ[rows, cols]
    return A


def _trial(
    body: Body,
    scaling: BodyScaling,
    kp: BodyKeypoints,
    packed: PackedRig,
    images: list[_Image],
    free: np.ndarray,
    state: tuple[np.ndarray, np.ndarray, list[np.ndarray]],
    cost_of: Callable[[tuple, np.ndarray], float],
    free_step: np.ndarray,
) -> tuple[tuple[np.ndarray, np.ndarray, list[np.ndarray]], float]:
    """The factors, offsets and poses one step from ``state``, each retracted; their cost."""
    log_s, delta, poses = state
    n, K, nv = len(log_s), len(delta), body.nv
    step = np.zeros(len(free))
    step[free] = free_step
    trial_s = np.clip(log_s + step[:n], np.log(0.5), np.log(2.0))
    trial_d = delta + step[n : n + 3 * K].reshape(K, 3)
    at = n + 3 * K
    trial_poses = [
        body.clip(body.integrate(q, step[at + i * nv : at + (i + 1) * nv]))
        for i, q in enumerate(poses)
    ]
    args = (body, scaling, kp, packed, trial_s, trial_poses, images, trial_d)
    new = (trial_s, trial_d, trial_poses)
    return new, cost_of(new, np.linalg.norm(_residuals(*args), axis=1))


def _trial_cost(
    conf: np.ndarray,
    sigma: float,
    C: np.ndarray,
    precision: np.ndarray,
    rest: ManifoldGaussian,
    k_rest: float,
    state: tuple[np.ndarray, np.ndarray, list[np.ndarray]],
    norms: np.ndarray,
) -> float:
    """The robust cost of ``state``, whose residual norms are ``norms``, with the rest prior's."""
    log_s, delta, poses = state
    rest_cost = k_rest * sum(rest.cost(q) for q in poses)
    return _cost(norms, conf, sigma, log_s, C, delta, precision) + rest_cost


@one_blas_thread
def fit_scale(
    body: Body,
    rig: Rig,
    kp: BodyKeypoints,
    detections: dict[int, list[np.ndarray]],
    iterations: int = 15,
    landmarks: bool = True,
) -> ScaleFit:
    """Fit the segment factors of ``body`` to images ``detections`` (frame -> per camera people).

    With ``landmarks``, each keypoint's offset from its landmark too
    (:mod:`kctrack.fitting.landmarks`). ``body`` is left as it was; the
    fitted subject is ``ScaleFit.body``, a new body.
    """
    body = body.copy()  # the fit's own model, placed at every trial factor
    scaling = BodyScaling.of(body)
    frames = sorted(detections)
    if not frames:
        raise ScaleError("no image with keypoints in two cameras to fit the size to")
    packed = PackedRig.from_rig(rig)
    fits = [fit_start_pose(body, rig, kp, detections[f]) for f in frames]
    poses = [f.q for f in fits]
    images = [_Image.of(f.views) for f in fits]
    visibility = KeypointVisibility(body, rig, kp)  # what the body hides at the start poses
    for im, q in zip(images, poses, strict=True):
        im.weight = im.weight * visibility.detection_weights(*visibility.at(q), im.camera, im.rows)
    n, nv, K = len(scaling.names), body.nv, len(kp)
    m = 3 * K  # offset columns, after the factors'
    log_s, delta = np.zeros(n), np.zeros((K, 3))
    C = np.eye(n) - 1.0 / n  # log s minus its mean, for the prior
    conf = np.concatenate([im.weight for im in images])
    rest = rest_prior(body).gaussian
    information: np.ndarray | None = None  # the factors' last Gauss-Newton matrix
    spread = LANDMARK_STD
    D = mirror_difference(body, kp)
    # the stages of the module docstring
    for fit_s, fit_d in STAGES if landmarks else [(True, False)]:
        damping = Damping()
        n_s = n if fit_s else 0  # where the offsets' block starts among the free columns
        free = np.r_[np.full(n, fit_s), np.full(m, fit_d), np.ones(nv * len(poses), bool)]
        for _ in range(iterations):
            r2 = _residuals(body, scaling, kp, packed, log_s, poses, images, delta)
            norms = np.linalg.norm(r2, axis=1)
            raw = scale_from_median(float(np.median(norms)), 0.0)
            sigma = max(raw, MIN_SCALE)
            k_rest = rest_weight(raw)
            w = np.repeat(conf * robust_weights(norms, 4.0 * sigma, "cauchy"), 2) / sigma**2
            r = r2.ravel()
            # the Jacobian, analytic: the factors', the offsets' and each image's pose's
            J = np.zeros((len(r), n + m + nv * len(poses)))
            start = 0
            kps = with_offsets(_scaled(body, scaling, kp, log_s), delta)  # shared by the poses
            image_rows = []
            for i, (q, im) in enumerate(zip(poses, images, strict=True)):
                rows = slice(2 * start, 2 * (start + len(im.rows)))
                image_rows.append(rows)
                if fit_d:  # the residual is target - pixel
                    dx = np.nan_to_num(-offset_jacobian(body, kps, packed, q)[im.camera, im.rows])
                    u = 2 * start + 2 * np.arange(len(im.rows))
                    for a in range(3):
                        J[u, n + 3 * im.rows + a] = dx[:, 0, a]
                        J[u + 1, n + 3 * im.rows + a] = dx[:, 1, a]
                pose, factors = _image_jacobians(
                    body, scaling, kp, kps, packed, q, im, np.exp(log_s)
                )
                J[rows, n + m + i * nv : n + m + (i + 1) * nv] = pose
                if fit_s:
                    J[rows, :n] = factors
                start += len(im.rows)
            A = _normal_matrix(J, w, n + m, nv, image_rows)
            b = -J.T @ (w * r)
            A[:n, :n] += C.T @ C / PRIOR_STD**2
            b[:n] -= C.T @ (C @ log_s) / PRIOR_STD**2
            precision = offset_precision(D, spread)
            A[n : n + m, n : n + m] += precision
            b[n : n + m] -= precision @ delta.ravel()
            for i, q in enumerate(poses):
                Hr, gr = rest.add_to(np.zeros((nv, nv)), np.zeros(nv), q)
                block = slice(n + m + i * nv, n + m + (i + 1) * nv)
                A[block, block] += k_rest * Hr
                b[block] += k_rest * gr
            A, b = A[np.ix_(free, free)], b[free]
            if fit_s and not fit_d:
                information = A
            state = (log_s, delta, poses)
            cost_of = partial(_trial_cost, conf, sigma, C, precision, rest, k_rest)
            cost = cost_of(state, norms)
            evaluate = partial(_trial, body, scaling, kp, packed, images, free, state, cost_of)
            kept = damped_step(A, b, cost, evaluate, damping)
            if kept is None:
                break  # no step lowers the cost: converged
            (log_s, delta, poses), trial_cost = kept.state, kept.cost
            if fit_d:  # the offsets' spread, as far as the images tell it
                block = slice(n_s, n_s + m)
                unit = np.eye(len(A))[:, block]
                spread = offset_spread(delta, np.linalg.solve(A, unit)[block], spread)
            if np.abs(kept.delta).max() < 1e-7 or cost - trial_cost < 1e-10 * cost:
                break
    s = np.exp(log_s)
    fitted = with_offsets(_scaled(body, scaling, kp, log_s), delta)
    r2 = _residuals(body, scaling, kp, packed, log_s, poses, images, delta, fitted)
    # the log-factors' block of the inverse: every image's pose marginalised
    std = np.full(n, np.nan)
    if information is not None:
        std = s * np.sqrt(np.maximum(np.diag(np.linalg.pinv(information))[:n], 0.0))
    median = float(np.median(np.linalg.norm(r2, axis=1)))
    result = ScaleFit(
        scaling, s, frames, median, std, delta, fitted, spread if landmarks else 0.0, body
    )
    bad = [
        (name, float(f))
        for name, f in zip(scaling.names, s, strict=True)
        if not PLAUSIBLE[0] <= f <= PLAUSIBLE[1]
    ]
    if bad:
        shown = ", ".join(f"{name} x{f:.2f}" for name, f in bad)
        raise ScaleError(
            f"implausible segment lengths ({shown}; accepted x{PLAUSIBLE[0]}..x{PLAUSIBLE[1]} of "
            "the model's): check the calibration's units, the keypoint map and the person chosen"
        )
    return result
