"""Smooth synthetic motion of a body within its joint limits."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from kctrack.body.body import Body


def smooth_motion(
    body: Body,
    n_frames: int,
    fps: float,
    rng: np.random.Generator,
    amplitude: float = 0.35,
    frequency: float = 0.4,
    base_speed: float = 0.3,
    base_turn: float = 0.5,
    q_start: np.ndarray | None = None,
    limit_push: float = 0.0,
) -> np.ndarray:
    """Configurations ``(n_frames, nq)`` of a smooth, seeded motion.

    Every bounded joint follows ``centre + amplitude * half_range * s(t)``
    with ``s`` a sum of two sinusoids of random phase around ``frequency``
    [Hz], normalised to stay in [-1, 1], and ``centre`` the start value moved
    just far enough from the limits, so joints never leave them.
    ``limit_push`` > 0 scales the swing by ``1 + limit_push`` beyond that
    room and clips it, so joints whose start value lies near a limit (or
    with ``amplitude`` 1, every joint) are held against their limits for a
    while. The free base translates
    at about ``base_speed`` [m/s] peak and turns at about ``base_turn`` [rad/s].
    """
    if n_frames < 1 or fps <= 0:
        raise ValueError("n_frames must be >= 1 and fps > 0")
    t = np.arange(n_frames) / fps
    q0 = body.neutral() if q_start is None else np.asarray(q_start, float)

    def wave(count: int) -> np.ndarray:
        f = frequency * rng.uniform(0.6, 1.4, (count, 2))
        phase = rng.uniform(0, 2 * np.pi, (count, 2))
        s = np.sin(2 * np.pi * f[:, :1] * t + phase[:, :1]) + 0.5 * np.sin(
            2 * np.pi * f[:, 1:] * t + phase[:, 1:]
        )
        return s / 1.5

    coords = body.coordinates
    s = wave(len(coords))
    qs = np.repeat(q0[None, :], n_frames, axis=0)
    values0 = body.joint_values(q0)
    for k, c in enumerate(coords):
        limits = body.limited_range(c)
        if limits is not None:
            lo, hi = limits
            half = 0.5 * (hi - lo)
            room = min(amplitude * half, half)
            swing = (1.0 + limit_push) * room
            centre = np.clip(values0[k], lo + room, hi - room)
            values = np.clip(centre + swing * s[k], lo, hi)
        else:
            values = values0[k] + amplitude * s[k]
        for f in range(n_frames):
            if c.kind == "angle":
                qs[f, c.idx_q : c.idx_q + 2] = np.cos(values[f]), np.sin(values[f])
            else:
                qs[f, c.idx_q] = values[f]
    if not body.fixed_base:
        lin = wave(3) * base_speed / (2 * np.pi * frequency)
        rot = wave(3) * base_turn / (2 * np.pi * frequency)
        M0 = pin.XYZQUATToSE3(q0[:7])
        for f in range(n_frames):
            M = M0 * pin.SE3(pin.exp3(rot[:, f] - rot[:, 0]), lin[:, f] - lin[:, 0])
            qs[f, :7] = pin.SE3ToXYZQUAT(M)
    for q in qs:
        body.enforce_mimic(q)
    return qs
