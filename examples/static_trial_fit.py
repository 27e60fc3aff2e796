"""Scale and start pose on a real static trial, checked against Pose2Sim's own triangulation.

The shared Pose2Sim static trial (4 cameras, BODY_25B detections): ``kctrack
scale`` fits the bundled human's segment lengths to the man, ``kctrack init``
his pose in the first image. Printed: the 3D distance of the fitted model's
keypoints to Pose2Sim's TRC markers, and per camera the median distance from the
detections to the fitted model's keypoints, and to Pose2Sim's triangulated
TRC markers projected through the same calibration (the same keypoints,
image 0), and their ratio. Writes the fitted body (its meshes, filled), the
detections (red) and the model's keypoints (cyan) over each camera's first
video frame, side by side.

    python examples/static_trial_fit.py [--trial DIR] --out figures/
"""

from __future__ import annotations

import argparse
import contextlib
import io
from pathlib import Path

import cv2
import numpy as np

from kctrack import Body, read_calibration, read_pose_csv
from kctrack.cli import main as kctrack
from kctrack.io.keypoint_map_toml import load_keypoint_map
from kctrack.io.openpose import KeypointFolders

TRIAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "pose2sim_static_trial"


def read_trc(path: Path) -> dict[str, np.ndarray]:
    """Pose2Sim TRC markers of its first row, in the calibration's world (Z-up) [m]."""
    lines = path.read_text().splitlines()
    names = [n for n in lines[3].split("\t")[2:] if n]
    row = np.array(lines[5].split("\t")[2:], dtype=float).reshape(-1, 3)
    # TRC X, Y, Z = world Y, Z, X (Pose2Sim's Y-up)
    return {n: np.array([p[2], p[0], p[1]]) for n, p in zip(names, row, strict=True)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trial", type=Path, default=TRIAL)
    parser.add_argument("--out", type=Path, default=Path("static_trial_fit"))
    args = parser.parse_args()
    trial, out = args.trial, args.out
    calib = next((trial / "calibration").glob("*.toml"), None)
    if calib is None:
        parser.error(
            f"no trial at {trial}: give --trial a Pose2Sim trial folder (calibration/, pose/), "
            "for example the static trial of Pose2Sim's demo (S00_Demo_Session)"
        )
    out.mkdir(parents=True, exist_ok=True)
    common = ["--cameras", str(calib), "--keypoints", str(trial / "pose")]
    with contextlib.redirect_stderr(io.StringIO()) as log:
        assert (
            kctrack(["scale", "--urdf", "human", *common, "--out", str(out / "subject.urdf")]) == 0
        )
        assert (
            kctrack(
                [
                    "init",
                    "--urdf",
                    str(out / "subject.urdf"),
                    *common,
                    "--frame",
                    "0",
                    "--out",
                    str(out / "start.csv"),
                ]
            )
            == 0
        )
    print(log.getvalue().strip())
    body = Body.from_urdf(out / "subject.urdf")
    rig = read_calibration(calib)
    kp = load_keypoint_map("BODY_25B", body).on_body(body)
    q = read_pose_csv(out / "start.csv", body).configuration(body, 0)
    model_pts = kp.world_points(body, q)
    trc = read_trc(next((trial / "pose-3d").glob("*_0-12.trc")))
    shared = [k for k, n in enumerate(kp.map.names) if n in trc]
    trc_pts = np.array([trc[kp.map.names[k]] for k in shared])
    apart = np.linalg.norm(model_pts[shared] - trc_pts, axis=1) * 1e3
    print(
        f"fitted model's keypoints to Pose2Sim's TRC markers in 3D ({len(shared)} shared): "
        f"median {np.median(apart):.1f} mm, largest {apart.max():.1f} mm "
        f"({kp.map.names[shared[int(np.argmax(apart))]]})"
    )
    detections = KeypointFolders.open(trial / "pose", rig).detections(0)
    videos = sorted((trial / "videos").glob("*.mp4"))
    ratios, tiles = [], []
    for c, cam in enumerate(rig):
        person = kp.select(detections[c])[0]
        seen = np.array([k for k in shared if person[k, 2] > 0])
        uv_model = cam.project(model_pts)
        uv_trc = cam.project(trc_pts)
        rows = [shared.index(k) for k in seen]
        d_model = np.median(np.linalg.norm(uv_model[seen] - person[seen, :2], axis=1))
        d_trc = np.median(np.linalg.norm(uv_trc[rows] - person[seen, :2], axis=1))
        ratios.append(d_model / d_trc)
        print(
            f"{cam.name}: detections to the fitted model {d_model:5.1f} px, to Pose2Sim's TRC "
            f"{d_trc:5.1f} px, ratio {d_model / d_trc:.2f}"
        )
        ok, image = cv2.VideoCapture(str(videos[c])).read()
        if not ok:
            raise SystemExit(f"cannot read {videos[c]}")
        overlay = image.copy()
        for part, M in zip(body.parts, body.part_placements(q), strict=True):
            world = part.mesh.vertices @ M.rotation.T + M.translation
            uv = cam.project(world)
            for tri in part.mesh.faces:
                cv2.fillConvexPoly(overlay, np.round(uv[tri]).astype(np.int32), (80, 200, 255))
        image = cv2.addWeighted(overlay, 0.45, image, 0.55, 0)
        for (u, v), colour in [(p, (0, 0, 255)) for p in person[seen, :2]] + [
            (p, (255, 255, 0)) for p in uv_model[seen]
        ]:
            cv2.circle(image, (int(round(u)), int(round(v))), 7, colour, 2)
        tiles.append(cv2.resize(image, (360, int(360 * image.shape[0] / image.shape[1]))))
    print(
        f"median ratio over cameras {np.median(ratios):.2f} (red: detections, cyan: fitted model)"
    )
    height = min(t.shape[0] for t in tiles)
    path = out / "static_trial_fit.png"
    cv2.imwrite(str(path), np.hstack([t[:height] for t in tiles]))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
