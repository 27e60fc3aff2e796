"""Fusion on rendered video: real optical flow (OpenCV DIS) instead of simulated displacements.

The bundled human moves for ``--frames`` frames in front of 3 cameras; each
camera's images are rendered (textured body on a textured background), then
blurred (0.7 px) and given 3 grey levels of noise; ``kctrack flow`` measures
the displacements. Flow is biased and its errors are correlated, unlike the
independent noise of ``benchmarks/fusion.py``. Keypoints as there (COCO
WholeBody, 3 px, 10 % missing, 2 % junk, a distractor). Tracked from the
true start with flow only, keypoints only and both fused, at each
``--drift``; printed: joint-centre error (all frames, first and last third)
and the mean second difference of the joint centres.

    python benchmarks/fusion_video.py [--frames 90] [--drift 2e-4 5e-4 1e-3]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
from pathlib import Path

import cv2
import numpy as np

from kctrack import Body, PoseTable, TrackerOptions, track_sequence
from kctrack.association import RayCaster
from kctrack.cli import main as kctrack
from kctrack.data import bundled_urdf
from kctrack.io.observations import read_observations
from kctrack.io.openpose import KeypointFolders
from kctrack.keypoints.keypoint_map import named_map
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections, write_detections
from kctrack.simulate.render import render
from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=90)
    parser.add_argument("--drift", type=float, nargs="+", default=[TrackerOptions.drift])
    args = parser.parse_args()
    body = Body.from_urdf(bundled_urdf("human"))
    sim = simulate(
        body, SimulationSettings(frames=args.frames, stride=50.0, seed=1, amplitude=0.25)
    )
    caster = RayCaster(body)
    rng = np.random.default_rng(0)
    kmap = named_map("COCO_133", body)
    kp = kmap.on_body(body)
    with tempfile.TemporaryDirectory() as tmp:
        seq = Path(tmp)
        paths = write_simulation(seq, body, sim)
        inputs = []
        for k, cam in enumerate(sim.rig):
            folder = seq / "images" / cam.name
            folder.mkdir(parents=True)
            for f, q in enumerate(sim.qs):
                image = cv2.GaussianBlur(
                    render(caster, body, q, sim.rig, k).astype(float), (0, 0), 0.7
                )
                image += rng.normal(0.0, 3.0, image.shape)
                cv2.imwrite(str(folder / f"{f:04d}.png"), np.clip(image, 0, 255).astype(np.uint8))
            inputs += ["--input", f"{cam.name}={folder}"]
        flow = [
            "flow",
            "--cameras",
            str(paths["calibration"]),
            *inputs,
            "--out",
            str(seq / "flow.npz"),
        ]
        with contextlib.redirect_stdout(io.StringIO()):
            assert kctrack([*flow, "--quiet"]) == 0
        det = simulate_detections(
            body, sim.rig, sim.qs, kmap, np.random.default_rng(1), DetectorSettings()
        )
        folders = KeypointFolders.open(write_detections(seq / "pose", sim.rig, det), sim.rig)
        obs = read_observations(seq / "flow.npz", sim.rig)
        truth = PoseTable.from_configurations(body, range(len(sim.qs)), list(sim.qs))
        start = PoseTable(
            truth.frames[:1], truth.base[:1], truth.joints[:1], periodic=truth.periodic
        )
        true_c = np.array([kp.world_points(body, q) for q in sim.qs])
        print(f"bundled human, {args.frames} frames, DIS flow on rendered, blurred, noisy images")
        runs = [("flow only", obs, None, TrackerOptions()),
                ("keypoints only", None, folders, TrackerOptions(motion_prior=0.0))]  # fmt: skip
        runs += [(f"fused, drift {d:g}", obs, folders, TrackerOptions(drift=d)) for d in args.drift]
        for name, o, f, opts in runs:
            s = track_sequence(
                body, sim.rig, o, start, opts, keypoints=f, keypoint_map=kp if f else None
            )
            c = np.array(
                [
                    kp.world_points(body, s.table.configuration(body, r))
                    for r in range(len(s.table.frames))
                ]
            )
            n = min(len(c), len(true_c))
            e = np.linalg.norm(c[:n] - true_c[:n], axis=2).mean(axis=1) * 1e3
            k = n // 3
            jitter = np.linalg.norm(np.diff(c, 2, axis=0), axis=2).mean() * 1e3
            thirds = f"first third {e[:k].mean():5.2f}, last third {e[-k:].mean():5.2f}"
            print(
                f"  {name:>18}: joint centres {e.mean():5.2f} mm ({thirds}), "
                f"second difference {jitter:5.2f} mm"
            )
        truth_jitter = np.linalg.norm(np.diff(true_c, 2, axis=0), axis=2).mean() * 1e3
        print(f"  truth's second difference {truth_jitter:.2f} mm")


if __name__ == "__main__":
    main()
