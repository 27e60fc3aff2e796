"""``kctrack track`` on sequences made without kctrack (see ``independent_sequence.py``).

yourdfpy's kinematics, trimesh's ray casting and OpenCV's projection, with
distortion, unequal focal lengths and cameras named apart from their tables:
exact displacements must give the truth back through the contract's files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from independent_sequence import read_poses, write_sequence

from kctrack.body.packages import example_robot_data_share
from kctrack.cli import main

HERE = Path(__file__).resolve().parent
CASES = {  # URDF, fixed base, rig
    "toy_continuous": (HERE / "data" / "toy_continuous.urdf", False, {}),  # primitives, mimic
    "human": (HERE.parent / "urdf" / "human.urdf", False, {}),  # relative mesh paths
    # close wide-angle cameras: strong distortion, the body filling the images (at 2.0 m, since
    # the zero pose is OpenSim's, a foot shows too few pixels in one image and coasts)
    "human_close": (
        HERE.parent / "urdf" / "human.urdf",
        False,
        {"distance": 2.1, "distortion": (-0.3, 0.1, 0.0, 0.0, -0.02)},
    ),
    "panda": (None, True, {}),  # package:// meshes, fixed base
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_track_recovers_an_independently_made_sequence(tmp_path, name, capsys):
    urdf, fixed, rig = CASES[name]
    if urdf is None:
        robots = example_robot_data_share() / "example-robot-data" / "robots"
        urdf = robots / "panda_description" / "urdf" / "panda.urdf"
    model = write_sequence(urdf, tmp_path, frames=6, stride=4, seed=1, fixed_base=fixed, **rig)
    args = ["track", "--urdf", str(urdf), "--cameras", str(tmp_path / "calibration.toml"),
            "--observations", str(tmp_path / "observations.csv"),
            "--initial", str(tmp_path / "start.csv"), "--out", str(tmp_path / "poses.csv"),
            "--quiet"] + (["--fixed-base"] if fixed else [])  # fmt: skip
    assert main(args) == 0, capsys.readouterr().err
    est, truth = read_poses(tmp_path / "poses.csv"), read_poses(tmp_path / "truth.csv")
    np.testing.assert_array_equal(est["frame"], truth["frame"])
    errors = np.array([est[j] - truth[j] for j in model.joints])
    errors = np.degrees(np.abs((errors + np.pi) % (2 * np.pi) - np.pi))  # continuous joints
    assert np.sqrt(np.mean(errors**2)) < 0.01 and errors.max() < 0.05, errors.max(axis=1)
    position = np.sqrt(sum((est[f"base_{a}"] - truth[f"base_{a}"]) ** 2 for a in "xyz"))
    assert position.max() < 5e-5  # metres
    # the estimated base orientation is the true one (q and -q are the same rotation)
    quat = lambda t: np.stack([t[f"base_q{a}"] for a in "xyzw"], axis=1)  # noqa: E731
    assert np.abs(np.abs(np.sum(quat(est) * quat(truth), axis=1)) - 1.0).max() < 1e-9
