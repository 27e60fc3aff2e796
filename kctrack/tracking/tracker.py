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

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
import pinocchio as pin

from kctrack.association import RayCaster
from kctrack.body.body import Body
from kctrack.camera.calibration import Rig
from kctrack.motion.fused_kernels import PackedRig, PointResiduals, residuals_and_blocks
from kctrack.motion.pixel_jacobian import NormalEquations, normal_equations
from kctrack.motion.point_velocity import placements_arrays
from kctrack.tracking.covariance import motion_covariance
from kctrack.tracking.motion_prior import StepFilter
from kctrack.tracking.qp import StepSolver, build_step_qp
from kctrack.tracking.robust import (
    DEFAULT_K,
    Loss,
    masked_median,
    median_and_scale,
    robust_cost,
    robust_weights,
    scale_from_median,
)
from kctrack.tracking.spd_inverse import spd_inverse_diagonal


@dataclass
class TrackerOptions:
    """Settings of :class:`Tracker`.

    Attributes:
        method: ``"iterative"`` (default) or ``"linear"``.
        order: ``"simultaneous"`` (all parameters at once) or ``"root-first"``
            (the paper's remark: base first, then each level of the tree).
        max_iterations: Gauss-Newton steps per frame (per stage when root-first).
        step_tolerance: stop when the step's largest component is below [rad|m].
        cost_tolerance: stop when a step lowers the cost by less than this fraction.
        step_sigma_tolerance: stop when every coordinate's last step is below
            this many of its standard deviations (sigma^2 H^-1, sigma the
            residual scale at the new iterate, not floored, so exact data still
            converge to numerical precision). IRLS converges linearly, about
            tenfold per step here, so the estimate is then within ~1 % of a
            standard deviation of its limit; steps beyond that only cost time.
        residual_tolerance: stop when the RMS residual is below this [px].
        scale_iterations: the robust scale is re-estimated at the start of this
            many first steps, then frozen, so that each frame minimises one
            fixed objective (whose values :attr:`FrameResult.costs` records).
        loss: robust loss, ``"cauchy"``, ``"huber"`` or ``"none"`` (see
            :mod:`kctrack.tracking.robust`).
        loss_k: threshold in units of the residual scale (None: the loss's default).
        min_scale: floor of the residual scale [px].
        damping: Levenberg-Marquardt factor on diag(H).
        min_pixels: a joint with fewer pixels on the parts it moves is pinned
            (not estimated this frame).
        unobserved: what pinned joints do: ``"coast"`` (keep their last velocity,
            decaying by ``coast_decay`` per frame, so a briefly hidden hand
            follows its motion and a long-hidden one comes to rest) or
            ``"hold"`` (stay exactly where they are).
        coast_decay: per-frame factor on a pinned joint's velocity when coasting.
        motion_prior: standard deviation s [rad or m] of one frame's departure of
            a coordinate from constant velocity, for the filtered prior of
            :mod:`kctrack.tracking.motion_prior` (0 disables it).
    """

    method: Literal["iterative", "linear"] = "iterative"
    order: Literal["simultaneous", "root-first"] = "simultaneous"
    max_iterations: int = 15
    step_tolerance: float = 1e-9
    cost_tolerance: float = 1e-6
    step_sigma_tolerance: float = 0.1
    residual_tolerance: float = 1e-6
    scale_iterations: int = 2
    loss: Loss = "cauchy"
    loss_k: float | None = None
    min_scale: float = 0.05
    damping: float = 1e-6
    min_pixels: int = 3
    unobserved: Literal["coast", "hold"] = "coast"
    coast_decay: float = 0.8
    motion_prior: float = 0.1

    def __post_init__(self) -> None:
        if self.method not in ("iterative", "linear"):
            raise ValueError(f"method must be 'iterative' or 'linear', got {self.method!r}")
        if self.order not in ("simultaneous", "root-first"):
            raise ValueError(f"order must be 'simultaneous' or 'root-first', got {self.order!r}")
        if self.unobserved not in ("coast", "hold"):
            raise ValueError(f"unobserved must be 'coast' or 'hold', got {self.unobserved!r}")
        if not self.motion_prior >= 0.0:
            raise ValueError(f"motion_prior must be >= 0, got {self.motion_prior}")
        if not 0.0 <= self.coast_decay < 1.0:
            raise ValueError(f"coast_decay must lie in [0, 1), got {self.coast_decay}")
        if self.loss not in DEFAULT_K:
            raise ValueError(f"loss must be one of {', '.join(DEFAULT_K)}, got {self.loss!r}")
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
    ``costs`` the robust objective under the frame's final scale, before and
    after each step taken with it; ``pinned`` the joints not estimated.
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
    _covariance_inputs: _CovarianceInputs | None = field(default=None, repr=False)

    @cached_property
    def covariance(self) -> np.ndarray:
        """The paper's error covariance R_phi of this frame's step (nv, nv), computed on demand."""
        c = self._covariance_inputs
        if c is None:
            return np.zeros((0, 0))
        return motion_covariance(c.normal.H, c.normal.H_squared, c.noise_variance, c.free)


@dataclass
class _Points:
    """Associated points of one frame and their targets."""

    camera: np.ndarray
    part: np.ndarray
    local: np.ndarray
    target: np.ndarray
    displacement: np.ndarray
    weight: np.ndarray


@dataclass(frozen=True)
class _Evaluation:
    """The frame's points evaluated at a configuration ``q``; ``J`` the part Jacobians."""

    q: np.ndarray
    points: PointResiduals
    J: np.ndarray

    @cached_property
    def median(self) -> float:
        """Median residual norm of the valid points [px] (NaN if none); computed once."""
        return masked_median(self.points.norm, self.points.valid)


class Tracker:
    """Tracks a body frame after frame from pixel displacements.

    >>> tracker = Tracker(body, rig, q0)                      # doctest: +SKIP
    >>> result = tracker.step(frame, uv, duv, camera, weight)  # doctest: +SKIP
    """

    def __init__(
        self, body: Body, rig: Rig, q0: np.ndarray, options: TrackerOptions | None = None
    ) -> None:
        self.body, self.rig = body, rig
        self.options = options or TrackerOptions()
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (body.model.nq,):
            raise ValueError(f"q0 must have shape ({body.model.nq},), got {q0.shape}")
        self.q = body.clip(q0)
        self.caster = RayCaster(body)
        self._packed_rig = PackedRig.from_rig(rig)
        self.solver = StepSolver(body.nv)
        self._support = body.part_support()
        self._stages = self._root_first_stages()
        self._names = body.tangent_names()
        self._velocity = np.zeros(body.nv)  # last frame's tangent step, to predict the next
        self._filter = StepFilter(
            body.nv, self.options.motion_prior, exact=self.options.residual_tolerance
        )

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

    # ----------------------------------------------------------- evaluation
    def _evaluate(self, q: np.ndarray, pts: _Points) -> _Evaluation:
        """Residuals, B blocks and part Jacobians of the frame's points at ``q``."""
        body = self.body
        body.forward(q)
        R, t = placements_arrays(body.part_placements())
        points = residuals_and_blocks(
            R, t, pts.part, pts.local, pts.camera, self._packed_rig, pts.target
        )
        return _Evaluation(q, points, body.part_jacobians())

    def _pinned(self, pts: _Points) -> np.ndarray:
        """Coordinates moved by fewer than ``min_pixels`` associated pixels."""
        per_part = np.bincount(pts.part, minlength=len(self.body.parts))
        per_coord = per_part @ self._support
        return per_coord < self.options.min_pixels

    # ----------------------------------------------------------------- step
    def step(
        self,
        frame: int,
        uv: np.ndarray,
        duv: np.ndarray,
        camera: np.ndarray,
        weight: np.ndarray | None = None,
    ) -> FrameResult:
        """Estimate the pose at image ``frame + 1`` from image ``frame``'s pixels.

        Args:
            frame: index of the image the pixels are in.
            uv: distorted pixel positions (N, 2) [px].
            duv: their displacements to image ``frame + 1`` (N, 2) [px].
            camera: rig index of each pixel's camera (N,).
            weight: confidences in (0, 1] (N,), default 1.
        """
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
        pinned = self._pinned(pts)
        if self.options.method == "linear":
            result = self._linear(frame, pts, pinned)
        else:
            result = self._iterative(frame, pts, pinned)
        result.n_pixels = n_pixels
        # coordinates that move no part (mimic-derived, or without geometry below) are
        # never estimated; only the ones that lack pixels this frame are news
        result.pinned = [self._names[v] for v in np.flatnonzero(pinned & self._support.any(0))]
        self._velocity = pin.difference(self.body.model, self.q, result.q)
        self.q = result.q
        return result

    def _solve(self, H: np.ndarray, g: np.ndarray, q: np.ndarray, pinned: np.ndarray) -> np.ndarray:
        lower, upper = self.body.limit_gaps(q)
        return self.solver.solve(build_step_qp(H, g, lower, upper, self.options.damping, pinned))

    def _linear(self, frame: int, pts: _Points, pinned: np.ndarray) -> FrameResult:
        q = self.q
        at = self._evaluate(q, pts)
        valid, B, J = at.points.valid, at.points.B, at.J
        ne = normal_equations(B, pts.part, J, pts.displacement, pts.weight * valid, True)
        delta = self._solve(ne.H, ne.g, q, pinned)
        q_next = self.body.clip(self.body.integrate(q, delta))
        twist = J @ delta  # (P, 6): each part's spatial twist for the step
        residual = pts.displacement - np.einsum("nij,nj->ni", B, twist[pts.part])
        norms = np.sqrt(np.einsum("ni,ni->n", residual, residual))[valid]
        med, sigma = median_and_scale(norms, 1e-12)
        return FrameResult(
            frame,
            q_next,
            n_used=int(valid.sum()),
            residual_median=med,
            iterations=1,
            scale=sigma,
            _covariance_inputs=_CovarianceInputs(ne, sigma**2, ~pinned),
        )

    def _iterative(self, frame: int, pts: _Points, pinned: np.ndarray) -> FrameResult:
        opt, body = self.options, self.body
        # start Gauss-Newton from a constant-velocity prediction (last frame's step);
        # pinned coordinates keep that prediction, their velocity decaying (coast) or zero
        decay = opt.coast_decay if opt.unobserved == "coast" else 0.0
        velocity = np.where(pinned, decay * self._velocity, self._velocity)
        q_pred = self.body.clip(self.body.integrate(self.q, velocity))
        at = self._evaluate(q_pred, pts)
        # the filtered constant-velocity prior, weighted by the pixel noise the last frame
        # ended with: fixed over the frame, nothing on exact data
        prior = self._filter.prior(body.model, q_pred)
        stages = self._stages if opt.order == "root-first" else [np.ones(self.body.nv, bool)]
        n = max(len(pts.part), 1)
        iterations = 0
        costs: list[float] = []
        sigma = c = 0.0
        for free in stages:
            stage_pinned = pinned | ~free
            for _ in range(opt.max_iterations):
                p = at.points
                base_w = pts.weight * p.valid
                if iterations < opt.scale_iterations:
                    # re-estimate the robust scale; the objective changes, so restart its record
                    sigma = scale_from_median(at.median, opt.min_scale)
                    c = opt.loss_k * sigma
                    costs = [robust_cost(p.norm, c, opt.loss, base_w) + prior.cost(at.q)]
                cost = costs[-1]
                w = base_w * robust_weights(p.norm, c, opt.loss)
                ne = normal_equations(p.B, pts.part, at.J, p.residual, w)
                H, g = prior.add_to(ne.H, ne.g, at.q)
                delta = self._solve(H, g, at.q, stage_pinned)
                iterations += 1
                if np.abs(delta).max() < opt.step_tolerance:
                    break
                # backtracking: accept the largest step that does not increase the cost
                alpha = 1.0
                for _ in range(8):
                    trial = self._evaluate(body.integrate(at.q, alpha * delta), pts)
                    tp = trial.points
                    c_try = robust_cost(tp.norm, c, opt.loss, pts.weight * tp.valid)
                    c_try += prior.cost(trial.q)
                    if c_try <= cost * (1.0 + 1e-12) + 1e-20 * n:
                        break
                    alpha *= 0.5
                else:
                    break  # no decrease along the step: converged to numerical precision
                at = trial
                costs.append(c_try)
                if np.abs(alpha * delta).max() < opt.step_tolerance:
                    break
                if cost - c_try < opt.cost_tolerance * cost:
                    break
                if 2.0 * c_try < opt.residual_tolerance**2 * n:
                    break  # exact data: the residual is at numerical precision
                noise = scale_from_median(at.median, 0.0)  # unfloored: exact data converge
                if _within_sigma(alpha * delta, H, noise, ~stage_pinned, opt.step_sigma_tolerance):
                    break
        p = at.points
        base_w = pts.weight * p.valid
        if iterations == 0:  # nothing to fit (no pixels): a scale for the record only
            sigma = scale_from_median(at.median, opt.min_scale)
            c = opt.loss_k * sigma
        w = base_w * robust_weights(p.norm, c, opt.loss)
        ne = normal_equations(p.B, pts.part, at.J, p.residual, w, with_squared=True)
        noise = scale_from_median(at.median, 1e-12)
        self._filter.update(ne.H, scale_from_median(at.median, 0.0), ~pinned)
        return FrameResult(
            frame,
            self.body.clip(at.q),
            n_used=int(np.count_nonzero(p.valid)),
            residual_median=at.median,
            iterations=iterations,
            scale=sigma,
            costs=costs,
            _covariance_inputs=_CovarianceInputs(ne, noise**2, ~pinned),
        )


def _within_sigma(
    step: np.ndarray, H: np.ndarray, sigma: float, free: np.ndarray, tolerance: float
) -> bool:
    r"""Whether ``|step_j| < tolerance * sigma * sqrt((H^-1)_jj)`` for every free coordinate."""
    if tolerance <= 0.0 or not free.any():
        return False
    cov_diag = spd_inverse_diagonal(H if free.all() else H[np.ix_(free, free)])
    if cov_diag is None:
        return False
    return bool(np.all(np.abs(step[free]) < tolerance * sigma * np.sqrt(cov_diag)))
