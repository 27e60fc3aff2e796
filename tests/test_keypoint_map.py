"""A keypoint map on a body (kctrack.keypoints.keypoint_map): points without hidden state."""

from __future__ import annotations

import threading

import numpy as np
from conftest import load_body

from kctrack.keypoints.keypoint_map import named_map


def test_world_points_leave_a_kinematics_data_alone(body_cache):
    body = load_body(body_cache, "human")
    kp = named_map("COCO_17", body).on_body(body)
    rng = np.random.default_rng(0)
    q1, q2 = body.random_configuration(rng), body.random_configuration(rng)
    data = body.kinematics(q1)
    before = [M.homogeneous for M in body.part_placements(data=data)]
    J = body.part_jacobians(data)
    points = kp.world_points(body, q2)
    for M, M0 in zip(body.part_placements(data=data), before, strict=True):
        np.testing.assert_array_equal(M.homogeneous, M0)
    np.testing.assert_array_equal(body.part_jacobians(data), J)
    # the same points as the body's own kinematics at q2 give
    placements = body.joint_placements(kp.joint, body.kinematics(q2))
    R = np.array([M.rotation for M in placements])
    t = np.array([M.translation for M in placements])
    np.testing.assert_allclose(points, np.einsum("kij,kj->ki", R, kp.local) + t, atol=1e-12)


def test_world_points_in_threads_at_once_are_each_their_own(body_cache):
    """Each thread computes on its own scratch data: concurrent poses do not mix."""
    body = load_body(body_cache, "human")
    kp = named_map("COCO_17", body).on_body(body)
    rng = np.random.default_rng(1)
    qs = [body.random_configuration(rng) for _ in range(4)]
    expected = [kp.world_points(body, q) for q in qs]
    out: dict[int, list[np.ndarray]] = {}

    def work(k: int) -> None:
        out[k] = [kp.world_points(body, qs[k]) for _ in range(200)]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(4):
        for p in out[k]:
            np.testing.assert_array_equal(p, expected[k])
