"""Which trial the subject's size comes from (kctrack.trial.subject)."""

from __future__ import annotations

import numpy as np
from conftest import load_body

from kctrack.fitting.scale import BodyScaling, ScaleFit
from kctrack.keypoints.keypoint_map import named_map
from kctrack.trial.subject import disagreements


def fit_of(body, factors, std):
    scaling = BodyScaling.of(body)
    kp = named_map("BODY_25B", body).on_body(body)
    n = len(scaling.names)
    return ScaleFit(scaling, np.asarray(factors), [0], 1.0, np.full(n, std), np.zeros((25, 3)), kp)


def test_segments_that_differ_beyond_their_spreads_are_named_with_both_lengths(body_cache):
    body = load_body(body_cache, "human")
    n = len(BodyScaling.of(body).names)
    own = fit_of(body, np.ones(n), 0.02)
    femur = BodyScaling.of(body).links.index("femur")
    static = np.ones(n)
    static[femur] = 0.86  # the shared static trial's femur against the moving trial's
    said = disagreements(fit_of(body, static, 0.02), own)
    assert len(said) == 1 and said[0].startswith("femur ") and "against" in said[0]
    # within their spreads, or below 5 % of the segment: they agree
    static[femur] = 0.93
    assert not disagreements(fit_of(body, static, 0.03), own)
    static[femur] = 0.96
    assert not disagreements(fit_of(body, static, 0.001), own)
