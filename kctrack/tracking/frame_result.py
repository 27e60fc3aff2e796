"""What one tracker step found (:class:`FrameResult`), with its covariance on demand."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from kctrack.motion.pixel_jacobian import NormalEquations
from kctrack.tracking.covariance import motion_covariance


@dataclass(frozen=True)
class CovarianceInputs:
    """What the covariance of a frame needs: normal equations, noise variance [px^2], free mask."""

    normal: NormalEquations
    noise_variance: float
    free: np.ndarray


@dataclass(frozen=True)
class CueResiduals:
    """A cue's residuals at a frame's estimate (:mod:`kctrack.tracking.cues`).

    ``camera`` (rig indices), ``residual`` [px] and ``index`` (the cue's own
    rows: keypoint-map rows) per point used; ``scale`` its robust scale [px];
    ``exchanged`` per rig camera the left/right pairs of its detections taken
    the other way round (:mod:`kctrack.keypoints.selection`; empty for cues
    without sides).
    """

    camera: np.ndarray
    residual: np.ndarray
    index: np.ndarray
    scale: float
    exchanged: np.ndarray = field(default_factory=lambda: np.zeros(0, int))


_NO_CUE = CueResiduals(np.zeros(0, int), np.zeros(0), np.zeros(0, int), float("nan"))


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
    ``cues`` each pose cue's residuals at the estimate, by the cue's name;
    ``keypoint_residuals`` [px], ``keypoint_camera`` (rig indices),
    ``keypoint_index`` (map rows), ``keypoint_scale`` and ``sides_exchanged``
    read the keypoint cue's (empty without one).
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
    cues: dict[str, CueResiduals] = field(default_factory=dict)
    #: names of the keypoints whose chain was lost and re-acquired in this image
    #: (:mod:`kctrack.tracking.lost_chains`)
    reacquired: list[str] = field(default_factory=list)
    _covariance_inputs: CovarianceInputs | None = field(default=None, repr=False)
    _posterior: np.ndarray | None = field(default=None, repr=False)
    _valid: np.ndarray | None = field(default=None, repr=False)

    @property
    def keypoint_camera(self) -> np.ndarray:
        """The keypoint cue's rig camera per keypoint used."""
        return self.cues.get("keypoints", _NO_CUE).camera

    @property
    def keypoint_residuals(self) -> np.ndarray:
        """The keypoint cue's residual [px] per keypoint used, at the estimate."""
        return self.cues.get("keypoints", _NO_CUE).residual

    @property
    def keypoint_index(self) -> np.ndarray:
        """Each used keypoint's row in the keypoint map."""
        return self.cues.get("keypoints", _NO_CUE).index

    @property
    def keypoint_scale(self) -> float:
        """The keypoint term's robust scale [px] (NaN without keypoints)."""
        return self.cues.get("keypoints", _NO_CUE).scale

    @property
    def sides_exchanged(self) -> np.ndarray:
        """Per rig camera, the left/right pairs of its detections taken the other way round."""
        return self.cues.get("keypoints", _NO_CUE).exchanged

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


def camera_medians(norms: np.ndarray, camera: np.ndarray, n_cameras: int) -> np.ndarray:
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
