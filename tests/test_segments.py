"""A body's segment groups (kctrack.fitting.segments): what each factor moves, differentiated."""

from __future__ import annotations

import numpy as np
import pytest

from kctrack.fitting.segments import BodyScaling, ScaleError


def _points(scaling: BodyScaling, body, joint, local, delta, q, s):  # noqa: ANN001, ANN202
    """World points ``oM_j (f_j(s) p + delta)`` on a copy placed at ``s``."""
    placed = scaling.scaled(body, s)
    f = scaling.link_factors(s)[joint]
    data = placed.scratch(q)
    oMi = placed.joint_placements(joint, data)
    return np.array([M.act(f_k * p + d) for M, f_k, p, d in zip(oMi, f, local, delta, strict=True)])


def test_point_jacobian_matches_central_differences_of_the_log_factors(any_body):
    """Floating and fixed bases, mimic and prismatic joints: every body the tests load."""
    body = any_body
    try:
        scaling = BodyScaling.of(body)
    except ScaleError:
        pytest.skip("no segment to scale")
    rng = np.random.default_rng(2)
    q = body.random_configuration(rng)
    joint = rng.integers(1, body.model.njoints, 12)
    local, delta = rng.normal(0, 0.1, (12, 3)), rng.normal(0, 0.02, (12, 3))
    log_s = rng.normal(0.0, 0.1, len(scaling.names))
    s = np.exp(log_s)
    placed = scaling.scaled(body, s)
    J = scaling.point_jacobian(placed, placed.kinematics(q), joint, local, s)
    h = 1e-6
    fd = np.empty_like(J)
    for g in range(len(s)):
        e = np.zeros(len(s))
        e[g] = h
        plus = _points(scaling, body, joint, local, delta, q, np.exp(log_s + e))
        minus = _points(scaling, body, joint, local, delta, q, np.exp(log_s - e))
        fd[:, :, g] = (plus - minus) / (2 * h)
    assert np.abs(fd).max() > 1e-2  # the factors move the points
    np.testing.assert_allclose(J, fd, atol=1e-8)
