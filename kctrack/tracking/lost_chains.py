r"""A limb that has left its keypoints, put back on them within the same image.

The keypoint term's loss is robust (Cauchy, :mod:`kctrack.solver.terms.keypoints`):
a keypoint many scales from the body barely pulls, which is right for a
detector's mistake and wrong for a limb the track has lost (a bad stretch of
flow on a fast arm). The two differ in what the cameras say: a mistake is
one camera's, a lost limb's keypoints agree across cameras.

So after each keypoint update, a keypoint is **lost** when

* in two cameras or more its detection lies beyond
  :math:`\max(k_{lost}\,\sigma, g)` of its projection (:math:`\sigma` the
  keypoint term's scale, :math:`g` the start fit's inlier gate), and
* those detections agree: triangulated (:mod:`kctrack.keypoints.triangulation`),
  they reproject within :math:`g` in each.

The coordinates re-acquired are those that move a lost keypoint but no
keypoint that still agrees (for a lost wrist below a good elbow: the
forearm's; for a whole arm: the shoulder's too), read off the keypoints'
Jacobians. They are refitted to the keypoints they move, with a plain
(non-robust) loss, everything else held. The fit is kept when it brings the
lost keypoints within the gate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.triangulation import reprojection_errors, triangulate
from kctrack.solver.gauss_newton import LoopSettings, Objective, StepSolve, minimize
from kctrack.solver.terms.keypoints import KeypointTerm
from kctrack.solver.terms.reprojection import ReprojectionState

#: a keypoint is lost beyond this many keypoint scales from its detections (or the gate)
LOST_SCALES = 8.0


@dataclass
class LostKeypoints:
    """Keypoint indices that are lost, and the rows of the detections that show them."""

    lost: np.ndarray
    agreeing: np.ndarray
    rows: np.ndarray


def find_lost(
    rig: Rig,
    n_keypoints: int,
    camera: np.ndarray,
    index: np.ndarray,
    target: np.ndarray,
    residual: np.ndarray,
    sigma: float,
    gate: float,
) -> LostKeypoints | None:
    """The lost keypoints (module docstring) of one image's chosen detections.

    ``camera``, ``index``, ``target`` (N, 2) and ``residual`` (N,) [px]: each
    detection's camera, keypoint, pixel and distance to the body's projection.
    None when no keypoint is lost.
    """
    far = residual > max(LOST_SCALES * sigma, gate)
    counts = np.bincount(index[far], minlength=n_keypoints)
    candidates = np.flatnonzero(counts >= 2)
    if not len(candidates):
        return None
    lost, rows = [], []
    for k in candidates:
        mine = np.flatnonzero(index == k)
        views: list[np.ndarray | None] = [None] * len(rig)
        for r in mine:
            views[camera[r]] = np.array([[*target[r], 1.0]])
        point, _ = triangulate(rig, views)
        if not np.isfinite(point).all():
            continue
        errors = reprojection_errors(rig, point, views)[:, 0]
        agree = [r for r in mine if errors[camera[r]] < gate]
        if sum(far[r] for r in agree) >= 2:
            lost.append(k)
            rows += agree
    if not lost:
        return None
    lost_arr = np.array(lost, np.int64)
    agreeing = np.setdiff1d(np.unique(index[~far]), lost_arr)
    return LostKeypoints(lost_arr, agreeing, np.array(rows, np.int64))


def moving_coordinates(body: Body, kp: BodyKeypoints, q: np.ndarray) -> np.ndarray:
    """``(K, nv)`` mask: which tangent coordinates move each keypoint's position at ``q``."""
    # (K, 6, nv) WORLD: the origin's velocity, then the angular one
    J = body.joint_jacobians(kp.joint, body.kinematics(q))
    world = kp.world_points(body, q)
    v = J[:, :3] + np.cross(J[:, 3:], world[:, :, None], axisa=1, axisb=1, axisc=1)
    return np.linalg.norm(v, axis=1) > 1e-9


def chain_coordinates(moves: np.ndarray, found: LostKeypoints) -> np.ndarray:
    """``(nv,)`` mask: coordinates that move a lost keypoint and no agreeing one."""
    lost = moves[found.lost].any(axis=0)
    held = moves[found.agreeing].any(axis=0) if len(found.agreeing) else np.zeros_like(lost)
    return lost & ~held


def refit_lost(
    body: Body,
    rig: Rig,
    kp: BodyKeypoints,
    term: KeypointTerm,
    state: ReprojectionState,
    solve: StepSolve,
    loop: LoopSettings,
    held: np.ndarray,
    gate: float,
) -> tuple[np.ndarray, np.ndarray, list[str]] | None:
    """The pose with the lost chains put back on their keypoints (module docstring).

    ``term``/``state``: the keypoint update's term and its state at the
    estimate; ``held``: coordinates that must not move. Returns the pose, the
    coordinates refitted and the lost keypoints' names, or None.
    """
    valid = state.points.valid
    rows = np.flatnonzero(valid)
    found = find_lost(
        rig,
        len(kp),
        term.camera[rows],
        term.keypoint[rows],
        term.target[rows],
        state.points.norm[rows],
        term.sigma,
        gate,
    )
    if found is None:
        return None
    q = state.x.q
    moves = moving_coordinates(body, kp, q)
    free = chain_coordinates(moves, found) & ~held
    if not free.any():
        return None
    chain = rows[found.rows]
    fit = KeypointTerm(
        term.index[chain],
        term.local[chain],
        term.camera[chain],
        term.target[chain],
        term.weight[chain],
        term.rig,
        "none",
        np.inf,
        term.min_scale,
    )
    sol = minimize(Objective(body, [fit]), q, solve, loop, ~free)
    if np.median(sol.states[0].points.norm) > gate:
        return None
    return sol.x.q, free, [kp.map.names[k] for k in found.lost]
