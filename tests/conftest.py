from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kctrack import Body
from kctrack.data import body_urdf

BODIES = {
    "paper_chain": dict(fixed_base=False),
    "human": dict(fixed_base=False),
    "erd_human": dict(fixed_base=False),
    "panda": dict(fixed_base=True),
    "human_fixed": dict(fixed_base=True),
    "mimic_toy": dict(fixed_base=False),  # a mimic joint ordered before its parent
    "toy_continuous": dict(fixed_base=False),  # continuous, prismatic and mimic joints
}

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(autouse=True)
def _temporary_files_in_pytests_folder(tmp_path_factory, monkeypatch) -> None:
    """What the code puts in the system's temp folder (an error log, say) goes to pytest's."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path_factory.getbasetemp()))


@pytest.fixture(scope="session")
def body_cache() -> dict[str, Body]:
    return {}


def load_body(cache: dict[str, Body], name: str) -> Body:
    if name not in cache:
        local = DATA / f"{name}.urdf"
        urdf = local if local.is_file() else body_urdf(name.replace("_fixed", ""))
        cache[name] = Body.from_urdf(urdf, **BODIES[name])
    return cache[name]


@pytest.fixture(params=sorted(BODIES))
def any_body(request, body_cache) -> Body:
    return load_body(body_cache, request.param)


class DetectionFolders:
    """Simulated detections served as :class:`kctrack.io.openpose.KeypointFolders` serve them."""

    def __init__(self, detections: list) -> None:
        self._detections = detections
        self.last_frame = len(detections) - 1

    def detections(self, frame: int) -> list:
        return self._detections[frame]


def fused_sequence(body: Body, frames: int, seed: int = 4):
    """``frames`` images of the bundled human: 0.5 px displacements, COCO_17 at 3 px.

    Returns the simulation, the map on the body and the detections as folders.
    """
    import numpy as np

    from kctrack.keypoints.keypoint_map import named_map
    from kctrack.simulate.keypoints import DetectorSettings, simulate_detections
    from kctrack.simulate.sequence import SimulationSettings, simulate

    sim = simulate(body, SimulationSettings(frames=frames, noise=0.5, seed=seed))
    kmap = named_map("COCO_17", body)
    det = simulate_detections(
        body, sim.rig, sim.qs, kmap, np.random.default_rng(1), DetectorSettings(distractor=False)
    )
    return sim, kmap.on_body(body), DetectionFolders(det)


@pytest.fixture(scope="module")
def keypoint_sequence(tmp_path_factory):
    """The bundled human, 8 frames, exact displacements and exact keypoints (+ a distractor)."""
    from kctrack.keypoints.keypoint_map import named_map
    from kctrack.simulate.keypoints import DetectorSettings, simulate_detections, write_detections
    from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation

    body = Body.from_urdf(body_urdf("human"))
    out = tmp_path_factory.mktemp("kp")
    sim = simulate(body, SimulationSettings(frames=8, seed=3))
    paths = write_simulation(out, body, sim)
    kmap = named_map("COCO_133", body)
    rng = np.random.default_rng(0)
    det = simulate_detections(
        body, sim.rig, sim.qs, kmap, rng, DetectorSettings(noise=0.0, missing=0.1, junk=0.0)
    )
    write_detections(out / "pose", sim.rig, det)
    return out, paths
