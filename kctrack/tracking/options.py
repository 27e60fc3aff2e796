"""The tracker's settings (:class:`TrackerOptions`), the loop's and the tracker's own."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from kctrack.exceptions import SettingsError
from kctrack.settings import MOTION_PRIOR
from kctrack.solver.constraints import parse_constraint
from kctrack.solver.gauss_newton import LoopSettings
from kctrack.solver.robust import DEFAULT_K, Loss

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
            :mod:`kctrack.solver.robust`).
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
        adapt: rate of that covariance matching per frame (0: ``drift`` fixed;
            None: :data:`~kctrack.tracking.pose_filter.ADAPT`, or under ``run``
            the rate of a memory in seconds, :class:`~kctrack.trial.run_settings.RunSettings`).
        rest: weight of the rest-pose prior (:mod:`kctrack.solver.terms.rest_pose`)
            in each keypoint update, times the weight the previous frame's keypoint
            noise gives it (0: none). What no keypoint sees (a pelvis tilt, a
            forearm's twist) is then the pose nearest rest averaged over the
            frames the pose filter remembers, not one image's guess from the start fit.
        start_std: standard deviation [rad or m] of a given start pose, when
            keypoints can correct it.
        constraints: constraints beyond the joint limits in every step QP, each
            ``NAME`` or ``NAME=VALUE`` (:mod:`kctrack.solver.constraints`; for
            example ``"floor"``: the feet at or above z = 0).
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
    adapt: float | None = None
    rest: float = 1.0
    start_std: float = 0.02
    constraints: tuple[str, ...] = ()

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
        self.constraints = tuple(self.constraints)
        for spec in self.constraints:
            parse_constraint(spec)  # a misspelt name or value fails here, before any work
        if self.loss_k is None:
            self.loss_k = DEFAULT_K[self.loss]
