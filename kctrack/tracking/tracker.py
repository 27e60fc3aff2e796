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

import dataclasses
from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Literal

import numpy as np
import pinocchio as pin

from kctrack.association import RayCaster
from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.exceptions import SettingsError
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.selection import inlier_gate, select_people
from kctrack.motion.fused_kernels import PackedRig, residuals_and_blocks
from kctrack.motion.pixel_jacobian import NormalEquations, normal_equations
from kctrack.motion.point_velocity import placements_arrays
from kctrack.settings import MOTION_PRIOR
from kctrack.tracking.configuration import Configuration
from kctrack.tracking.covariance import motion_covariance
from kctrack.tracking.gauss_newton import LoopSettings, Objective, Solution, minimize
from kctrack.tracking.lost_chains import refit_lost
from kctrack.tracking.motion_prior import MotionPrior, StepFilter
from kctrack.tracking.pose_filter import MAX_DRIFT, PoseFilter, marginalize
from kctrack.tracking.qp import LimitedStep
from kctrack.tracking.robust import DEFAULT_K, Loss, median_and_scale, scale_from_median
from kctrack.tracking.terms import GaussianTerm, KeypointTerm, PixelTerm
from kctrack.tracking.terms.keypoints import MIN_SCALE as KEYPOINT_MIN_SCALE
from kctrack.tracking.terms.rest_pose import rest_prior, rest_weight

#: the keypoint update relinearises only while its step exceeds this many standard
#: deviations: it starts at the displacement estimate, next to its optimum, where one
#: Gauss-Newton step of a near-linear update is within a tenth of that step of the end
#: (measured: 59 of 60 frames take one step, and the fused error is unchanged)
KEYPOINT_STEP_SIGMA = 1.0


@dataclass
class TrackerOptions(LoopSettings):
    """Settings of :class:`Tracker`: the loop's (:class:`LoopSettings`) and these.

    Attributes:
        method: ``"iterative"`` (default) or ``"linear"``.
        order: ``"simultaneous"`` (all parameters at once) or ``"root-first"``
            (the paper's remark: base first, then each level of the tree).
        loss: robust loss, ``"cauchy"``, ``"huber"`` or ``"none"`` (see
            :mod:`kctrack.tracking.robust`).
        loss_k: threshold in units of the residual scale (None: the loss's default).
        min_scale: floor of the residual scale [px].
        damping: Levenberg-Marquardt factor on diag(H).
        min_pixels: a joint with fewer pixels on the parts it moves is pinned
            (not estimated this frame).
        min_share: a joint whose parts show fewer than this share of the pixels
            they usually show (a running mean over the frames it was estimated)
            is pinned in the displacement step too: a part going behind another
            keeps only its edge pixels, whose flow is the occluder's, and a few
            such pixels can turn a hand by tens of degrees a frame. Where
            keypoints see it, the keypoint update still estimates it.
        unobserved: what pinned joints do: ``"coast"`` (keep their last velocity,
            decaying by ``coast_decay`` per frame, so a briefly hidden hand
            follows its motion and a long-hidden one comes to rest) or
            ``"hold"`` (stay exactly where they are).
        coast_decay: per-frame factor on a pinned joint's velocity when coasting.
        motion_prior: standard deviation s [rad or m] of one frame's departure of
            a coordinate from constant velocity, for the filtered prior of
            :mod:`kctrack.tracking.motion_prior` (0 disables it).
        drift: standard deviation [rad or m] of the random walk a pose may make
            per frame beyond what the displacements measure, in the pose filter
            that fuses keypoints (:mod:`kctrack.tracking.pose_filter`), the floor
            of the covariance matching. The default is of the order of one
            displacement step's own error on rendered DIS flow
            (``benchmarks/step_error.py``: from the true pose, the base's
            rotation 0.6-0.7e-3 rad RMS, the joints' median 1.3e-3; from the
            tracked pose in a run, 0.9-1.5e-3 and 2e-3: ``docs/benchmarks.md``).
        adapt: rate of that covariance matching per frame (0: ``drift`` fixed).
        rest: weight of the rest-pose prior (:mod:`kctrack.tracking.terms.rest_pose`)
            in each keypoint update, times the weight the previous frame's keypoint
            noise gives it (0: none). What no keypoint sees (a pelvis tilt, a
            forearm's twist) is then the pose nearest rest averaged over the
            frames the pose filter remembers, not one image's guess from the start fit.
        start_std: standard deviation [rad or m] of a given start pose, when
            keypoints can correct it.
    """

    method: Literal["iterative", "linear"] = "iterative"
    order: Literal["simultaneous", "root-first"] = "simultaneous"
    loss: Loss = "cauchy"
    loss_k: float | None = None
    min_scale: float = 0.05
    damping: float = 1e-6
    min_pixels: int = 3
    min_share: float = 0.25
    unobserved: Literal["coast", "hold"] = "coast"
    coast_decay: float = 0.8
    motion_prior: float = MOTION_PRIOR
    drift: float = 1e-3
    adapt: float = 0.05
    rest: float = 1.0
    start_std: float = 0.02

    def __post_init__(self) -> None:
        if self.method not in ("iterative", "linear"):
            raise SettingsError(f"method must be 'iterative' or 'linear', got {self.method!r}")
        if self.order not in ("simultaneous", "root-first"):
            raise SettingsError(f"order must be 'simultaneous' or 'root-first', got {self.order!r}")
        if self.unobserved not in ("coast", "hold"):
            raise SettingsError(f"unobserved must be 'coast' or 'hold', got {self.unobserved!r}")
        if not self.motion_prior >= 0.0:
            raise SettingsError(f"motion_prior must be >= 0, got {self.motion_prior}")
        if not 0.0 <= self.coast_decay < 1.0:
            raise SettingsError(f"coast_decay must lie in [0, 1), got {self.coast_decay}")
        if self.loss not in DEFAULT_K:
            raise SettingsError(f"loss must be one of {', '.join(DEFAULT_K)}, got {self.loss!r}")
        if self.loss_k is None:
            self.loss_k = DEFAULT_K[self.loss]


@dataclass(frozen=True)
class _CovarianceInputs:
    """What the covariance of a frame needs: normal equations, noise variance [px^2], free mask."""

    normal: NormalEquations
    noise_variance: float
    free: np.ndarray


@dataclass
class FrameResult:
    """What one :meth:`Tracker.step` found.

    ``q`` is the estimate at image ``frame + 1``; ``n_pixels`` the rows given,
    ``n_used`` those associated with the body and in front of their camera;
    ``covariance`` (nv, nv) that of the tangent step (the paper's R_phi);
    ``used_per_camera`` those of each rig camera and
    ``pixel_residual_per_camera`` their median residual [px] at the estimate
    (NaN for a camera without any);
    ``costs`` the robust objective under the frame's final scale, before and
    after each step taken with it; ``pinned`` the joints not estimated;
    ``keypoint_residuals`` [px], ``keypoint_camera`` (rig indices) and
    ``keypoint_index`` (map rows) the keypoints used, at the estimate;
    ``sides_exchanged`` per rig camera the left/right pairs of its
    detections taken the other way round
    (:mod:`kctrack.keypoints.selection`).
    """

    frame: int
    q: np.ndarray
    n_used: int
    residual_median: float
    iterations: int
    scale: float
    n_pixels: int = 0
    costs: list[float] = field(default_factory=list)
    pinned: list[str] = field(default_factory=list)
    used_per_camera: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    pixel_residual_per_camera: np.ndarray = field(default_factory=lambda: np.zeros(0))
    keypoint_camera: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    keypoint_residuals: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: each used keypoint's row in the keypoint map
    keypoint_index: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    keypoint_scale: float = float("nan")
    sides_exchanged: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    #: names of the keypoints whose chain was lost and re-acquired in this image
    #: (:mod:`kctrack.tracking.lost_chains`)
    reacquired: list[str] = field(default_factory=list)
    _covariance_inputs: _CovarianceInputs | None = field(default=None, repr=False)
    _posterior: np.ndarray | None = field(default=None, repr=False)
    _valid: np.ndarray | None = field(default=None, repr=False)

    def summary(self) -> FrameResult:
        """The result without what its covariance is computed from (tens of KB a frame).

        What a long track keeps of each frame for its report: the pose, the
        counts and the residuals; ``covariance`` is then empty.
        """
        return dataclasses.replace(self, _covariance_inputs=None, _posterior=None, _valid=None)

    @cached_property
    def covariance(self) -> np.ndarray:
        """Covariance (nv, nv) of the estimate, computed on demand.

        With keypoints fused, the pose's posterior from the cues alone, without the
        rest prior's information (``P_d`` of :mod:`kctrack.tracking.pose_filter`);
        otherwise the paper's error covariance R_phi of this frame's step.
        """
        if self._posterior is not None:
            return self._posterior
        c = self._covariance_inputs
        if c is None:
            return np.zeros((0, 0))
        return motion_covariance(c.normal.H, c.normal.H_squared, c.noise_variance, c.free)


def _camera_medians(norms: np.ndarray, camera: np.ndarray, n_cameras: int) -> np.ndarray:
    """Median of ``norms`` per camera index (NaN for a camera without any)."""
    out = np.full(n_cameras, np.nan)
    if len(camera) > 1 and np.any(camera[1:] < camera[:-1]):  # rows come grouped by camera
        order = np.argsort(camera, kind="stable")
        norms, camera = norms[order], camera[order]
    bounds = np.searchsorted(camera, np.arange(n_cameras + 1))
    for c in range(n_cameras):
        if bounds[c + 1] > bounds[c]:
            out[c] = np.median(norms[bounds[c] : bounds[c + 1]])
    return out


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
    ) -> None:
        self.body, self.rig = body, rig
        self.options = options or TrackerOptions()
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (body.model.nq,):
            raise ValueError(f"q0 must have shape ({body.model.nq},), got {q0.shape}")
        self.caster = RayCaster(body)
        self._packed_rig = PackedRig.from_rig(rig)
        self._solve = LimitedStep(body, self.options.damping)
        self.solver = self._solve.solver
        self._support = body.part_support()
        self._stages = self._root_first_stages()
        self._names = body.tangent_names()
        o = self.options
        self._loop = LoopSettings(**{f.name: getattr(o, f.name) for f in fields(LoopSettings)})
        # the keypoint stage starts next to its optimum: one scale estimate is enough
        self._keypoint_loop = dataclasses.replace(self._loop, scale_iterations=1)
        self._update_loop = dataclasses.replace(
            self._keypoint_loop, step_sigma_tolerance=KEYPOINT_STEP_SIGMA
        )
        #: the keypoint map on this body (None: displacements only)
        self.keypoints = keypoints
        if keypoints is not None:
            self._joint_support = body.joint_support()
            self._keypoint_joints = np.unique(keypoints.joint)
            self._rest = rest_prior(body)  # at weight 1, scaled each frame
        self.restart(q0, start_covariance)

    def restart(self, q0: np.ndarray, start_covariance: np.ndarray | None = None) -> None:
        """Start again from ``q0`` as from a first frame: no velocity, no memory of the track.

        What a track lost and fitted afresh needs (:mod:`kctrack.tracking.reacquire`);
        ``start_covariance`` as in the constructor.
        """
        body, o = self.body, self.options
        self.q = body.clip(np.asarray(q0, dtype=float))
        self._pixel_ref: np.ndarray | None = None  # running mean pixel count per coordinate
        self._velocity = np.zeros(body.nv)  # last frame's tangent step, to predict the next
        self._filter = StepFilter(body.nv, o.motion_prior, exact=o.residual_tolerance)
        #: the last keypoint update's displacement-only estimate, the previous pose's P and
        #: the marginalised information H' (None: no update this step)
        self.smoother_inputs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._pose_filter: PoseFilter | None = None
        if self.keypoints is not None:
            P0 = (
                o.start_std**2 * np.eye(body.nv)
                if start_covariance is None
                else np.asarray(start_covariance, float)
            )
            self._pose_filter = PoseFilter(P0, o.drift, o.adapt)
            #: the rest prior's weight from the last keypoint noise (none before any)
            self._rest_weight = 0.0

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

    def _pinned(
        self, pts: _Points, keypoints: list[np.ndarray] | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Coordinates the displacements cannot estimate, and those nothing estimates.

        The first: moved by fewer than ``min_pixels`` pixels, or, where a
        detected keypoint takes the coordinate over, by fewer than
        ``min_share`` of their running mean count (a part going behind
        another). Displacements alone keep every coordinate they see: exact
        ones stay exact. The second: those of the first that no detected
        keypoint moves either.
        """
        count = np.bincount(pts.part, minlength=len(self.body.parts)) @ self._support
        if self._pixel_ref is None:
            self._pixel_ref = count.astype(float)
        scarce = count < self.options.min_pixels
        shrunk = count < self.options.min_share * self._pixel_ref
        # the reference follows the counts of the frames the coordinate is fully seen in
        self._pixel_ref = np.where(
            scarce | shrunk, self._pixel_ref, 0.9 * self._pixel_ref + 0.1 * count
        )
        seen = np.zeros(self.body.nv, bool)
        if keypoints is not None and self.keypoints is not None and (scarce | shrunk).any():
            detected = np.zeros(len(self.keypoints), bool)
            for people in keypoints:
                if people.size:
                    detected |= (self.keypoints.select(people)[:, :, 2] > 0).any(axis=0)
            seen = self._joint_support[self.keypoints.joint[detected]].any(axis=0)
        return scarce | (shrunk & seen), scarce & ~seen

    # ----------------------------------------------------------------- step
    def step(
        self,
        frame: int,
        uv: np.ndarray,
        duv: np.ndarray,
        camera: np.ndarray,
        weight: np.ndarray | None = None,
        keypoints: list[np.ndarray] | None = None,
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
                the tracker's keypoint map.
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
        few, unseen = self._pinned(pts, keypoints)
        if self.options.method == "linear":
            if keypoints is not None:
                raise ValueError("keypoints are fused by the iterative method only")
            result = self._linear(frame, pts, few)
        else:
            result = self._iterative(frame, pts, few, unseen, keypoints)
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
        body.forward(q)
        R, t = placements_arrays(body.part_placements())
        points = residuals_and_blocks(
            R, t, pts.part, pts.local, pts.camera, self._packed_rig, pts.target
        )
        valid, B, J = points.valid, points.B, body.part_jacobians()
        ne = normal_equations(B, pts.part, J, pts.displacement, pts.weight * valid, True)
        delta = self._solve(ne.H, ne.g, q, pinned)
        q_next = self.body.clip(self.body.integrate(q, delta))
        twist = J @ delta  # (P, 6): each part's spatial twist for the step
        residual = pts.displacement - np.einsum("nij,nj->ni", B, twist[pts.part])
        norms = np.sqrt(np.einsum("ni,ni->n", residual, residual))[valid]
        med, sigma = median_and_scale(norms, 1e-12)
        per_camera = _camera_medians(norms, pts.camera[valid], len(self.rig))
        return FrameResult(
            frame,
            q_next,
            n_used=int(valid.sum()),
            residual_median=med,
            iterations=1,
            scale=sigma,
            pixel_residual_per_camera=per_camera,
            _covariance_inputs=_CovarianceInputs(ne, sigma**2, ~pinned),
            _valid=valid,
        )

    def _iterative(
        self,
        frame: int,
        pts: _Points,
        pinned: np.ndarray,
        unseen: np.ndarray,
        keypoints: list[np.ndarray] | None,
    ) -> FrameResult:
        """The displacement step with ``pinned`` held, then the keypoints' with ``unseen`` held.

        ``pinned``: what the displacements cannot estimate (:meth:`_pinned`);
        ``unseen``: those of them no keypoint sees either.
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
        per_camera = _camera_medians(state.points.norm[valid], pts.camera[valid], len(self.rig))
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
            _covariance_inputs=_CovarianceInputs(
                ne, scale_from_median(median, 1e-12) ** 2, ~pinned
            ),
            _valid=state.points.valid,
        )
        if keypoints is not None:
            H = objective.blocks(sol.states)[0]
            # what the displacements say of the coordinates they could not estimate: nothing
            H[pinned, :] = 0.0
            H[:, pinned] = 0.0
            self._fuse_keypoints(result, H, pinned, unseen, keypoints)
        return result

    def _fuse_keypoints(
        self,
        result: FrameResult,
        H: np.ndarray,
        pinned: np.ndarray,
        unseen: np.ndarray,
        keypoints: list[np.ndarray],
    ) -> None:
        """Correct ``result`` with the keypoints (:mod:`kctrack.tracking.pose_filter`).

        ``pinned`` coordinates had no say from the displacements (``H`` is zero
        there), so their corrections do not tell how far displacements drift;
        ``unseen`` ones (no keypoint sees them either) stay where they are.
        """
        assert self._pose_filter is not None
        body = self.body
        P_pred = self._pose_filter.predicted()
        q_r = result.q
        x0 = Configuration(body, q_r, parts=False, joints=self._keypoint_joints)
        kp_term, exchanged = self._keypoint_term(x0, keypoints)
        result.sides_exchanged = exchanged
        H_rel = marginalize(H, P_pred)
        # what a smoother needs of this frame (kctrack.tracking.smoother); the update
        # replaces P with a new array, so the one held here stays the pose's before it
        self.smoother_inputs = (q_r.copy(), self._pose_filter.P, H_rel)
        terms: list = [GaussianTerm(MotionPrior(body.model, q_r, H_rel), "displacements")]
        if kp_term is not None:
            terms.append(kp_term)
        with_rest = self.options.rest * self._rest_weight > 0.0
        if with_rest:
            terms.append(self._rest.scaled(self.options.rest * self._rest_weight))
        objective = Objective(body, terms)
        # next to its optimum when the displacements said where the body went; else a fit
        loop = self._update_loop if result.n_used else self._keypoint_loop
        sol = minimize(objective, q_r, self._solve, loop, unseen, start=x0)
        # the posterior's information: the last linearisation (within a tenth of a sigma of
        # the estimate when the loop stopped there), else the blocks at the estimate
        H_post = sol.H if sol.H is not None else objective.blocks(sol.states)[0]
        correction = pin.difference(body.model, q_r, sol.x.q)
        cues = None
        if with_rest:  # what the cues alone say, for the covariance reported
            H_kp = kp_term.normal_equations(sol.states[1])[0] if kp_term is not None else 0.0
            cues = (H, H_kp)
        self._pose_filter.update(H_post, ~unseen, P_pred, correction, ~pinned, cues)
        result.q = body.clip(sol.x.q)
        result.iterations += sol.iterations
        if kp_term is not None:
            self._reacquire(result, kp_term, objective, sol, unseen)
        result._posterior = self._pose_filter.P_data.copy()
        if kp_term is not None:
            kstate = sol.states[1]
            valid = kstate.points.valid
            result.keypoint_camera = kp_term.camera[valid]
            result.keypoint_residuals = kstate.points.norm[valid]
            if kp_term.keypoint is not None:
                result.keypoint_index = kp_term.keypoint[valid]
            result.keypoint_scale = kp_term.sigma
            self._rest_weight = rest_weight(scale_from_median(kstate.median, 0.0))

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
        assert self.keypoints is not None and self._pose_filter is not None
        refit = refit_lost(
            self.body,
            self.rig,
            self.keypoints,
            kp_term,
            sol.states[1],  # the keypoints at the update's estimate
            self._solve,
            self._keypoint_loop,
            unseen,
            inlier_gate(self.rig),
        )
        if refit is None:
            return
        q, free, names = refit
        result.q = self.body.clip(q)
        result.reacquired = names
        P = self._pose_filter.P
        P[free, :] = 0.0
        P[:, free] = 0.0
        P[free, free] = self.options.start_std**2
        self._pose_filter.q[free] = MAX_DRIFT**2
        x = Configuration(self.body, result.q, parts=False, joints=self._keypoint_joints)
        sol.states = objective.evaluate(result.q, x)[1]

    # ------------------------------------------------------------ keypoints
    def _keypoint_term(
        self, x: Configuration, detections: list[np.ndarray]
    ) -> tuple[KeypointTerm | None, np.ndarray]:
        """The keypoint term of the people who agree with the body at ``x``, per camera.

        Also: per camera, the left/right pairs whose sides were exchanged.
        """
        if self.keypoints is None:
            raise ValueError("keypoints given, but the tracker has no keypoint map")
        opt, kp = self.options, self.keypoints
        rows = x.joint_rows(kp.joint)
        world = np.einsum("kij,kj->ki", x.joint_R[rows], kp.local) + x.joint_t[rows]
        chosen = select_people(kp, world, self._packed_rig, detections)
        if chosen is None:
            return None, np.zeros(len(self.rig), np.int64)
        camera, index, target, weight, exchanged = chosen
        term = KeypointTerm(
            kp.joint[index],
            kp.local[index],
            camera,
            target,
            weight,
            self._packed_rig,
            opt.loss,
            opt.loss_k,
            KEYPOINT_MIN_SCALE,
        )
        term.keypoint = index
        return term, exchanged
