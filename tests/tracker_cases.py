"""Tracker test helpers: a displacement-only track of a simulated sequence, joint errors."""

from __future__ import annotations

import numpy as np

from kctrack.tracking.tracker import Tracker


def run(body, sim, options=None, frames=None):
    tracker = Tracker(body, sim.rig, sim.qs[0], options)
    obs = sim.observations
    out = []
    for f in range(frames or len(sim.qs) - 1):
        rows = obs.rows(f)
        out.append(tracker.step(f, obs.uv[rows], obs.duv[rows], obs.camera[rows], obs.weight[rows]))
    return out


def joint_error_deg(body, q, q_true):
    return np.degrees(np.abs(body.joint_values(q) - body.joint_values(q_true)))
