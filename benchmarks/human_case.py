"""The speed benchmarks' case (issue 3), defined once.

example-robot-data's 42-DoF human, 3 cameras (640x480, f = 800 px, 3 m
away), pixels every 3.2 px (about 8,000 surface pixels per frame), 30 fps,
exact displacements.
"""

from __future__ import annotations

from kctrack import Body
from kctrack.data import body_urdf
from kctrack.simulate.sequence import Simulation, SimulationSettings, simulate


def human_case(frames: int) -> tuple[Body, Simulation]:
    """The body and a simulated sequence of ``frames`` frames (seed 0)."""
    body = Body.from_urdf(body_urdf("erd_human"))
    return body, simulate(body, SimulationSettings(frames=frames, stride=3.2, seed=0))
