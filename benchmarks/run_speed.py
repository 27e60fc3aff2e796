"""``kctrack run`` on the shared balancing trial: wall time, peak memory and where it goes.

The trial as a user runs it (4 cameras, portrait 1080/1088 x 1920, 100
images, scaled on itself), as whole processes in turn in the same run:

* the default: Lucas-Kanade at the body's kept pixels, overlays drawn and
  encoded in worker threads at half size;
* ``--flow dis``: DIS dense flow over the body's box, as before;
* ``--no-overlays``.

Each line gives the wall time and the peak memory of the process
(``ru_maxrss`` of the child). Then the default run once more under
``cProfile``: the main thread's time by stage (the cameras' decoding and
displacements run in worker threads, seen here as the frame loop's wait
for them).

    python benchmarks/run_speed.py [--trial DIR] [--repeat 1]
"""

from __future__ import annotations

import argparse
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fusion import cpu_name  # benchmarks/, the script's folder

TRIAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "pose2sim_balancing_trial"

#: runs a command and prints its peak memory (ru_maxrss of its own children, in kB)
PEAK = (
    "import resource, subprocess, sys; r = subprocess.run(sys.argv[1:], capture_output=True, "
    "text=True); sys.stdout.write(r.stdout); sys.stderr.write(r.stderr); "
    "print('PEAK', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(r.returncode)"
)

#: stages of the main thread: (label, function name, file name)
STAGES = [
    ("imports (Python modules, wherever imported)", "_find_and_load", "_bootstrap>"),
    ("the run after the command's start", "run_trial", "run.py"),
    ("size fit", "fit_subject", "subject.py"),
    ("start pose", "fit_start_pose", "start_pose.py"),
    ("frame loop, in all", "track_frames", "frames.py"),
    ("  waiting for the camera workers (decode, displacements)", "result", "_base.py"),
    ("  tracker steps", "step", "sequence.py"),
    ("  overlay geometry", "body_shapes", "overlay.py"),
    ("report.png", "plot_track_report", "plots.py"),
    ("viewer.html", "write_viewer", "viewer.py"),
    ("body.bvh", "write_bvh", "bvh.py"),
]


def timed(command: list[str]) -> tuple[float, float]:
    """Wall seconds and peak memory [GB] of the command alone."""
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", PEAK, *command], check=True, capture_output=True, text=True
    )
    seconds = time.perf_counter() - t0
    return seconds, int(out.stdout.strip().splitlines()[-1].split()[1]) / 1e6


def split(profile: Path) -> list[tuple[str, float]]:
    """Cumulative seconds of :data:`STAGES` in a cProfile file."""
    stats = pstats.Stats(str(profile)).stats  # type: ignore[attr-defined]
    out = []
    for label, name, file in STAGES:
        seconds = sum(v[3] for (f, _, n), v in stats.items() if n == name and f.endswith(file))
        out.append((label, seconds))
    return out


def main() -> None:
    """Time the three runs in turn, then profile the default."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trial", type=Path, default=TRIAL)
    parser.add_argument("--repeat", type=int, default=1, help="rounds of the three runs")
    args = parser.parse_args()
    if not (args.trial / "videos").is_dir():
        parser.error(f"{args.trial} is not a trial folder (the shared balancing trial)")
    kctrack = [sys.executable, "-m", "kctrack", "run", str(args.trial), "--quiet"]
    variants = {
        "default (Lucas-Kanade, overlays in threads)": [],
        "--flow dis (DIS dense flow, as before)": ["--flow", "dis"],
        "--no-overlays": ["--no-overlays"],
    }
    print(f"# {args.trial.name}; CPU: {cpu_name()}, {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        times: dict[str, list[tuple[float, float]]] = {v: [] for v in variants}
        for r in range(args.repeat):
            for label, extra in variants.items():
                out = Path(tmp) / f"{len(times[label])}-{r}-{abs(hash(label))}"
                times[label].append(timed([*kctrack, "--out", str(out), *extra]))
        base = min(s for s, _ in times[next(iter(variants))])
        for label, runs in times.items():
            seconds, peak = min(s for s, _ in runs), max(p for _, p in runs)
            print(f"{label:>45}: {seconds:5.1f} s wall, {peak:.2f} GB peak, {seconds / base:.2f}x")
        profile = Path(tmp) / "run.prof"
        subprocess.run(
            [sys.executable, "-m", "cProfile", "-o", str(profile), *kctrack[1:],
             "--out", str(Path(tmp) / "profiled")],
            check=True, capture_output=True,
        )  # fmt: skip
        print("\nthe default run's main thread under cProfile, seconds by stage:")
        for label, seconds in split(profile):
            print(f"  {label:56s} {seconds:6.1f}")


if __name__ == "__main__":
    main()
