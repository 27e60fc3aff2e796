"""What ``kctrack run`` does beyond its defaults (:class:`RunSettings`)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from kctrack.tracking.low_pass import CUTOFF_HZ
from kctrack.tracking.options import TrackerOptions
from kctrack.tracking.pose_filter import ADAPT_SECONDS, adapt_per_image
from kctrack.trial.body_flow import RegionFlowSettings


@dataclass
class RunSettings:
    """What ``kctrack run`` does beyond the defaults.

    ``smooth_seconds``: each pose is smoothed by the images of the next
    seconds (:mod:`kctrack.tracking.smoother`; 0: the filter's poses as they
    come); ``cutoff_hz``: then low-passed at this cutoff
    (:mod:`kctrack.tracking.low_pass`; 0: not). The overlay videos show the
    filter's poses, drawn as the images stream by. ``adapt_seconds``: the
    memory [s] of the pose filter's covariance matching, so that it learns
    the displacements' drift in the same time at any image rate (None: the
    tracker's ``adapt`` per image as given; a ``tracker`` with its own
    ``adapt`` keeps it too).
    """

    urdf: str = "human"
    static: Path | None = None
    scale: bool = True
    keypoint_map: str | None = None
    scale_images: int = 10
    landmarks: bool = True
    flow: RegionFlowSettings = RegionFlowSettings()
    tracker: TrackerOptions = field(default_factory=TrackerOptions)
    smooth_seconds: float = 2.0
    cutoff_hz: float = CUTOFF_HZ
    overlays: bool = True
    refine_cameras: bool = False
    refine_focal: bool = False
    sync: bool = False
    adapt_seconds: float | None = ADAPT_SECONDS

    def tracker_at(self, fps: float) -> TrackerOptions:
        """The tracker's options at ``fps`` images/s: ``adapt`` from ``adapt_seconds``.

        A tracker given its own ``adapt`` keeps it.
        """
        if self.adapt_seconds is None or self.tracker.adapt is not None:
            return self.tracker
        return replace(self.tracker, adapt=adapt_per_image(self.adapt_seconds, fps))
