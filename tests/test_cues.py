"""The tracker's cues (kctrack.tracking.cues): a registered cue is fed and reported by name."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest
from conftest import fused_sequence, load_body

from kctrack.tracking import cues
from kctrack.tracking.cues import KeypointCue
from kctrack.tracking.tracker import Tracker


class SecondDetector(KeypointCue):
    """A second detector's keypoints as a cue of its own: one class and one registry line."""

    name = "second_detector"

    @classmethod
    def from_resources(cls, body, rig, packed_rig, options, resources: Mapping[str, object]):
        kp = resources.get("second_detector")
        return None if kp is None else cls(body, rig, packed_rig, kp, options)


def _track(tracker: Tracker, sim, detections, name: str | None, frames: int) -> list:
    obs, out = sim.observations, []
    for f in range(frames):
        rows = obs.rows(f)
        pixels = (obs.uv[rows], obs.duv[rows], obs.camera[rows], obs.weight[rows])
        inputs = {name: detections(f + 1)} if name else None
        kp = detections(f + 1) if name is None else None
        out.append(tracker.step(f, *pixels, keypoints=kp, inputs=inputs))
    return out


def test_a_registered_cue_is_fed_by_name_and_fuses_as_the_keypoints_do(body_cache, monkeypatch):
    """The same detections through the keypoint cue and through a cue registered beside it.

    The registered cue is built from its own resource, fed its own input, pins and
    reports by its own name, and gives the same track.
    """
    body = load_body(body_cache, "human")
    sim, kp, folders = fused_sequence(body, 6)
    monkeypatch.setitem(cues.CUES, "second_detector", SecondDetector)
    builtin = Tracker(body, sim.rig, sim.qs[0], keypoints=kp)
    registered = Tracker(body, sim.rig, sim.qs[0], resources={"second_detector": kp})
    assert [c.name for c in registered.cues] == ["second_detector"]
    a = _track(builtin, sim, folders.detections, None, 6)
    b = _track(registered, sim, folders.detections, "second_detector", 6)
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_allclose(rb.q, ra.q, atol=1e-9)
        assert list(rb.cues) == ["second_detector"] and list(ra.cues) == ["keypoints"]
        np.testing.assert_allclose(rb.cues["second_detector"].residual, ra.keypoint_residuals)
    assert len(b[-1].keypoint_residuals) == 0  # the keypoint cue's own fields stay its own


def test_an_input_without_its_cue_is_refused(body_cache):
    body = load_body(body_cache, "human")
    sim, kp, folders = fused_sequence(body, 2)
    tracker = Tracker(body, sim.rig, sim.qs[0])
    obs = sim.observations
    rows = obs.rows(0)
    with pytest.raises(ValueError, match="keypoints given, but the tracker has no such cue"):
        tracker.step(
            0, obs.uv[rows], obs.duv[rows], obs.camera[rows], keypoints=folders.detections(1)
        )


def test_a_cue_of_a_stage_the_tracker_does_not_know_is_refused(body_cache, monkeypatch):
    from kctrack.exceptions import SettingsError

    class Rates(SecondDetector):
        name, stage = "second_detector", "motion"

    body = load_body(body_cache, "human")
    sim, kp, _ = fused_sequence(body, 1)
    monkeypatch.setitem(cues.CUES, "second_detector", Rates)
    with pytest.raises(SettingsError, match="stage 'motion' is not supported"):
        Tracker(body, sim.rig, sim.qs[0], resources={"second_detector": kp})
