"""2D keypoints of a detector as a cue: the people who agree with the body, weighed.

The frame's input is, per rig camera, the people detected in the image as
``(P, N, 3)`` arrays (u, v, c) in the detector's order. At the predicted
pose the people who agree with the body are chosen
(:func:`kctrack.keypoints.selection.select_people`, left and right taken
the other way round where the detector mixed them up), the detections the
other cameras disagree with left out (:mod:`kctrack.keypoints.consensus`),
each detection
weighted by how deep the body hides it from its camera
(:mod:`kctrack.keypoints.visibility`), and their pixels become a robust
reprojection term (:mod:`kctrack.solver.terms.keypoints`). A chain whose
detections agree far from the body is refitted to them
(:mod:`kctrack.tracking.lost_chains`; the update calls :meth:`KeypointCue.refit`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.keypoints.consensus import agreeing
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.selection import inlier_gate, select_people
from kctrack.keypoints.visibility import KeypointVisibility
from kctrack.motion.fused_kernels import PackedRig
from kctrack.solver.configuration import Configuration
from kctrack.solver.gauss_newton import LoopSettings, StepSolve
from kctrack.solver.robust import scale_from_median
from kctrack.solver.terms import KeypointTerm
from kctrack.solver.terms.keypoints import MIN_SCALE
from kctrack.solver.terms.reprojection import ReprojectionState
from kctrack.tracking.frame_result import CueResiduals
from kctrack.tracking.lost_chains import refit_lost
from kctrack.tracking.options import TrackerOptions

#: a frame's detections: per rig camera, (P, N, 3) arrays
Detections = list[np.ndarray]


class KeypointCue:
    """A keypoint map's detections as a pose cue (module docstring)."""

    name = "keypoints"
    stage = "pose"
    needs_parts = False

    def __init__(
        self,
        body: Body,
        rig: Rig,
        packed_rig: PackedRig,
        keypoints: BodyKeypoints,
        options: TrackerOptions,
    ) -> None:
        self.body, self.rig, self.packed_rig = body, rig, packed_rig
        self.keypoints, self.options = keypoints, options
        self.joint_support = body.joint_support()
        #: the Pinocchio joints the keypoints sit on (what the term's kinematics read)
        self.joints = np.unique(keypoints.joint)
        self.visibility = KeypointVisibility(body, rig, keypoints)

    @classmethod
    def from_resources(
        cls,
        body: Body,
        rig: Rig,
        packed_rig: PackedRig,
        options: TrackerOptions,
        resources: Mapping[str, object],
    ) -> KeypointCue | None:
        """The cue of ``resources["keypoints"]``, a :class:`BodyKeypoints` (None without one)."""
        keypoints = resources.get("keypoints")
        if keypoints is None:
            return None
        if not isinstance(keypoints, BodyKeypoints):
            kind = type(keypoints).__name__
            raise TypeError(f"resources['keypoints'] must be a BodyKeypoints, got {kind}")
        return cls(body, rig, packed_rig, keypoints, options)

    def observes(self, inputs: Detections) -> np.ndarray:
        """(nv,): the coordinates that move a keypoint detected in some camera."""
        detected = np.zeros(len(self.keypoints), bool)
        for people in inputs:
            if people.size:
                detected |= (self.keypoints.select(people)[:, :, 2] > 0).any(axis=0)
        return self.joint_support[self.keypoints.joint[detected]].any(axis=0)

    def term(self, x: Configuration, inputs: Detections) -> KeypointTerm | None:
        """The keypoint term of the people who agree with the body at ``x``, per camera.

        ``x`` must hold the kinematics of :attr:`joints`. The term carries the
        map rows of its detections (``keypoint``) and, per camera, the
        left/right pairs exchanged (``exchanged``), for :meth:`report`.
        """
        opt, kp = self.options, self.keypoints
        rows = x.joint_rows(kp.joint)
        world = np.einsum("kij,kj->ki", x.joint_R[rows], kp.local) + x.joint_t[rows]
        chosen = select_people(kp, world, self.packed_rig, inputs)
        if chosen is None:
            return None
        camera, index, target, weight, exchanged = chosen
        views = np.zeros((len(self.rig), len(kp), 3))
        views[camera, index] = np.column_stack([target, weight])
        agree = agreeing(self.rig, views)[camera, index]
        if not agree.all():
            camera, index, target, weight = (a[agree] for a in (camera, index, target, weight))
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
            MIN_SCALE,
        )
        term.keypoint, term.exchanged = index, exchanged
        return term

    def report(self, term: KeypointTerm, state: ReprojectionState) -> CueResiduals:
        """The keypoints used at the state, by camera and map row, and the term's scale."""
        valid = state.points.valid
        return CueResiduals(
            term.camera[valid],
            state.points.norm[valid],
            term.keypoint[valid],
            term.sigma,
            term.exchanged,
        )

    def noise(self, term: KeypointTerm, state: ReprojectionState) -> float:
        """The keypoints' per-axis noise [px] from their median residual."""
        return scale_from_median(state.median, 0.0)

    def refit(
        self,
        term: KeypointTerm,
        state: ReprojectionState,
        solve: StepSolve,
        loop: LoopSettings,
        unseen: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, list[str]] | None:
        """Lost chains refitted to their keypoints: the pose, the freed mask, the names."""
        return refit_lost(
            self.body,
            self.rig,
            self.keypoints,
            term,
            state,
            solve,
            loop,
            unseen,
            inlier_gate(self.rig),
        )
