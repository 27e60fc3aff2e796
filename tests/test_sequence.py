"""Tracking a sequence (kctrack.tracking.sequence): sides mixed up, said per camera."""

from __future__ import annotations

import numpy as np
from conftest import fused_sequence, load_body

from kctrack.evaluation import pose_errors
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections


def test_tracking_through_detections_with_their_sides_mixed_up(body_cache):
    """Every view's sides mixed up (the legs' or the whole person's): the track holds, and
    each frame says, per camera, how many pairs it took the other way round."""
    from conftest import DetectionFolders

    from kctrack.io.pose_table import PoseTable
    from kctrack.tracking.sequence import sides_exchanged_share, track_sequence

    body = load_body(body_cache, "human")
    sim, kp, _ = fused_sequence(body, 12)
    settings = DetectorSettings(swap=1.0, distractor=False)
    det = simulate_detections(body, sim.rig, sim.qs, kp.map, np.random.default_rng(1), settings)
    seq = track_sequence(
        body,
        sim.rig,
        sim.observations,
        PoseTable.from_configurations(body, [0], [sim.qs[0]]),
        keypoints=DetectionFolders(det),
        keypoint_map=kp,
    )
    truth = PoseTable.from_configurations(body, range(len(sim.qs)), list(sim.qs))
    assert np.degrees(pose_errors(truth, seq.table).joint_rms) < 1.0  # 0.37; sides unknown 2.1
    share = sides_exchanged_share(seq.results, len(sim.rig))
    assert share.min() > 0.9  # each camera's mixed-up views seen as such
