"""``kctrack batch`` with 2 Dask workers against the same trials one after another.

A session of 2 participants, each with a static trial and ``--trials``
others, every trial the shared static trial's first ``--frames`` images
(4 HD cameras). Times whole ``kctrack batch --force`` runs, alternating
``--workers 1`` (one trial after another) and ``--workers 2``, and prints
the ratio of their medians.

    python benchmarks/batch_speed.py [--frames 11] [--trials 1] [--runs 2]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from session_tree import TRIAL, make_session  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=11)
    parser.add_argument("--trials", type=int, default=1)
    parser.add_argument("--runs", type=int, default=2)
    args = parser.parse_args()
    if not (TRIAL / "calibration").is_dir():
        parser.error(f"{TRIAL} is not there (the shared Pose2Sim static trial)")
    with tempfile.TemporaryDirectory() as tmp:
        root = make_session(Path(tmp) / "session", 2, args.trials, args.frames)
        n = 2 * (1 + args.trials)
        print(f"session: 2 participants, {n} trials of {args.frames} images, 4 HD cameras")
        seconds: dict[int, list[float]] = {1: [], 2: []}
        for _ in range(args.runs):
            for workers in (1, 2):
                out = str(Path(tmp) / f"out{workers}")
                command = [sys.executable, "-m", "kctrack", "batch", str(root), "--out", out,
                           "--workers", str(workers), "--force"]  # fmt: skip
                t0 = time.perf_counter()
                subprocess.run(command, check=True, capture_output=True)
                seconds[workers].append(time.perf_counter() - t0)
        one, two = np.median(seconds[1]), np.median(seconds[2])
        print(f"1 worker: {[round(s, 1) for s in seconds[1]]} s, median {one:.1f}")
        print(f"2 workers: {[round(s, 1) for s in seconds[2]]} s, median {two:.1f}")
        print(f"speed-up: {one / two:.2f}")


if __name__ == "__main__":
    main()
