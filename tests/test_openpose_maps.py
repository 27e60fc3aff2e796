"""OpenPose JSON folders and keypoint maps: the reader, its refusals, the bundled maps."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import load_body
from keypoint_cases import rig3

from kctrack import Body
from kctrack.cli import main
from kctrack.data import body_urdf
from kctrack.exceptions import InputError
from kctrack.io.keypoint_map_toml import read_keypoint_map, write_keypoint_map
from kctrack.io.openpose import KeypointError, KeypointFolders, read_openpose_json
from kctrack.keypoints.keypoint_map import KeypointMap, named_map


def write_json(path, people):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"people": [{"pose_keypoints_2d": p} for p in people]}))


def test_openpose_reader_follows_pose2sims_layout(tmp_path, body_cache):
    rig = rig3()
    root = tmp_path / "pose"
    # Pose2Sim's names: frame = the last group of digits; cam2 has no file for frame 1
    write_json(root / "cam1_json" / "trial_cam1.00000.json", [[10, 20, 0.9, 0, 0, 0]])
    write_json(root / "cam1_json" / "trial_cam1.00001.json", [])
    write_json(
        root / "cam2_json" / "cam2_000000000000_keypoints.json",
        [[1, 2, 1, 3, 4, 0.5], [5, 6, 0.7, 7, 8, 0.2]],
    )
    write_json(root / "cam2_json" / "cam2_000000000002_keypoints.json", [[1, 2, 1]])
    folders = KeypointFolders.open(root, rig)
    assert folders.pairing is None  # names match once _json is dropped
    assert folders.frames == [0, 1, 2]
    d0 = folders.detections(0)
    assert d0[0].shape == (1, 2, 3) and d0[0][0, 1, 2] == 0.0  # c = 0: not detected
    assert d0[1].shape == (2, 2, 3)
    assert d0[2].shape[0] == 0  # cam3 has no folder: no keypoints
    assert folders.detections(1)[0].shape[0] == 0  # empty people
    assert folders.detections(1)[1].shape[0] == 0  # missing file
    assert folders.cameras_with_detections(0) == 2


def test_openpose_folders_pair_in_sorted_order_when_no_name_matches(tmp_path):
    rig = rig3()
    for k in (3, 1, 2):
        write_json(tmp_path / f"view{k}_json" / "x.00000.json", [[k, k, 1.0]])
    folders = KeypointFolders.open(tmp_path, rig)
    assert "view1_json -> cam1" in folders.pairing
    assert [d[0, 0, 0] for d in folders.detections(0)] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize(
    "text", ["{not json", json.dumps({"people": [{"pose_keypoints_2d": [1, 2]}]}), "[]"]
)
def test_malformed_openpose_file_is_refused_naming_it(tmp_path, text):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(KeypointError, match="bad.json"):
        read_openpose_json(path)


def test_track_exits_2_naming_a_malformed_keypoint_file(tmp_path, capsys):
    rig = rig3()
    from kctrack import write_calibration

    write_calibration(tmp_path / "calib.toml", rig)
    write_json(tmp_path / "pose" / "cam1_json" / "a.00000.json", [[1, 2, 1]])
    (tmp_path / "pose" / "cam1_json" / "a.00001.json").write_text("{broken")
    out = tmp_path / "poses.csv"
    code = main(
        [
            "track",
            "--urdf",
            "human",
            "--cameras",
            str(tmp_path / "calib.toml"),
            "--keypoints",
            str(tmp_path / "pose"),
            "--keypoint-map",
            "BODY_25B",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not out.exists()
    assert len(err) == 1 and "a.0000" in err[0]


def test_map_with_an_unknown_frame_is_refused_with_its_name(tmp_path, body_cache):
    body = load_body(body_cache, "human")
    kmap = KeypointMap(("LKnee",), np.array([13]), ("no_such_link",), np.zeros((1, 3)), "m.toml")
    with pytest.raises(InputError, match="no_such_link"):
        kmap.on_body(body)
    # a map written and read back is the same map
    named = named_map("HALPE_26", body)
    write_keypoint_map(tmp_path / "m.toml", named)
    back = read_keypoint_map(tmp_path / "m.toml")
    assert back.names == named.names and back.frames == named.frames
    np.testing.assert_array_equal(back.indices, named.indices)
    np.testing.assert_allclose(back.offsets, named.offsets)


@pytest.mark.parametrize("skeleton", ["HALPE_26", "BODY_25B", "BODY_25", "COCO_17", "COCO_133"])
@pytest.mark.parametrize("name", ["human", "erd_human"])
def test_bundled_maps_resolve_on_their_bodies(body_cache, name, skeleton):
    body = load_body(body_cache, name)
    kmap = named_map(skeleton, body)
    assert len(kmap) >= 17 and {"LKnee", "RWrist", "Nose"} <= set(kmap.names)
    kmap.on_body(body)


def test_mirror_pairs_pair_each_side_with_the_other():
    kmap = named_map("COCO_133", Body.from_urdf(body_urdf("human")))
    pairs = {(kmap.names[a], kmap.names[b]) for a, b in kmap.mirror_pairs}
    assert {("LHip", "RHip"), ("LHeel", "RHeel"), ("LPinky", "RPinky")} <= pairs
    assert len(pairs) == 13 and not {"Nose"} & {n for pair in pairs for n in pair}
    from kctrack.keypoints.keypoint_map import mirror_name

    names = ("left_knee", "Right_Wrist", "RIGHT_ANKLE", "knee_l", "Neck", "Lumbar")
    assert [mirror_name(n) for n in names] == [
        "right_knee",
        "Left_Wrist",
        "LEFT_ANKLE",
        "knee_r",
        None,
        None,
    ]


@pytest.mark.parametrize(
    "name, canonical",
    [("Body_with_feet", "HALPE_26"), ("whole_body", "COCO_133"), ("BODY_25B", "BODY_25B")],
)
def test_pose2sims_model_names_select_the_bundled_skeletons(name, canonical):
    from kctrack.keypoints.keypoint_map import skeleton_name

    assert skeleton_name(name) == canonical


def test_each_skeletons_keypoint_count_names_it_back():
    from kctrack.keypoints.skeletons import KEYPOINT_COUNTS, SKELETONS, skeleton_from_count

    for name, count in KEYPOINT_COUNTS.items():
        assert max(SKELETONS[name]) < count
        # 25 is BODY_25B's and BODY_25's: the count names one of those sharing it
        assert skeleton_from_count(count) in {n for n, c in KEYPOINT_COUNTS.items() if c == count}
