"""2D keypoints from pose detectors: skeletons, body landmarks, maps, person selection."""

from kctrack.keypoints.keypoint_map import BodyKeypoints, KeypointMap, named_map

__all__ = ["BodyKeypoints", "KeypointMap", "named_map"]
