"""Choosing each camera's person and sides by the body (kctrack.keypoints.selection)."""

from __future__ import annotations

import numpy as np
from conftest import load_body
from keypoint_cases import rig3, sides_mixed_up, standing

from kctrack.keypoints.keypoint_map import named_map
from kctrack.keypoints.selection import select_people
from kctrack.motion.fused_kernels import PackedRig
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections


def test_the_person_who_agrees_with_the_body_is_chosen(body_cache):
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(4)
    rig = rig3()
    q = standing(body, rng, yaw=0.3)
    q[:2] = 0.0
    kmap = named_map("COCO_133", body)
    kp = kmap.on_body(body)
    det = simulate_detections(
        body, rig, q[None], kmap, rng, DetectorSettings(noise=0.0, missing=0, junk=0)
    )[0]
    assert all(len(d) == 2 for d in det)  # the distractor is in every view, in random order
    camera, index, uv, _, exchanged = select_people(
        kp, kp.world_points(body, q), PackedRig.from_rig(rig), det
    )
    truth = [
        rig.cameras[c].project(kp.world_points(body, q)[[i]])[0]
        for c, i in zip(camera, index, strict=True)
    ]
    np.testing.assert_allclose(uv, truth, atol=1e-9)
    assert set(camera) == {0, 1, 2} and not exchanged.any()


def test_left_and_right_come_back_as_the_body_has_them(body_cache):
    """Camera 0 has the legs' sides swapped, camera 1 the whole person mirrored (seen as if
    from behind): both come back as the body's sides. With 3 px of noise, only pairs that
    lie within the noise of each other may come back either way."""
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(4)
    rig = rig3()
    q = standing(body, rng, yaw=0.3)
    q[:2] = 0.0
    q[body.model.joints[body.model.getJointId("hip_flexion_r")].idx_q] = 0.5  # legs apart
    kmap = named_map("COCO_133", body)
    kp = kmap.on_body(body)
    packed = PackedRig.from_rig(rig)
    world = kp.world_points(body, q)
    for noise in (0.0, 3.0):
        settings = DetectorSettings(noise=noise, missing=0, junk=0, distractor=False)
        det = simulate_detections(body, rig, q[None], kmap, np.random.default_rng(5), settings)[0]
        camera, index, uv, _, exchanged = select_people(
            kp, world, packed, sides_mixed_up(kmap, det, legs=(0,), whole=(1,))
        )
        if noise == 0.0:  # the legs' 6 pairs in camera 0, all 13 in camera 1, none in 2
            assert exchanged.tolist() == [6, len(kmap.mirror_pairs), 0]
        truth = np.array(
            [rig.cameras[c].project(world[[i]])[0] for c, i in zip(camera, index, strict=True)]
        )
        mate = {int(a): int(b) for pair in kmap.mirror_pairs for a, b in (pair, pair[::-1])}
        apart = np.array([
            np.linalg.norm(truth[r] - rig.cameras[c].project(world[[mate[i]]])[0])
            if i in mate else np.inf
            for r, (c, i) in enumerate(zip(camera, index, strict=True))
        ])  # fmt: skip
        clear = apart > 4 * noise
        assert clear.mean() > 0.9
        err = np.linalg.norm(uv - truth, axis=1)[clear]
        assert err.max() <= 5 * noise + 1e-9  # each detection back on its own side
