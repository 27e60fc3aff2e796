"""The pose update of each frame: the displacement estimate corrected by the pose cues.

After the displacement step (:mod:`kctrack.tracking.tracker`), the pose
filter (:mod:`kctrack.tracking.pose_filter`) turns the displacements'
information into a Gaussian on the pose; each pose cue with an input this
frame (:mod:`kctrack.tracking.cues`: the keypoints) gives its term at the
displacement estimate, the rest prior (:mod:`kctrack.solver.terms.rest_pose`)
holds what none sees, and one Gauss-Newton loop with the constraints
minimises their sum. A cue may then refit what it sees lost (the keypoints'
lost chains, :mod:`kctrack.tracking.lost_chains`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin

from kctrack.body.body import Body
from kctrack.solver.configuration import Configuration
from kctrack.solver.gauss_newton import LoopSettings, Objective, Solution, minimize
from kctrack.solver.manifold_gaussian import ManifoldGaussian
from kctrack.solver.qp import LimitedStep
from kctrack.solver.terms import GaussianTerm
from kctrack.solver.terms.base import Term
from kctrack.solver.terms.rest_pose import rest_prior, rest_weight
from kctrack.tracking.cues.base import Cue
from kctrack.tracking.frame_result import FrameResult
from kctrack.tracking.options import KEYPOINT_STEP_SIGMA, TrackerOptions
from kctrack.tracking.pose_filter import ADAPT, MAX_DRIFT, PoseFilter, marginalize

#: the smoother's inputs of a frame: the displacement-only estimate, the previous pose's
#: covariance P and the marginalised information H' (:mod:`kctrack.tracking.smoother`)
SmootherInputs = tuple[np.ndarray, np.ndarray, np.ndarray]


class PoseUpdate:
    """The pose cues' update of a tracked body, frame after frame (module docstring)."""

    def __init__(
        self,
        body: Body,
        cues: Sequence[Cue],
        options: TrackerOptions,
        solve: LimitedStep,
        loop: LoopSettings,
    ) -> None:
        self.body, self.options, self.solve = body, options, solve
        self.cues = list(cues)
        # the update starts next to its optimum: one scale estimate is enough, and it
        # relinearises only while its step exceeds KEYPOINT_STEP_SIGMA; a fit from afar
        # (no displacements this frame) runs to convergence
        self.fit_loop = dataclasses.replace(loop, scale_iterations=1)
        self.update_loop = dataclasses.replace(
            self.fit_loop, step_sigma_tolerance=KEYPOINT_STEP_SIGMA
        )
        joints = [c.joints for c in self.cues if c.joints is not None]
        #: the kinematics the cues' terms read, at every configuration the update evaluates
        self.joints = np.unique(np.concatenate(joints)) if joints else None
        self.parts = any(c.needs_parts for c in self.cues)
        self.rest = rest_prior(body)  # at weight 1, scaled each frame
        self.restart(None)

    def restart(self, start_covariance: np.ndarray | None) -> None:
        """Start the pose filter again (``start_covariance`` None: ``start_std`` per coordinate)."""
        o, nv = self.options, self.body.nv
        P0 = o.start_std**2 * np.eye(nv) if start_covariance is None else start_covariance
        adapt = ADAPT if o.adapt is None else o.adapt
        self.pose_filter = PoseFilter(np.asarray(P0, float), o.drift, adapt)
        #: the rest prior's weight from the last cues' noise (none before any)
        self.rest_weight = 0.0

    def observes(self, inputs: Mapping[str, object]) -> np.ndarray | None:
        """(nv,): the coordinates some pose cue's input observes this frame (None: no input)."""
        seen = [c.observes(inputs[c.name]) for c in self.cues if c.name in inputs]
        return np.any(seen, axis=0) if seen else None

    def fuse(
        self,
        result: FrameResult,
        H: np.ndarray,
        pinned: np.ndarray,
        unseen: np.ndarray,
        inputs: Mapping[str, object],
    ) -> SmootherInputs:
        """Correct ``result`` with the cues' inputs; what the smoother needs of this frame.

        ``pinned`` coordinates had no say from the displacements (``H`` is zero
        there), so their corrections do not tell how far displacements drift;
        ``unseen`` ones (no cue sees them either) stay where they are.
        """
        body, filt = self.body, self.pose_filter
        P_pred = filt.predicted()
        q_r = result.q
        x0 = Configuration(body, q_r, parts=self.parts, joints=self.joints)
        built = [(c, c.term(x0, inputs[c.name])) for c in self.cues if c.name in inputs]
        cues = [(c, t) for c, t in built if t is not None]
        H_rel = marginalize(H, P_pred)
        # the update replaces P with a new array, so the one kept here stays the pose's before it
        smoother_inputs = (q_r.copy(), filt.P, H_rel)
        displacements = GaussianTerm(ManifoldGaussian(body.model, q_r, H_rel), "displacements")
        terms: list[Term] = [displacements]
        terms += [t for _, t in cues]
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
        alone = None
        if with_rest:  # what the cues alone say, for the covariance reported
            states = sol.states[1 : 1 + len(cues)]
            blocks = (t.normal_equations(s)[0] for (_, t), s in zip(cues, states, strict=True))
            H_cues = sum(blocks, 0.0)
            alone = (H, H_cues)
        filt.update(H_post, ~unseen, P_pred, correction, ~pinned, alone)
        result.q = body.clip(sol.x.q)
        result.iterations += sol.iterations
        for k, (cue, term) in enumerate(cues):
            self._refit(result, cue, term, objective, sol, 1 + k, unseen)
        result._posterior = filt.P_data.copy()
        noise = []
        for k, (cue, term) in enumerate(cues):
            state = sol.states[1 + k]
            result.cues[cue.name] = cue.report(term, state)
            noise.append(cue.noise(term, state))
        if noise:
            self.rest_weight = rest_weight(min(noise))
        return smoother_inputs

    def _refit(
        self,
        result: FrameResult,
        cue: Cue,
        term: Term,
        objective: Objective,
        sol: Solution,
        row: int,
        unseen: np.ndarray,
    ) -> None:
        """What ``cue`` sees lost, refitted to it (:meth:`Cue.refit`).

        The refitted coordinates forget their velocity and take the start
        fit's uncertainty, so the next displacement step does not pull them back.
        """
        refit = cue.refit(term, sol.states[row], self.solve, self.fit_loop, unseen)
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
        x = Configuration(self.body, result.q, parts=self.parts, joints=self.joints)
        sol.states = objective.evaluate(result.q, x)[1]
