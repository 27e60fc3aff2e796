"""BLAS threads while tracking: one (kctrack's default) against one per core.

Times whole ``kctrack track`` runs on a simulated erd_human sequence (30
frames, 0.5 px noise), alternating ``KCTRACK_BLAS_THREADS=1`` and ``=0``
(no limit: OpenBLAS's own default, a thread per core), and prints each run's
ms per frame from kctrack's summary and the ratio of the medians.

    python benchmarks/blas_threads.py [--runs 5]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        seq = Path(tmp)
        kctrack = [sys.executable, "-m", "kctrack"]
        simulate = [
            "simulate",
            "--urdf",
            "erd_human",
            "--out",
            tmp,
            "--frames",
            "30",
            "--noise",
            "0.5",
        ]
        subprocess.run([*kctrack, *simulate], check=True, capture_output=True)
        files = ["--cameras", str(seq / "calibration.toml"),
                 "--observations", str(seq / "observations.npz"),
                 "--initial", str(seq / "start.csv"), "--out", str(seq / "poses.csv")]  # fmt: skip
        track = [*kctrack, "track", "--urdf", "erd_human", *files, "--quiet"]
        ms: dict[str, list[float]] = {"1": [], "0": []}
        for _ in range(args.runs):
            for threads in ms:
                env = os.environ | {"KCTRACK_BLAS_THREADS": threads}
                out = subprocess.run(track, check=True, capture_output=True, text=True, env=env)
                ms[threads].append(float(re.search(r"([\d.]+) ms per frame", out.stdout).group(1)))
    one, per_core = np.median(ms["1"]), np.median(ms["0"])
    print(f"one BLAS thread: {ms['1']} ms/frame, median {one:.1f}")
    print(f"a thread per core: {ms['0']} ms/frame, median {per_core:.1f}")
    print(f"ratio per-core / one: {per_core / one:.2f} (cores: {os.cpu_count()})")


if __name__ == "__main__":
    main()
