"""kctrack.tracking.low_pass: the zero-phase low-pass of the smoothed track."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_body

from kctrack.exceptions import SettingsError
from kctrack.tracking.low_pass import LowPass, _row, half_window, smoothing_weight


def middle(body) -> np.ndarray:
    """A pose with every limited coordinate in the middle of its range."""
    q = body.neutral()
    lo, hi = body.model.lowerPositionLimit, body.model.upperPositionLimit
    ok = (np.abs(lo) < 1e3) & (np.abs(hi) < 1e3)
    q[ok] = 0.5 * (lo[ok] + hi[ok])
    return body.clip(q)


def run(low_pass: LowPass, poses: list[np.ndarray], restarts=()) -> list[tuple[int, np.ndarray]]:
    out = []
    for f, q in enumerate(poses):
        out += low_pass.push(f, q, restart=f in restarts)
    return out + low_pass.flush()


@pytest.mark.parametrize(("cutoff", "fps"), [(6.0, 60.0), (6.0, 30.0), (12.0, 100.0)])
def test_the_amplitude_is_halved_at_the_cutoff(cutoff, fps):
    """Away from the ends, a sine at the cutoff comes out at half its amplitude, in phase; a
    slow one nearly whole, a fast one nearly gone."""
    lam = smoothing_weight(cutoff, fps)
    h = half_window(lam)
    kernel = _row(lam, 2 * h + 1, h)
    t = np.arange(-h, h + 1) / fps
    for hz in (cutoff, cutoff / 6, min(3 * cutoff, 0.45 * fps)):
        response = kernel @ np.cos(2 * np.pi * hz * t)  # the sine's peak at the middle
        exact = 1.0 / (1.0 + lam * (2.0 - 2.0 * np.cos(2 * np.pi * hz / fps)) ** 2)
        assert response == pytest.approx(exact, abs=2e-6)  # 1e-6 of the sine's range
        if hz == cutoff:
            assert exact == pytest.approx(0.5, abs=1e-12)
        else:
            assert exact > 0.999 if hz < cutoff else exact < 0.12
    assert kernel @ np.sin(2 * np.pi * cutoff * t) == pytest.approx(0.0, abs=1e-9)  # no lag


@pytest.mark.parametrize("name", ["paper_chain", "panda"])
def test_a_geodesic_passes_unchanged(body_cache, name):
    """A motion at constant velocity on the manifold (free flyer or fixed base) has no second
    difference in any chart along it: it comes out as it went in, in order, none lost."""
    body = load_body(body_cache, name)
    q0 = middle(body)
    # slow enough that no coordinate reaches its limits (the low-pass keeps poses within them)
    lo, hi = body.limit_gaps(q0)
    room = np.minimum(np.minimum(-lo, hi), 1.0)
    v = np.random.default_rng(0).normal(0.0, 1.0, body.nv) * np.minimum(0.004, room / 300)
    poses = [pin.integrate(body.model, q0, k * v) for k in range(80)]
    out = run(LowPass(body, 6.0, 60.0), poses)
    assert [f for f, _ in out] == list(range(80))
    for (_, q), p in zip(out, poses, strict=True):
        assert np.abs(pin.difference(body.model, p, q)).max() < 1e-9


def test_the_window_gives_the_whole_trials_solution(body_cache):
    """Each pose as the whole trial's Whittaker solution in the chart at it, to 1e-6 of the
    motion's range, though only the window around it was held."""
    body = load_body(body_cache, "paper_chain")
    rng = np.random.default_rng(1)
    steps = np.cumsum(rng.normal(0.0, 0.002, (150, body.nv)), axis=0) + rng.normal(
        0, 0.01, (150, body.nv)
    )
    q0 = middle(body)
    poses = [pin.integrate(body.model, q0, s) for s in steps]
    low_pass = LowPass(body, 6.0, 60.0)
    out = run(low_pass, poses)
    lam, n = low_pass.lam, len(poses)
    motion = np.ptp(steps, axis=0).max()
    for f, q in out:
        d = np.array([pin.difference(body.model, poses[f], p) for p in poses])
        whole = pin.integrate(body.model, poses[f], _row(lam, n, f) @ d)
        assert np.abs(pin.difference(body.model, whole, q)).max() < 1e-6 * motion


def test_nothing_is_smoothed_across_a_restart(body_cache):
    """A body fitted afresh jumps: the poses before the restart are those of their segment
    alone, and so are those after."""
    body = load_body(body_cache, "paper_chain")
    rng = np.random.default_rng(2)
    q0 = middle(body)
    jitter = [pin.integrate(body.model, q0, rng.normal(0, 0.01, body.nv)) for _ in range(60)]
    jumped = [pin.integrate(body.model, q, np.full(body.nv, 0.2)) for q in jitter[30:]]
    poses = jitter[:30] + jumped
    together = dict(run(LowPass(body, 6.0, 60.0), poses, restarts={30}))
    first = dict(run(LowPass(body, 6.0, 60.0), poses[:30]))
    second = run(LowPass(body, 6.0, 60.0), poses[30:])
    for f in range(30):
        np.testing.assert_allclose(together[f], first[f], atol=1e-12)
    for f, q in second:
        np.testing.assert_allclose(together[30 + f], q, atol=1e-12)


def test_no_cutoff_passes_poses_on_and_a_cutoff_beyond_nyquist_is_refused(body_cache):
    body = load_body(body_cache, "paper_chain")
    q = middle(body)
    assert LowPass(body, 0.0, 60.0).push(3, q)[0][0] == 3
    for bad in (30.0, 45.0, -1.0):
        with pytest.raises(SettingsError, match="between 0 and 30 Hz"):
            LowPass(body, bad, 60.0)
