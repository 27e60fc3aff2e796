"""``kctrack run`` on a trial of the Pose2Sim demo's size, against ``flow`` + ``track``.

The shared static trial (4 cameras, portrait 1088 x 1920, 11 images) is
played back and forth into a ``--frames``-image trial (videos and keypoint
files), so that its size is the demo's (100 frames). Times, in the same
run, as whole processes with their peak memory (the operating system's
``ru_maxrss`` of the child):

* ``kctrack run`` (scale on the trial, init, flow in the body's box fused
  with the keypoints, every output);
* the chain a user had before: ``kctrack flow`` at its defaults on all
  cameras, then ``kctrack track``. Flow at its defaults takes seconds per
  image, so it runs on ``--flow-frames`` images per camera and its time is
  scaled to the trial's length (said in the output).

    python benchmarks/run_speed.py [--frames 100] [--flow-frames 3]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
from fusion import cpu_name  # benchmarks/, the script's folder

TRIAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "pose2sim_static_trial"


def back_and_forth(n: int, length: int) -> list[int]:
    """Image indices 0, 1, ..., n-1, n-2, ..., 0, 1, ... of the given length."""
    cycle = list(range(n)) + list(range(n - 2, 0, -1))
    return [cycle[k % len(cycle)] for k in range(length)]


def make_trial(out: Path, frames: int) -> Path:
    """A ``frames``-image copy of the shared trial, played back and forth."""
    trial = out / "trial"
    (trial / "videos").mkdir(parents=True)
    shutil.copytree(TRIAL / "calibration", trial / "calibration")
    shutil.copy(TRIAL / "Config.toml", trial / "Config.toml")
    for video in sorted((TRIAL / "videos").glob("*.mp4")):
        capture = cv2.VideoCapture(str(video))
        images = []
        while True:
            ok, image = capture.read()
            if not ok:
                break
            images.append(image)
        h, w = images[0].shape[:2]
        writer = cv2.VideoWriter(
            str(trial / "videos" / video.name), cv2.VideoWriter_fourcc(*"mp4v"), 60, (w, h)
        )
        order = back_and_forth(len(images), frames)
        for k in order:
            writer.write(images[k])
        writer.release()
    for folder in sorted((TRIAL / "pose").iterdir()):
        files = sorted(folder.glob("*.json"))
        target = trial / "pose" / folder.name
        target.mkdir(parents=True)
        for f, k in enumerate(back_and_forth(len(files) - 1, frames)):  # 11 images, 12 files
            doc = json.loads(files[k].read_text())
            (target / f"{folder.name.split('_')[0]}.{f:05d}.json").write_text(json.dumps(doc))
    return trial


#: runs a command and prints its peak memory (ru_maxrss of its own children, in kB)
PEAK = (
    "import resource, subprocess, sys; r = subprocess.run(sys.argv[1:], capture_output=True, "
    "text=True); sys.stdout.write(r.stdout); sys.stderr.write(r.stderr); "
    "print('PEAK', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(r.returncode)"
)


def timed(command: list[str]) -> tuple[float, float, str]:
    """Wall seconds, peak memory [GB] of the command alone, and what it printed."""
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", PEAK, *command], check=True, capture_output=True, text=True
    )
    seconds = time.perf_counter() - t0
    lines = out.stdout.strip().splitlines()
    return seconds, int(lines[-1].split()[1]) / 1e6, "\n".join(lines[:-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--flow-frames", type=int, default=3)
    args = parser.parse_args()
    kctrack = [sys.executable, "-m", "kctrack"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        trial = make_trial(tmp, args.frames)
        print(f"trial: 4 cameras, 1088 x 1920 (two at 1080), {args.frames} images each")
        seconds, peak, said = timed(
            [*kctrack, "run", str(trial), "--out", str(tmp / "run"), "--quiet"]
        )
        print(f"kctrack run: {seconds:.1f} s wall, peak memory {peak:.2f} GB  ({said})")
        # the old chain, on the first images of every camera
        short = tmp / "short"
        (short / "videos").mkdir(parents=True)
        for video in sorted((trial / "videos").glob("*.mp4")):
            capture = cv2.VideoCapture(str(video))
            folder = short / "videos" / video.stem
            folder.mkdir()
            for k in range(args.flow_frames + 1):
                ok, image = capture.read()
                cv2.imwrite(str(folder / f"{k:03d}.png"), image)
        calib = next((trial / "calibration").glob("*.toml"))
        names = ["cam_01", "cam_02", "cam_03", "cam_04"]
        inputs = [f"--input={n}={short / 'videos' / f'cam0{k + 1}'}" for k, n in enumerate(names)]
        flow = [*kctrack, "flow", "--cameras", str(calib), *inputs, "--out", str(short / "o.npz")]
        seconds, peak, _ = timed([*flow, "--quiet"])
        per_image = seconds / args.flow_frames
        print(
            f"kctrack flow (defaults) on {args.flow_frames} image pairs of 4 cameras: "
            f"{seconds:.1f} s, peak memory {peak:.2f} GB: {per_image:.1f} s per image, so about "
            f"{per_image * (args.frames - 1) / 60:.0f} min for the trial before track runs"
        )
        print(f"CPU: {cpu_name()}, {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
