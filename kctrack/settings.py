"""Defaults the command line shows without importing the numerical modules.

The flow settings were chosen on ``examples/video_pipeline.py`` (flow error
and track error against OpenCV's "medium" preset: ``docs/benchmarks.md``).
"""

#: DIS's finest pyramid level (0: full resolution; the "medium" preset stops at 1)
FINEST_SCALE = 0
#: weight of DIS's variational smoothing (OpenCV's alpha; the presets use 20)
SMOOTHNESS = 5.0
#: the motion prior's per-frame departure from constant velocity [rad or m]
MOTION_PRIOR = 0.1
