"""A track nobody agrees with is fitted afresh (kctrack.tracking.reacquire)."""

from __future__ import annotations

from conftest import fused_sequence, load_body

from kctrack.evaluation import pose_errors


def test_a_body_nobody_agrees_with_is_fitted_afresh(body_cache):
    """A track started 1 m from the person: no keypoint agrees, so after ``PATIENCE``
    images the start fit is run again and the track holds the person from there."""
    from kctrack.io.pose_table import PoseTable
    from kctrack.tracking.reacquire import PATIENCE
    from kctrack.tracking.sequence import track_sequence

    body = load_body(body_cache, "human")
    sim, kp, folders = fused_sequence(body, 24)
    q0 = sim.qs[0].copy()
    q0[0] += 1.0
    seq = track_sequence(
        body,
        sim.rig,
        sim.observations,
        PoseTable.from_configurations(body, [0], [q0]),
        keypoints=folders,
        keypoint_map=kp,
    )
    truth = PoseTable.from_configurations(body, range(len(sim.qs)), list(sim.qs))
    err = pose_errors(truth, seq.table).base_position
    assert seq.restarts == [PATIENCE]
    assert err[:PATIENCE].min() > 0.5  # nobody agreed: the keypoints could not pull it back
    assert err[PATIENCE:].max() < 0.02
