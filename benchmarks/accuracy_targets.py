"""Accuracy figures of issue 3, each measured through the contract (`kctrack simulate` + `track`).

For every case a sequence is simulated with ``kctrack simulate``, tracked
with ``kctrack track`` and compared with the truth. The linear
(non-iterative) estimator runs on the same data as the alternative.

    python benchmarks/accuracy_targets.py [--out DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
from pathlib import Path

import numpy as np

from kctrack import Body, read_pose_csv
from kctrack.cli import main as kctrack
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors

CASES = [
    # name, body, simulate options, frames, methods
    ("exact, 3 cameras, 30 fps", "erd_human", [], 40, ["iterative", "linear"]),
    ("exact, linear at 240 fps", "erd_human", ["--fps", "240"], 40, ["iterative", "linear"]),
    ("noise 0.5 px", "erd_human", ["--noise", "0.5"], 30, ["iterative", "linear"]),
    (
        "5% junk +-20 px on 0.3 px noise",
        "erd_human",
        ["--noise", "0.3", "--outliers", "0.05"],
        30,
        ["iterative", "linear"],
    ),
    (
        "5 cameras, k1 = -0.15",
        "erd_human",
        ["--n-cameras", "5", "--distortion", "-0.15", "0", "0", "0"],
        40,
        ["iterative"],
    ),
    ("panda, fixed base", "panda", ["--distance", "2.0"], 40, ["iterative", "linear"]),
    (
        "joints pushed against limits",
        "erd_human",
        ["--amplitude", "0.5", "--limit-push", "0.6"],
        40,
        ["iterative", "linear"],
    ),
]


def run_case(
    tmp: Path,
    name: str,
    body_name: str,
    extra: list[str],
    frames: int,
    methods: list[str],
    seed: int = 1,
) -> None:
    fixed = ["--fixed-base"] if body_name == "panda" else []
    seq = tmp / name.replace(" ", "_").replace(",", "").replace("%", "pc").replace("+-", "")
    with contextlib.redirect_stdout(io.StringIO()):
        assert (
            kctrack(
                [
                    "simulate",
                    "--urdf",
                    body_name,
                    *fixed,
                    "--out",
                    str(seq),
                    "--frames",
                    str(frames),
                    "--seed",
                    str(seed),
                    *extra,
                ]
            )
            == 0
        )
    body = Body.from_urdf(body_urdf(body_name), fixed_base=bool(fixed))
    truth = read_pose_csv(seq / "truth.csv", body)
    lo, hi = body.model.lowerPositionLimit, body.model.upperPositionLimit
    line = [f"{name:<34}"]
    for method in methods:
        out = seq / f"poses_{method}.csv"
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            assert (
                kctrack(
                    [
                        "track",
                        "--urdf",
                        body_name,
                        *fixed,
                        "--cameras",
                        str(seq / "calibration.toml"),
                        "--observations",
                        str(seq / "observations.npz"),
                        "--initial",
                        str(seq / "start.csv"),
                        "--out",
                        str(out),
                        "--method",
                        method,
                        "--quiet",
                    ]
                )
                == 0
            )
        est = read_pose_csv(out, body)
        err = pose_errors(truth, est)
        beyond = 0.0
        on_limit = 0
        for r in range(len(est.frames)):
            q = est.configuration(body, r)
            beyond = max(beyond, float(np.max(np.maximum(lo - q, q - hi))))
            on_limit += int(np.count_nonzero(np.isclose(q, lo) | np.isclose(q, hi)))
        ms = buf.getvalue().split(" ms per frame")[0].rsplit(" ", 1)[-1]
        line.append(
            f"{method}: RMS {np.degrees(err.joint_rms):8.4f} deg, worst "
            f"{np.degrees(err.joint_worst):8.4f} deg, base {1e3 * err.base_position.max():7.4f} mm"
            f", beyond limits {max(beyond, 0.0):.1e}, at limits {on_limit}, {ms} ms/frame"
        )
    print("\n    ".join(line), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="keep the sequences here (default: a temporary folder)")
    parser.add_argument("--seed", type=int, default=1, help="seed of every simulated sequence")
    args = parser.parse_args()
    print(f"seed {args.seed}")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.out) if args.out else Path(tmp)
        for case in CASES:
            run_case(root, *case, seed=args.seed)


if __name__ == "__main__":
    main()
