r"""The tracker: association, then the linear or the iterative estimator per frame.

Frame f -> f + 1. Pixels ``x`` of image f are associated with surface points
``p`` of the body at the current estimate :math:`q_f`; each must move to
``x + dx`` in image f + 1.

* ``linear`` (the paper's non-iterative estimator, eq. 10): the displacements
  are taken as velocities, :math:`\delta = \arg\min \|A(q_f) \delta - dx\|^2`
  with the joint limits, :math:`q_{f+1} = q_f \oplus \delta`. It ignores the
  :math:`O(dt^2)` term and drifts.
* ``iterative`` (the paper's bias-removing algorithm): predict the exact
  pixel :math:`\pi(q \oplus \cdot\,, p)` of every point at the current
  iterate, re-estimate a correction from the residual
  :math:`r = x + dx - \pi(q, p)` (Gauss-Newton, each step a proxsuite QP with
  the limits), repeat until the correction vanishes. With the robust loss the
  residuals are reweighted (Huber) at every step.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
import pinocchio as pin

from kctrack.association import RayCaster
from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.exceptions import SettingsError
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.motion.fused_kernels import PackedRig, residuals_and_blocks
from kctrack.motion.pixel_jacobian import normal_equations
from kctrack.motion.point_velocity import placements_arrays
from kctrack.solver.blas import one_blas_thread
from kctrack.solver.constraints import build_constraints
from kctrack.solver.gauss_newton import FEASIBLE, LoopSettings, Objective, minimize
from kctrack.solver.manifold_gaussian import ManifoldGaussian
from kctrack.solver.qp import LimitedStep
from kctrack.solver.robust import median_and_scale, scale_from_median
from kctrack.solver.terms import GaussianTerm, PixelTerm
from kctrack.tracking.cues import CUES, Cue
from kctrack.tracking.frame_result import CovarianceInputs, FrameResult, camera_medians
from kctrack.tracking.motion_prior import StepFilter
from kctrack.tracking.options import TrackerOptions
from kctrack.tracking.pixel_coverage import PixelCoverage
from kctrack.tracking.pose_update import PoseUpdate, SmootherInputs


@dataclass
class _Points:
    """Associated points of one frame and their targets."""

    camera: np.ndarray
    part: np.ndarray
    local: np.ndarray
    target: np.ndarray
    displacement: np.ndarray
    weight: np.ndarray


class Tracker:
    """Tracks a body frame after frame from pixel displacements.

    >>> tracker = Tracker(body, rig, q0)                      # doctest: +SKIP
    >>> result = tracker.step(frame, uv, duv, camera, weight)  # doctest: +SKIP
    """

    def __init__(
        self,
        body: Body,
        rig: Rig,
        q0: np.ndarray,
        options: TrackerOptions | None = None,
        keypoints: BodyKeypoints | None = None,
        start_covariance: np.ndarray | None = None,
        resources: Mapping[str, object] | None = None,
    ) -> None:
        """A tracker of ``body`` seen by ``rig`` from the pose ``q0``.

        ``keypoints``: the keypoint map (the keypoint cue's resource);
        ``resources``: each other registered cue's, by name
        (:mod:`kctrack.tracking.cues`).
        """
        self.body, self.rig = body, rig
        self.options = options or TrackerOptions()
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (body.model.nq,):
            raise ValueError(f"q0 must have shape ({body.model.nq},), got {q0.shape}")
        self.caster = RayCaster(body)
        # the constraints read their geometry (which parts are feet) from the start pose
        constraints = build_constraints(body, self.options.constraints, q0)
        self._solve = LimitedStep(body, self.options.damping, constraints)
        self._packed_rig = PackedRig.from_rig(rig)
        self.solver = self._solve.solver
        self._support = body.part_support()
        o = self.options
        self._coverage = PixelCoverage(self._support, o.min_pixels, o.min_share)
        self._stages = self._root_first_stages()
        self._names = body.tangent_names()
        self._loop = LoopSettings(**{f.name: getattr(o, f.name) for f in fields(LoopSettings)})
        #: the keypoint map on this body (None: no keypoint cue)
        self.keypoints = keypoints
        given = {"keypoints": keypoints, **(resources or {})}
        built = (c.from_resources(body, rig, self._packed_rig, o, given) for c in CUES.values())
        #: the cues this tracker fuses, each fed its frame input by name
        self.cues: list[Cue] = [c for c in built if c is not None]
        for cue in self.cues:
            if cue.stage != "pose":
                raise SettingsError(f"cue {cue.name!r}: stage {cue.stage!r} is not supported")
        self._update: PoseUpdate | None = None
        if self.cues:
            self._update = PoseUpdate(body, self.cues, o, self._solve, self._loop)
        self.restart(q0, start_covariance)

    def restart(self, q0: np.ndarray, start_covariance: np.ndarray | None = None) -> None:
        """Start again from ``q0`` as from a first frame: no velocity, no memory of the track.

        What a track lost and fitted afresh needs (:mod:`kctrack.tracking.reacquire`);
        ``start_covariance`` as in the constructor.
        """
        body, o = self.body, self.options
        self.q = self.within_constraints(body.clip(np.asarray(q0, dtype=float)), start_covariance)
        self._coverage.reset()
        self._velocity = np.zeros(body.nv)  # last frame's tangent step, to predict the next
        self._filter = StepFilter(body.nv, o.motion_prior, exact=o.residual_tolerance)
        #: what the smoother needs of the last keypoint update (None: no update this step)
        self.smoother_inputs: SmootherInputs | None = None
        if self._update is not None:
            self._update.restart(start_covariance)

    def within_constraints(self, q: np.ndarray, covariance: np.ndarray | None) -> np.ndarray:
        """``q``, or the likeliest pose inside the constraints under ``covariance``.

        ``covariance``: the start pose's (its fit's), else ``start_std`` per
        coordinate. A start fitted to keypoints knows nothing of a floor;
        without this the first image would keep a foot through it.
        """
        if self._solve.violation(q) <= FEASIBLE:
            return q
        nv = self.body.nv
        W = np.eye(nv) / self.options.start_std**2
        if covariance is not None:
            W = np.linalg.inv(np.asarray(covariance, float) + 1e-12 * np.eye(nv))
        here = Objective(self.body, [GaussianTerm(ManifoldGaussian(self.body.model, q, W))])
        settings = LoopSettings(max_iterations=10, scale_iterations=0)
        sol = minimize(here, q, self._solve, settings, np.zeros(self.body.nv, bool))
        return self.body.clip(sol.x.q)

    @property
    def relaxed_steps(self) -> int:
        """Steps whose constraint rows could not be met, solved within the joint limits alone."""
        return self._solve.relaxed

    def violation(self, q: np.ndarray) -> float:
        """How far ``q`` lies outside the constraints beyond the joint limits (0: inside)."""
        return self._solve.violation(q)

    @property
    def packed_rig(self) -> PackedRig:
        """The rig as the kernels take it."""
        return self._packed_rig

    # ----------------------------------------------------------- structure
    def _root_first_stages(self) -> list[np.ndarray]:
        """Masks of the coordinates freed at each root-first stage (cumulative)."""
        # A coordinate's depth is the number of parts strictly above it: the parts
        # whose support lies inside the support of the shallowest part it moves,
        # and which it does not move itself.
        depth = np.full(self.body.nv, np.inf)
        n_supp = self._support.sum(axis=1)
        for v in range(self.body.nv):
            moved = self._support[:, v]
            if not moved.any():
                continue
            shallow = int(np.argmin(np.where(moved, n_supp, np.iinfo(int).max)))
            ancestors = self._support[shallow]
            above = np.all(self._support <= ancestors, axis=1) & ~self._support[:, v]
            depth[v] = np.count_nonzero(above)
        levels = sorted({d for d in depth if np.isfinite(d)})
        return [depth <= d for d in levels] or [np.ones(self.body.nv, bool)]

    # ---------------------------------------------------------- association
    def associate(
        self, q: np.ndarray, uv: np.ndarray, camera: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows that hit the body at ``q``, their part indices and part-frame points."""
        hits = self.caster.cast_pixels(self.body.part_placements(q), self.rig, camera, uv)
        rows = np.flatnonzero(hits.hit)
        if len(rows) == len(uv):  # every ray hit: no copies
            return rows, hits.part, hits.local
        return rows, hits.part[rows], np.take(hits.local, rows, axis=0)

    # ----------------------------------------------------------------- step
    @one_blas_thread
    def step(
        self,
        frame: int,
        uv: np.ndarray,
        duv: np.ndarray,
        camera: np.ndarray,
        weight: np.ndarray | None = None,
        keypoints: list[np.ndarray] | None = None,
        inputs: Mapping[str, object] | None = None,
    ) -> FrameResult:
        """Estimate the pose at image ``frame + 1`` from image ``frame``'s pixels.

        Args:
            frame: index of the image the pixels are in.
            uv: distorted pixel positions (N, 2) [px].
            duv: their displacements to image ``frame + 1`` (N, 2) [px].
            camera: rig index of each pixel's camera (N,).
            weight: confidences in (0, 1] (N,), default 1.
            keypoints: per rig camera, the people detected in image ``frame + 1``
                as ``(P, N, 3)`` arrays (u, v, c) in the detector's order; needs
                the tracker's keypoint map (the keypoint cue's input).
            inputs: each other cue's input for image ``frame + 1``, by the cue's name.
        """
        self.smoother_inputs = None
        uv = np.asarray(uv, float).reshape(-1, 2)
        duv = np.asarray(duv, float).reshape(-1, 2)
        camera = np.asarray(camera, int).ravel()
        weight = np.ones(len(uv)) if weight is None else np.asarray(weight, float).ravel()
        if self.body.nv == 0:  # nothing moves: the pose is known
            return FrameResult(
                frame,
                self.q.copy(),
                n_pixels=len(uv),
                n_used=0,
                residual_median=float("nan"),
                iterations=0,
                scale=0.0,
            )
        n_pixels = len(uv)
        rows, part, local = self.associate(self.q, uv, camera)
        if len(rows) < n_pixels:  # only the rows that hit the body
            camera, weight = camera[rows], weight[rows]
            uv, duv = np.take(uv, rows, axis=0), np.take(duv, rows, axis=0)  # fast 2-D gathers
        pts = _Points(camera, part, local, uv + duv, duv, weight)
        given = dict(inputs or {})
        if keypoints is not None:
            given["keypoints"] = keypoints
        unknown = sorted(set(given) - {c.name for c in self.cues})
        if unknown:
            raise ValueError(f"{', '.join(unknown)} given, but the tracker has no such cue")
        taken_over = self._update.observes(given) if self._update is not None else None
        few, unseen = self._coverage.pinned(pts.part, taken_over)
        if self.options.method == "linear":
            if given:
                raise ValueError("cues (keypoints) are fused by the iterative method only")
            result = self._linear(frame, pts, few)
        else:
            result = self._iterative(frame, pts, few, unseen, given)
        result.n_pixels = n_pixels
        used = pts.camera[result._valid] if result._valid is not None else pts.camera[:0]
        result.used_per_camera = np.bincount(used, minlength=len(self.rig))
        # coordinates that move no part (mimic-derived, or without geometry below) are
        # never estimated; only the ones that lack pixels this frame are news
        result.pinned = [self._names[v] for v in np.flatnonzero(unseen & self._support.any(0))]
        self._velocity = pin.difference(self.body.model, self.q, result.q)
        self.q = result.q
        return result

    def _linear(self, frame: int, pts: _Points, pinned: np.ndarray) -> FrameResult:
        q, body = self.q, self.body
        data = body.kinematics(q)
        R, t = placements_arrays(body.part_placements(data=data))
        points = residuals_and_blocks(
            R, t, pts.part, pts.local, pts.camera, self._packed_rig, pts.target
        )
        valid, B, J = points.valid, points.B, body.part_jacobians(data)
        ne = normal_equations(B, pts.part, J, pts.displacement, pts.weight * valid, True)
        delta = self._solve(ne.H, ne.g, q, pinned)
        q_next = self.body.clip(self.body.integrate(q, delta))
        twist = J @ delta  # (P, 6): each part's spatial twist for the step
        residual = pts.displacement - np.einsum("nij,nj->ni", B, twist[pts.part])
        norms = np.sqrt(np.einsum("ni,ni->n", residual, residual))[valid]
        med, sigma = median_and_scale(norms, 1e-12)
        per_camera = camera_medians(norms, pts.camera[valid], len(self.rig))
        return FrameResult(
            frame,
            q_next,
            n_used=int(valid.sum()),
            residual_median=med,
            iterations=1,
            scale=sigma,
            pixel_residual_per_camera=per_camera,
            _covariance_inputs=CovarianceInputs(ne, sigma**2, ~pinned),
            _valid=valid,
        )

    def _iterative(
        self,
        frame: int,
        pts: _Points,
        pinned: np.ndarray,
        unseen: np.ndarray,
        inputs: dict[str, object],
    ) -> FrameResult:
        """The displacement step with ``pinned`` held, then the cues' update with ``unseen`` held.

        ``pinned``: what the displacements cannot estimate (:class:`PixelCoverage`);
        ``unseen``: those of them no cue's input sees either.
        """
        opt, body = self.options, self.body
        # start Gauss-Newton from a constant-velocity prediction (last frame's step);
        # pinned coordinates keep that prediction, their velocity decaying (coast) or zero
        decay = opt.coast_decay if opt.unobserved == "coast" else 0.0
        velocity = np.where(pinned, decay * self._velocity, self._velocity)
        q_pred = self.body.clip(self.body.integrate(self.q, velocity))
        pixels = PixelTerm(
            pts.part,
            pts.local,
            pts.camera,
            pts.target,
            pts.weight,
            self._packed_rig,
            opt.loss,
            opt.loss_k,
            opt.min_scale,
        )
        terms: list = [pixels]
        # the filtered constant-velocity prior: fixed over the frame, nothing on exact data
        prior = self._filter.prior(body.model, q_pred)
        if prior.W is not None:
            terms.append(GaussianTerm(prior))
        objective = Objective(body, terms)
        stages = self._stages if opt.order == "root-first" else None
        sol = minimize(objective, q_pred, self._solve, self._loop, pinned, stages)
        state = sol.states[0]
        ne = pixels.raw_normal_equations(state, with_squared=True)
        median = state.median
        valid = state.points.valid
        per_camera = camera_medians(state.points.norm[valid], pts.camera[valid], len(self.rig))
        self._filter.update(ne.H, scale_from_median(median, 0.0), ~pinned)
        result = FrameResult(
            frame,
            self.body.clip(sol.x.q),
            n_used=int(np.count_nonzero(state.points.valid)),
            residual_median=median,
            iterations=sol.iterations,
            scale=pixels.sigma,
            costs=sol.costs,
            pixel_residual_per_camera=per_camera,
            _covariance_inputs=CovarianceInputs(ne, scale_from_median(median, 1e-12) ** 2, ~pinned),
            _valid=state.points.valid,
        )
        if inputs and self._update is not None:
            H = objective.blocks(sol.states)[0]
            # what the displacements say of the coordinates they could not estimate: nothing
            H[pinned, :] = 0.0
            H[:, pinned] = 0.0
            self.smoother_inputs = self._update.fuse(result, H, pinned, unseen, inputs)
        return result
