r"""The start pose from one image's keypoints in every camera, with no guess from the user.

1. **The person.** Detectors list everybody in view. Every pair of cameras
   and every pair of their people is triangulated; a pair whose keypoints
   reproject within a gate is a candidate skeleton, and each other camera
   lends it the person whose keypoints lie nearest its projection. The
   candidate that the most detections agree with is the person (ties: the
   one nearest the point the cameras look at). Detectors mix up sides now
   and then: a pair's second camera is tried mirrored too, and each lent
   person's left/right pairs are set as the candidate predicts them. When
   that changed any, the cameras disagreed, and the whole person mirrored
   is fitted too (3.): the body's shape, not the cameras' vote, decides.
2. **A global start.** The person's keypoints are triangulated from all
   their views (:mod:`kctrack.keypoints.triangulation`), and the body's torso
   keypoints (hips, shoulders, neck) at its neutral pose are rigidly aligned
   to theirs (Kabsch, ``scipy.spatial.transform.Rotation.align_vectors``):
   any place, any heading, lying down too.
   Each camera's confidences are weighed by the person's size in it
   (:mod:`kctrack.keypoints.selection`).
3. **Refinement.** The keypoint term of :mod:`kctrack.solver.terms`
   minimised with the joint limits by the tracker's own loop, from the
   neutral pose and from seeded random poses, each aligned as in 2; the fit
   with the lowest robust cost under a common scale wins.

Keypoints leave some joints unseen: an upper arm's twist when the forearm
is straight, how a bend splits between lumbar and thoracic joints, and a
twist of the upper arm by pi undone by the elbow. Among poses that fit the
keypoints equally, a weak rest-pose prior
(:mod:`kctrack.solver.terms.rest_pose`) picks the one nearest rest. It
is not free where keypoints see a joint: on the erd human, 3 cameras, 3 px
noise, the keypoints' marginal information is a median 23 times the
prior's (so a joint 0.5 rad from rest starts about 0.02 rad short of it)
and below it for the twists and the lumbar bend.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.exceptions import KctrackError
from kctrack.keypoints.consensus import agreeing
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.selection import (
    MIN_KEYPOINTS,
    best_person,
    inlier_gate,
    mirrored,
    projected_keypoints,
    projected_sizes,
    sides_as_predicted,
    size_weights,
)
from kctrack.keypoints.triangulation import reprojection_errors, triangulate
from kctrack.motion.fused_kernels import PackedRig
from kctrack.solver.blas import one_blas_thread
from kctrack.solver.gauss_newton import LoopSettings, Objective, minimize
from kctrack.solver.qp import LimitedStep
from kctrack.solver.robust import robust_cost, scale_from_median
from kctrack.solver.spd_inverse import UNKNOWN, spd_inverse
from kctrack.solver.terms import KeypointTerm
from kctrack.solver.terms.keypoints import MIN_SCALE
from kctrack.solver.terms.rest_pose import rest_prior, rest_weight

#: names of the keypoints that fix the torso's placement, when the map has them
TORSO = ("LHip", "RHip", "Hip", "LShoulder", "RShoulder", "Neck")


class StartPoseError(KctrackError):
    """The keypoints do not allow a start pose (too few cameras or keypoints)."""


@dataclass
class StartFit:
    """A fitted pose ``q``, its covariance (nv, nv) and what it was fitted to.

    ``views`` per rig camera the chosen person's mapped keypoints ``(K, 3)``
    (None: nobody chosen there); ``residuals`` per camera the distances [px]
    of its detected keypoints to the fitted body's.
    """

    q: np.ndarray
    covariance: np.ndarray
    views: list[np.ndarray | None]
    residuals: list[np.ndarray]
    scale: float


def choose_person(
    rig: Rig, mapped: list[np.ndarray], pairs: np.ndarray
) -> tuple[list[np.ndarray | None], int]:
    """Per camera, the detections ``(K, 3)`` of the person consistent across cameras.

    Also returned: how many of the map's left/right ``pairs`` it took the
    other way round. A pair of cameras' second camera's people are tried
    mirrored too, and each lent person's pairs are set as the candidate
    predicts them (:func:`kctrack.keypoints.selection.sides_to_exchange`).
    Each exchanged pair counts against the candidate as one keypoint:
    mirrored in every camera, a person is as consistent as detected, and the
    detector is taken to be right more often than not.
    """
    gate = inlier_gate(rig)
    cams = [c for c, people in enumerate(mapped) if people.shape[0]]
    best: tuple[tuple[int, float], list[np.ndarray | None], int] | None = None
    centre = _look_at_centre(rig)
    for a, b in itertools.combinations(cams, 2):
        # b's people also mirrored: one camera of a pair may see the sides the wrong way round
        second = (
            np.concatenate([mapped[b], mirrored(mapped[b], pairs)]) if len(pairs) else mapped[b]
        )
        for i, j in itertools.product(range(len(mapped[a])), range(len(second))):
            views: list[np.ndarray | None] = [None] * len(rig)
            views[a], views[b] = mapped[a][i], second[j]
            X, count = triangulate(rig, views)
            err = reprojection_errors(rig, X, views)
            ok = np.isfinite(err[a]) & np.isfinite(err[b])
            if ok.sum() < MIN_KEYPOINTS or np.median(np.maximum(err[a], err[b])[ok]) > gate:
                continue
            support, changed, chosen = 0, 0, [None] * len(rig)
            for c in cams:
                pred = np.full((len(X), 2), np.nan)
                front = np.isfinite(X[:, 0])
                front[front] = rig.cameras[c].in_front(X[front])
                if front.any():
                    pred[front] = rig.cameras[c].project(X[front])
                people, flips = sides_as_predicted(mapped[c], pred[None], pairs)
                k, d = best_person(people, pred)
                if k < 0 or d > gate:
                    continue
                chosen[c] = person = people[k]
                changed += int(flips[k])
                dist = np.linalg.norm(person[:, :2] - pred, axis=1)
                support += int(np.count_nonzero((person[:, 2] > 0) & (dist < gate)))
            mid = np.nanmean(X, axis=0)
            score = (support - changed, -float(np.linalg.norm(mid - centre)))
            if best is None or score > best[0]:
                best = (score, chosen, changed)
    if best is None:
        raise StartPoseError(
            "no person's keypoints agree between two cameras: check the calibration and the "
            "keypoint map"
        )
    return best[1], best[2]


def weighed_by_size(
    rig: Rig, views: list[np.ndarray | None], points: np.ndarray
) -> list[np.ndarray | None]:
    """Views with each camera's confidences weighed by the person's size in it.

    :func:`kctrack.keypoints.selection.size_weights` of the triangulated
    ``points`` projected into each camera with a view.
    """
    seen = [c for c, v in enumerate(views) if v is not None]
    uv = projected_keypoints(np.nan_to_num(points, nan=0.0), PackedRig.from_rig(rig))
    uv[:, ~np.isfinite(points[:, 0])] = np.nan
    factors = size_weights(projected_sizes(uv[seen]))
    out = list(views)
    for c, f in zip(seen, factors, strict=True):
        out[c] = views[c].copy()
        out[c][:, 2] *= f
    return out


def _look_at_centre(rig: Rig) -> np.ndarray:
    """The point nearest every camera's optical axis (least squares) [m]."""
    A, b = np.zeros((3, 3)), np.zeros(3)
    for cam in rig:
        d = cam.R[2]
        Pd = np.eye(3) - np.outer(d, d)
        A += Pd
        b += Pd @ cam.center
    return np.linalg.lstsq(A, b, rcond=None)[0]


def _torso_rows(kp: BodyKeypoints) -> np.ndarray:
    rows = [k for k, n in enumerate(kp.map.names) if n in TORSO]
    return np.array(rows if len(rows) >= 3 else range(len(kp)), dtype=int)


def align_base(body: Body, kp: BodyKeypoints, q: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``q`` with its free-flyer base moved so the torso keypoints best match ``points``."""
    if body.fixed_base:
        return q.copy()
    rows = _torso_rows(kp)
    rows = rows[np.isfinite(points[rows, 0])]
    if len(rows) < 3:
        rows = np.flatnonzero(np.isfinite(points[:, 0]))
    if len(rows) < 3:
        raise StartPoseError("fewer than 3 keypoints triangulate: the base cannot be placed")
    model_pts = kp.world_points(body, q)[rows]
    target = points[rows]
    mc, tc = model_pts.mean(axis=0), target.mean(axis=0)
    rot, _ = Rotation.align_vectors(target - tc, model_pts - mc)
    R = rot.as_matrix()
    M = pin.SE3(R, tc - R @ mc) * pin.XYZQUATToSE3(q[:7])
    out = q.copy()
    out[:7] = pin.SE3ToXYZQUAT(M)
    return out


def view_rows(
    views: list[np.ndarray | None],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The detected keypoints of per-camera views ``(K, 3)``: camera, keypoint, uv, confidence."""
    cams, idx = [], []
    for c, view in enumerate(views):
        if view is not None:
            rows = np.flatnonzero(view[:, 2] > 0)
            cams.append(np.full(len(rows), c, dtype=np.int64))
            idx.append(rows)
    camera, index = np.concatenate(cams), np.concatenate(idx)
    picked = np.array([views[c][k] for c, k in zip(camera, index, strict=True)]).reshape(-1, 3)
    return camera, index, picked[:, :2], picked[:, 2]


def keypoint_term(
    kp: BodyKeypoints, rig: Rig, views: list[np.ndarray | None], packed: PackedRig | None = None
) -> KeypointTerm:
    """The Cauchy keypoint term of the chosen views."""
    camera, index, uv, conf = view_rows(views)
    return KeypointTerm(
        kp.joint[index],
        kp.local[index],
        camera,
        uv,
        conf,
        packed or PackedRig.from_rig(rig),
        "cauchy",
        4.0,
        MIN_SCALE,
    )


def fit_keypoints(
    body: Body,
    term: KeypointTerm,
    q0: np.ndarray,
    rounds: int = 4,
    iterations: int = 40,
) -> tuple[np.ndarray, Objective, list]:
    """Minimise the keypoint term and the rest prior from ``q0``.

    Each of ``rounds`` re-estimates the keypoints' robust scale and, from it,
    the prior's weight (:func:`rest_weight`).
    """
    solve = LimitedStep(body, 1e-6)
    settings = LoopSettings(max_iterations=iterations, scale_iterations=2, step_sigma_tolerance=0.0)
    q = body.clip(q0)
    pinned = np.zeros(body.nv, bool)
    weight = 1.0
    for _ in range(rounds):
        objective = Objective(body, [term, rest_prior(body, weight)])
        sol = minimize(objective, q, solve, settings, pinned)
        q = body.clip(sol.x.q)
        weight = rest_weight(scale_from_median(sol.states[0].median, 0.0))
    _, states = objective.evaluate(q)
    objective.rescale(states)
    return q, objective, states


def _inliers(
    rig: Rig, views: list[np.ndarray | None]
) -> tuple[list[np.ndarray | None], np.ndarray]:
    """Views without the detections the other cameras disagree with, weighed by size; the points.

    The cameras' consensus (:func:`kctrack.keypoints.consensus.agreeing`), then
    the detections still beyond :func:`~kctrack.keypoints.selection.inlier_gate`
    from the triangulation of what is kept; the points triangulated from the rest.
    """
    stacked = np.zeros((len(rig), len(next(v for v in views if v is not None)), 3))
    for c, view in enumerate(views):
        if view is not None:
            stacked[c] = view
    agree = agreeing(rig, stacked)
    kept = []
    for c, view in enumerate(views):
        if view is not None:
            view = view.copy()
            view[~agree[c], 2] = 0.0
        kept.append(view)
    # what two cameras alone saw cannot be outvoted, but rays far apart are no keypoint
    points, _ = triangulate(rig, kept)
    err = reprojection_errors(rig, points, kept)
    gate = inlier_gate(rig)
    for c, view in enumerate(kept):
        if view is not None:
            view[np.isfinite(err[c]) & (err[c] > gate), 2] = 0.0
    points, _ = triangulate(rig, kept)
    return weighed_by_size(rig, kept, points), points


@one_blas_thread
def fit_start_pose(
    body: Body,
    rig: Rig,
    kp: BodyKeypoints,
    detections: list[np.ndarray],
    starts: int = 6,
    seed: int = 0,
) -> StartFit:
    """Fit ``body`` to one image's ``detections`` (per camera ``(P, N, 3)``), see module doc."""
    mapped = [kp.select(p) if p.size else np.zeros((0, len(kp), 3)) for p in detections]
    if sum(1 for m in mapped if (m[:, :, 2] > 0).any()) < 2:
        raise StartPoseError("keypoints in fewer than two cameras: a start pose needs two")
    pairs = kp.map.mirror_pairs
    views, changed = choose_person(rig, mapped, pairs)
    labellings = [views]
    if changed:  # the cameras disagreed on the sides: the body's shape decides, not their vote
        labellings.append([None if v is None else mirrored(v[None], pairs)[0] for v in views])
    rng = np.random.default_rng(seed)
    candidates = [body.neutral()] + [
        body.random_configuration(rng, 0.25) for _ in range(max(starts - 1, 0))
    ]
    fits = []
    for labelled in labellings:
        labelled, points = _inliers(rig, labelled)
        term = keypoint_term(kp, rig, labelled)
        for q0 in candidates:
            fit = fit_keypoints(body, term, align_base(body, kp, q0, points))
            fits.append((term, labelled, fit))
    sigma = min(fit[1].terms[0].sigma for _, _, fit in fits)
    c = 4.0 * sigma

    def common_cost(entry: tuple[KeypointTerm, list, tuple[np.ndarray, Objective, list]]) -> float:
        term, _, fit = entry
        p = fit[2][0].points
        rest = fit[1].terms[1].cost(fit[2][1])
        return robust_cost(p.norm, c, "cauchy", term.weight * p.valid) + rest

    term, views, (q, objective, states) = min(fits, key=common_cost)
    H = objective.terms[0].normal_equations(states[0])[0]  # the keypoints' information alone
    cov = spd_inverse(0.5 * (H + H.T) + np.eye(body.nv) / UNKNOWN)
    if cov is None:
        cov = np.eye(body.nv) * UNKNOWN
    norms = states[0].points.norm
    residuals = [norms[term.camera == k] for k in range(len(rig))]
    return StartFit(q, cov, views, residuals, term.sigma)
