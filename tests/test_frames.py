"""The one frame loop (kctrack.tracking.frames): sources, steps and sinks."""

from __future__ import annotations

import numpy as np
from conftest import fused_sequence, load_body

from kctrack.tracking.frames import TableFrames, track_frames
from kctrack.tracking.sequence import FusedSteps
from kctrack.tracking.tracker import Tracker


def test_a_table_source_yields_each_images_rows_and_the_next_images_detections(body_cache):
    body = load_body(body_cache, "human")
    sim, kp, folders = fused_sequence(body, 5)
    obs = sim.observations
    frames = list(TableFrames(obs, folders, 1, 4).frames(Tracker(body, sim.rig, sim.qs[1])))
    assert [f.frame for f in frames] == [1, 2, 3, 4]
    for f in frames:
        rows = obs.rows(f.frame)
        np.testing.assert_array_equal(f.pixels[0], obs.uv[rows])
        np.testing.assert_array_equal(f.pixels[2], obs.camera[rows])
        for a, b in zip(f.detections, folders.detections(f.frame + 1), strict=True):
            np.testing.assert_array_equal(a, b)
    # keypoints alone: no pixels, the detections still
    alone = next(iter(TableFrames(None, folders, 0, 0).frames(None)))
    assert alone.pixels[0].shape == (0, 2) and alone.detections is not None


def test_the_loop_hands_every_step_to_the_sink_in_order_with_the_smoothed_poses(body_cache):
    body = load_body(body_cache, "human")
    sim, kp, folders = fused_sequence(body, 6)
    tracker = Tracker(body, sim.rig, sim.qs[0], keypoints=kp)
    steps = FusedSteps(tracker, lag=2)
    ready = steps.begin(0, folders.detections(0))
    seen = []

    def sink(frame, result, poses):
        seen.append(frame.frame)
        assert np.array_equal(result.q, tracker.q)  # the step just taken
        ready.extend(poses)

    track_frames(steps, TableFrames(sim.observations, folders, 0, 5), sink)
    ready += steps.finish()
    assert seen == list(range(6))
    assert [f for f, _ in ready] == list(range(7))  # every image once, the start's included
