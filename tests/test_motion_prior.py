"""The filtered constant-velocity prior: its Gauss-Newton terms, its filter, its effect."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from conftest import load_body

from kctrack import Body
from kctrack.simulate.motion import smooth_motion
from kctrack.simulate.observe import observe
from kctrack.simulate.rig import body_center, ring_rig
from kctrack.solver.manifold_gaussian import ManifoldGaussian
from kctrack.tracking.motion_prior import StepFilter
from kctrack.tracking.options import TrackerOptions
from kctrack.tracking.tracker import Tracker

H_FD = 1e-6


def test_prior_gradient_matches_finite_differences_on_the_manifold(body_cache):
    body = load_body(body_cache, "erd_human")  # free-flyer: dDifference is not the identity
    rng = np.random.default_rng(4)
    q_pred = body.random_configuration(rng)
    q = pin.integrate(body.model, q_pred, 0.2 * rng.normal(size=body.nv))
    A = rng.normal(size=(body.nv, body.nv))
    prior = ManifoldGaussian(body.model, q_pred, A @ A.T)
    H, g = prior.add_to(np.zeros((body.nv, body.nv)), np.zeros(body.nv), q)
    fd = np.empty(body.nv)
    for k in range(body.nv):
        e = np.zeros(body.nv)
        e[k] = H_FD
        plus = prior.cost(pin.integrate(body.model, q, e))
        minus = prior.cost(pin.integrate(body.model, q, -e))
        fd[k] = (plus - minus) / (2 * H_FD)
    np.testing.assert_allclose(-g, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    np.testing.assert_allclose(H, H.T)
    assert np.all(np.linalg.eigvalsh(H) > 0)


def test_step_filter_is_the_kalman_filter_of_a_random_walk():
    s, sigma, h = 0.1, 0.5, np.array([[40.0, 0.0], [0.0, 3.0]])
    filt = StepFilter(2, s)
    assert filt.prior(None, np.zeros(2)).W is None  # no noise measured yet: no prior
    filt.update(h, sigma, np.ones(2, bool))
    p = 1.0 / (1.0 / (1e4 + s**2) + np.diag(h) / sigma**2)  # the scalar recursion, per coordinate
    for _ in range(3):
        W = filt.prior(None, np.zeros(2)).W
        np.testing.assert_allclose(W, np.diag(1.0 / (p + s**2)))  # noise units
        filt.update(h, sigma, np.ones(2, bool))
        p = 1.0 / (1.0 / (p + s**2) + np.diag(h) / sigma**2)
        np.testing.assert_allclose(np.diag(filt.P), p)
    filt.update(h, sigma, np.array([True, False]))  # a pinned coordinate learns nothing
    assert np.isclose(filt.P[1, 1], p[1] + s**2)


def test_no_prior_on_exact_data_or_when_disabled():
    exact = StepFilter(3, 0.1, exact=1e-6)
    exact.update(np.eye(3), 1e-8, np.ones(3, bool))
    assert not exact.P.any() and exact.prior(None, np.zeros(3)).W is None
    disabled = StepFilter(3, 0.0)
    disabled.update(np.eye(3), 0.5, np.ones(3, bool))
    assert disabled.prior(None, np.zeros(3)).W is None


def test_prior_steadies_a_direction_the_pixels_barely_see(tmp_path):
    """The paper chain's 3-DoF joint near gimbal lock: x and z axes 0.1 deg from aligned."""
    mesh = Path(__file__).resolve().parents[1] / "urdf" / "meshes" / "unit_sphere.stl"
    text = (Path(__file__).resolve().parents[1] / "urdf" / "paper_chain.urdf").read_text()
    urdf = tmp_path / "chain.urdf"
    urdf.write_text(
        text.replace('lower="-1.5" upper="1.5"', 'lower="-1.6" upper="1.6"').replace(
            "meshes/unit_sphere.stl", str(mesh)
        )
    )
    body = Body.from_urdf(urdf)
    ix, iy, iz = (body.model.joints[body.model.getJointId(f"j1_{a}")].idx_q for a in "xyz")
    errors: dict[float, list[float]] = {0.0: [], 0.1: []}
    for seed in range(4):
        rng = np.random.default_rng(seed)
        qs = smooth_motion(body, 13, 30.0, rng, amplitude=0.3, frequency=0.5)
        qs[:, iy] = 1.569
        rig = ring_rig(3, target=body_center(body, qs[0]))
        obs = observe(body, rig, qs, rng, stride=4.0, noise=0.5)
        for std in errors:
            tracker = Tracker(body, rig, qs[0], TrackerOptions(motion_prior=std))
            last = qs[0]
            for f in range(len(qs) - 1):
                rows = obs.rows(f)
                q = tracker.step(f, obs.uv[rows], obs.duv[rows], obs.camera[rows]).q
                # the step of the barely seen direction x - z, against the true one
                step = (q[ix] - q[iz]) - (last[ix] - last[iz])
                errors[std].append(step - ((qs[f + 1] - qs[f])[ix] - (qs[f + 1] - qs[f])[iz]))
                last = q
    rms = {std: np.sqrt(np.mean(np.square(e))) for std, e in errors.items()}
    assert rms[0.1] < 0.75 * rms[0.0], rms
