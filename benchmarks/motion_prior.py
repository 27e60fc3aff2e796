"""The filtered motion prior against the paper's estimator alone (``--motion-prior 0``).

Sequences made without kctrack (``tests/independent_sequence.py``: yourdfpy
kinematics, trimesh rays, OpenCV cameras with distortion) of
example-robot-data's human, 0.5 px noise on the displacements, 30 frames at
30 fps: every joint swinging by 0.1 of its range (everyday motion) and by
0.35 of it (wide swings that pass the shoulders near gimbal lock). Each is
tracked through ``kctrack track`` with and without the prior.

    python benchmarks/motion_prior.py [--frames 30] [--seed 1] [--plot PNG]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from independent_sequence import read_poses, write_sequence  # noqa: E402

from kctrack.body.packages import example_robot_data_share  # noqa: E402
from kctrack.cli import main as kctrack  # noqa: E402
from kctrack.plots import plt, save_figure  # noqa: E402


def joint_errors(model, out: Path) -> np.ndarray:
    """Absolute joint errors (J, F) [deg] of ``out/poses.csv`` against ``out/truth.csv``."""
    est, truth = read_poses(out / "poses.csv"), read_poses(out / "truth.csv")
    e = np.array([est[j] - truth[j] for j in model.joints])
    return np.degrees(np.abs((e + np.pi) % (2 * np.pi) - np.pi))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--plot", help="write each frame's worst joint error as a PNG")
    args = parser.parse_args()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4), sharey=True)
    share = example_robot_data_share()
    urdf = share / "example-robot-data" / "robots" / "human_description" / "robots" / "human.urdf"
    for ax, amplitude in zip(axes, (0.1, 0.35), strict=True):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp)
            model = write_sequence(
                urdf, out, args.frames, 3, args.seed, amplitude=amplitude, noise=0.5
            )
            print(f"joints swinging by {amplitude} of their range, 0.5 px noise:")
            for prior in ("0", None):
                extra = [] if prior is None else ["--motion-prior", prior]
                with contextlib.redirect_stdout(io.StringIO()):
                    code = kctrack(
                        ["track", "--urdf", str(urdf), "--cameras", str(out / "calibration.toml"),
                         "--observations", str(out / "observations.csv"),
                         "--initial", str(out / "start.csv"), "--out", str(out / "poses.csv"),
                         "--quiet", *extra]
                    )  # fmt: skip
                if code != 0:
                    raise SystemExit(f"kctrack track failed ({code})")
                e = joint_errors(model, out)
                label = "without the prior (--motion-prior 0)" if prior else "with it (default)"
                joint, frame = np.unravel_index(np.argmax(e), e.shape)
                print(
                    f"    {label:38s} RMS {np.sqrt(np.mean(e**2)):.3f} deg, "
                    f"worst {e.max():.2f} deg ({model.joints[joint]}, frame {frame})"
                )
                frames = np.arange(1, e.shape[1])  # frame 0 is the given start
                style = dict(color="0.65", lw=3.0) if prior else dict(color="C0", lw=1.2)
                ax.plot(frames, e.max(axis=0)[1:], label=label, **style)
            ax.set(title=f"joints swinging by {amplitude} of their range", xlabel="frame")
            ax.set_yscale("log")
    axes[0].set_ylabel("worst joint error [deg]")
    axes[1].legend()
    if args.plot:
        print(f"wrote {save_figure(fig, Path(args.plot).parent, Path(args.plot).name)}")


if __name__ == "__main__":
    main()
