"""A whole synthetic sequence written as the contract's files, ready for ``kctrack track``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.io.calibration import write_calibration
from kctrack.io.observations import Observations, write_observations
from kctrack.io.pose_table import PoseTable, write_pose_csv
from kctrack.simulate.motion import smooth_motion
from kctrack.simulate.observe import observe
from kctrack.simulate.rig import body_center, ring_rig


@dataclass
class SimulationSettings:
    """What to simulate. Units: [s], [Hz], [m], [px], [rad]."""

    frames: int = 40
    fps: float = 30.0
    cameras: int = 3
    distance: float = 3.0
    size: tuple[float, float] = (640.0, 480.0)
    focal: float = 800.0
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    stride: float = 3.0
    amplitude: float = 0.35
    frequency: float = 0.4
    base_speed: float = 0.3
    base_turn: float = 0.5
    limit_push: float = 0.0
    noise: float = 0.0
    outliers: float = 0.0
    outlier_range: float = 20.0
    seed: int = 0


@dataclass
class Simulation:
    """True configurations (frames + 1, nq), the rig and the observations."""

    qs: np.ndarray
    rig: Rig
    observations: Observations


def paper_settings(frames: int, fps: float = 30.0, seed: int = 2) -> SimulationSettings:
    """The motion of the paper's experiments (section 5) for ``urdf/paper_chain.urdf``.

    Base translating and rotating, every chain joint swinging, three cameras,
    a dense pixel grid; used by the Fig. 2 and Fig. 3 examples.
    """
    return SimulationSettings(
        frames=frames,
        fps=fps,
        stride=4.0,
        seed=seed,
        amplitude=0.4,
        frequency=0.35,
        base_speed=0.3,
        base_turn=0.6,
    )


def simulate(body: Body, settings: SimulationSettings, rig: Rig | None = None) -> Simulation:
    """Simulate ``settings.frames`` frames of motion seen by ``rig`` (default: a ring).

    The ring of cameras looks at the body's centre averaged over the motion.
    Deterministic for a given ``settings.seed``.
    """
    rng = np.random.default_rng(settings.seed)
    q0 = body.neutral()
    qs = smooth_motion(
        body,
        settings.frames + 1,
        settings.fps,
        rng,
        amplitude=settings.amplitude,
        frequency=settings.frequency,
        base_speed=settings.base_speed,
        base_turn=settings.base_turn,
        q_start=q0,
        limit_push=settings.limit_push,
    )
    if rig is None:
        rig = ring_rig(
            settings.cameras,
            settings.distance,
            np.mean([body_center(body, q) for q in qs], axis=0),
            size=settings.size,
            focal=settings.focal,
            distortion=np.asarray(settings.distortion, float),
        )
    obs = observe(
        body,
        rig,
        qs,
        rng,
        stride=settings.stride,
        noise=settings.noise,
        outlier_fraction=settings.outliers,
        outlier_range=settings.outlier_range,
    )
    return Simulation(qs, rig, obs)


def write_simulation(out: str | Path, body: Body, sim: Simulation, fmt: str = "npz") -> dict:
    """Write ``calibration.toml``, ``observations.<fmt>``, ``truth.csv``, ``start.csv``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    frames = np.arange(len(sim.qs))
    truth = PoseTable.from_configurations(body, frames, list(sim.qs))
    start = PoseTable(truth.frames[:1], truth.base[:1], truth.joints[:1], periodic=truth.periodic)
    paths = {
        "calibration": out / "calibration.toml",
        "observations": out / f"observations.{fmt}",
        "truth": out / "truth.csv",
        "start": out / "start.csv",
    }
    write_calibration(paths["calibration"], sim.rig)
    write_observations(paths["observations"], sim.observations)
    write_pose_csv(paths["truth"], body, truth)
    write_pose_csv(paths["start"], body, start)
    return paths
