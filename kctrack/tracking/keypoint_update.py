"""The keypoint update of each frame: the displacement estimate corrected by the detections.

After the displacement step (:mod:`kctrack.tracking.tracker`), the pose
filter (:mod:`kctrack.tracking.pose_filter`) turns the displacements'
information into a Gaussian on the pose, the people who agree with the body
give the keypoint term (:mod:`kctrack.solver.terms.keypoints`), each
detection weighted by how deep the body hides it from its camera at the
predicted pose (:mod:`kctrack.keypoints.visibility`), the rest
prior (:mod:`kctrack.solver.terms.rest_pose`) holds what neither sees, and
one Gauss-Newton loop with the joint limits minimises their sum. A chain the
detections agree on far from the body is refitted to them
(:mod:`kctrack.tracking.lost_chains`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.selection import inlier_gate, select_people
from kctrack.keypoints.visibility import KeypointVisibility
from kctrack.motion.fused_kernels import PackedRig
from kctrack.solver.configuration import Configuration
from kctrack.solver.gauss_newton import LoopSettings, Objective, Solution, minimize
from kctrack.solver.manifold_gaussian import ManifoldGaussian
from kctrack.solver.qp import LimitedStep
from kctrack.solver.robust import scale_from_median
from kctrack.solver.terms import GaussianTerm, KeypointTerm
from kctrack.solver.terms.keypoints import MIN_SCALE as KEYPOINT_MIN_SCALE
from kctrack.solver.terms.rest_pose import rest_prior, rest_weight
from kctrack.tracking.frame_result import FrameResult
from kctrack.tracking.lost_chains import refit_lost
from kctrack.tracking.options import KEYPOINT_STEP_SIGMA, TrackerOptions
from kctrack.tracking.pose_filter import MAX_DRIFT, PoseFilter, marginalize

#: the smoother's inputs of a frame: the displacement-only estimate, the previous pose's
#: covariance P and the marginalised information H' (:mod:`kctrack.tracking.smoother`)
SmootherInputs = tuple[np.ndarray, np.ndarray, np.ndarray]


class KeypointUpdate:
    """The keypoint map's update of a tracked body, frame after frame (module docstring)."""

    def __init__(
        self,
        body: Body,
        rig: Rig,
        packed_rig: PackedRig,
        keypoints: BodyKeypoints,
        options: TrackerOptions,
        solve: LimitedStep,
        loop: LoopSettings,
    ) -> None:
        self.body, self.rig, self.packed_rig = body, rig, packed_rig
        self.keypoints, self.options, self.solve = keypoints, options, solve
        # the update starts next to its optimum: one scale estimate is enough, and it
        # relinearises only while its step exceeds KEYPOINT_STEP_SIGMA; a fit from afar
        # (no displacements this frame) runs to convergence
        self.fit_loop = dataclasses.replace(loop, scale_iterations=1)
        self.update_loop = dataclasses.replace(
            self.fit_loop, step_sigma_tolerance=KEYPOINT_STEP_SIGMA
        )
        self.joint_support = body.joint_support()
        self.joints = np.unique(keypoints.joint)
        self.rest = rest_prior(body)  # at weight 1, scaled each frame
        self.visibility = KeypointVisibility(body, rig, keypoints)
        self.restart(None)

    def restart(self, start_covariance: np.ndarray | None) -> None:
        """Start the pose filter again (``start_covariance`` None: ``start_std`` per coordinate)."""
        o, nv = self.options, self.body.nv
        P0 = o.start_std**2 * np.eye(nv) if start_covariance is None else start_covariance
        self.pose_filter = PoseFilter(np.asarray(P0, float), o.drift, o.adapt)
        #: the rest prior's weight from the last keypoint noise (none before any)
        self.rest_weight = 0.0

    def sees(self, detections: list[np.ndarray]) -> np.ndarray:
        """(nv,): the coordinates that move a keypoint detected in some camera."""
        detected = np.zeros(len(self.keypoints), bool)
        for people in detections:
            if people.size:
                detected |= (self.keypoints.select(people)[:, :, 2] > 0).any(axis=0)
        return self.joint_support[self.keypoints.joint[detected]].any(axis=0)

    def fuse(
        self,
        result: FrameResult,
        H: np.ndarray,
        pinned: np.ndarray,
        unseen: np.ndarray,
        detections: list[np.ndarray],
    ) -> SmootherInputs:
        """Correct ``result`` with the detections; what the smoother needs of this frame.

        ``pinned`` coordinates had no say from the displacements (``H`` is zero
        there), so their corrections do not tell how far displacements drift;
        ``unseen`` ones (no keypoint sees them either) stay where they are.
        """
        body, filt = self.body, self.pose_filter
        P_pred = filt.predicted()
        q_r = result.q
        x0 = Configuration(body, q_r, parts=False, joints=self.joints)
        kp_term, exchanged = self.term(x0, detections)
        result.sides_exchanged = exchanged
        H_rel = marginalize(H, P_pred)
        # the update replaces P with a new array, so the one kept here stays the pose's before it
        smoother_inputs = (q_r.copy(), filt.P, H_rel)
        terms: list = [GaussianTerm(ManifoldGaussian(body.model, q_r, H_rel), "displacements")]
        if kp_term is not None:
            terms.append(kp_term)
        with_rest = self.options.rest * self.rest_weight > 0.0
        if with_rest:
            terms.append(self.rest.scaled(self.options.rest * self.rest_weight))
        objective = Objective(body, terms)
        # next to its optimum when the displacements said where the body went; else a fit
        loop = self.update_loop if result.n_used else self.fit_loop
        sol = minimize(objective, q_r, self.solve, loop, unseen, start=x0)
        # the posterior's information: the last linearisation (within a tenth of a sigma of
        # the estimate when the loop stopped there), else the blocks at the estimate
        H_post = sol.H if sol.H is not None else objective.blocks(sol.states)[0]
        correction = pin.difference(body.model, q_r, sol.x.q)
        cues = None
        if with_rest:  # what the cues alone say, for the covariance reported
            H_kp = kp_term.normal_equations(sol.states[1])[0] if kp_term is not None else 0.0
            cues = (H, H_kp)
        filt.update(H_post, ~unseen, P_pred, correction, ~pinned, cues)
        result.q = body.clip(sol.x.q)
        result.iterations += sol.iterations
        if kp_term is not None:
            self._reacquire(result, kp_term, objective, sol, unseen)
        result._posterior = filt.P_data.copy()
        if kp_term is not None:
            kstate = sol.states[1]
            valid = kstate.points.valid
            result.keypoint_camera = kp_term.camera[valid]
            result.keypoint_residuals = kstate.points.norm[valid]
            result.keypoint_index = kp_term.keypoint[valid]
            result.keypoint_scale = kp_term.sigma
            self.rest_weight = rest_weight(scale_from_median(kstate.median, 0.0))
        return smoother_inputs

    def _reacquire(
        self,
        result: FrameResult,
        kp_term: KeypointTerm,
        objective: Objective,
        sol: Solution,
        unseen: np.ndarray,
    ) -> None:
        """Lost chains refitted to their keypoints (:mod:`kctrack.tracking.lost_chains`).

        The refitted coordinates forget their velocity and take the start
        fit's uncertainty, so the next displacement step does not pull them back.
        """
        refit = refit_lost(
            self.body,
            self.rig,
            self.keypoints,
            kp_term,
            sol.states[1],  # the keypoints at the update's estimate
            self.solve,
            self.fit_loop,
            unseen,
            inlier_gate(self.rig),
        )
        if refit is None:
            return
        q, free, names = refit
        result.q = self.body.clip(q)
        result.reacquired = names
        P = self.pose_filter.P
        P[free, :] = 0.0
        P[:, free] = 0.0
        P[free, free] = self.options.start_std**2
        self.pose_filter.q[free] = MAX_DRIFT**2
        x = Configuration(self.body, result.q, parts=False, joints=self.joints)
        sol.states = objective.evaluate(result.q, x)[1]

    def term(
        self, x: Configuration, detections: list[np.ndarray]
    ) -> tuple[KeypointTerm | None, np.ndarray]:
        """The keypoint term of the people who agree with the body at ``x``, per camera.

        Also: per camera, the left/right pairs whose sides were exchanged.
        """
        opt, kp = self.options, self.keypoints
        rows = x.joint_rows(kp.joint)
        world = np.einsum("kij,kj->ki", x.joint_R[rows], kp.local) + x.joint_t[rows]
        chosen = select_people(kp, world, self.packed_rig, detections)
        if chosen is None:
            return None, np.zeros(len(self.rig), np.int64)
        camera, index, target, weight, exchanged = chosen
        placements = self.body.part_placements(x.q)
        weight = weight * self.visibility.detection_weights(world, placements, camera, index)
        term = KeypointTerm(
            kp.joint[index],
            kp.local[index],
            camera,
            target,
            weight,
            self.packed_rig,
            opt.loss,
            opt.loss_k,
            KEYPOINT_MIN_SCALE,
        )
        term.keypoint = index
        return term, exchanged
