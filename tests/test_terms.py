"""The solver's terms (kctrack.solver.terms): Jacobians against manifold finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_body

from kctrack.motion.fused_kernels import PackedRig
from kctrack.simulate.rig import ring_rig
from kctrack.solver.configuration import Configuration
from kctrack.solver.terms import KeypointTerm

H_FD = 1e-6


@pytest.mark.parametrize("name", ["human", "panda"])
def test_keypoint_term_jacobian_matches_finite_differences_on_the_manifold(body_cache, name):
    body = load_body(body_cache, name)
    rng = np.random.default_rng(3)
    q = body.random_configuration(rng, 0.5)
    joints = np.arange(1, body.model.njoints)
    local = rng.normal(0, 0.1, (len(joints), 3))
    rig = ring_rig(3, 4.0, np.zeros(3), height=0.5, distortion=np.array([-0.1, 0.02, 1e-3, -1e-3]))
    cams = np.arange(len(joints)) % len(rig)
    # targets a few pixels off the projections, so the residuals are not zero
    x0 = Configuration(body, q, parts=False, joints=np.unique(joints))
    term = KeypointTerm(
        joints,
        local,
        cams,
        np.zeros((len(joints), 2)),
        np.ones(len(joints)),
        PackedRig.from_rig(rig),
        "none",
        np.inf,
        1.0,
    )
    term.target = -term.evaluate(x0).points.residual + rng.normal(0, 3, (len(joints), 2))
    state = term.evaluate(x0)
    H, g = term.normal_equations(state)

    def residuals(qq):
        return term.evaluate(Configuration(body, qq, False, np.unique(joints))).points.residual

    J = np.empty((2 * len(joints), body.nv))
    for k in range(body.nv):
        e = np.zeros(body.nv)
        e[k] = H_FD
        J[:, k] = -(residuals(body.integrate(q, e)) - residuals(body.integrate(q, -e))).ravel()
    J /= 2 * H_FD
    r = state.points.residual.ravel()
    np.testing.assert_allclose(H, J.T @ J, rtol=1e-5, atol=1e-6 * np.abs(H).max())
    np.testing.assert_allclose(g, J.T @ r, rtol=1e-5, atol=1e-6 * np.abs(g).max())
