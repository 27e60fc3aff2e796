"""Overlay drawing: the person the body follows in red, anybody else faded."""

from __future__ import annotations

import numpy as np

from kctrack.trial.overlay import person_used


def test_the_person_used_is_the_one_nearest_the_drawn_body():
    rng = np.random.default_rng(0)
    projected = rng.uniform(100, 400, (12, 2))
    indices = np.arange(3, 15)
    near = np.zeros((20, 3))
    near[indices, :2] = projected + rng.normal(0, 3, (12, 2))
    near[indices, 2] = 0.8
    far = near.copy()
    far[indices, :2] += 150.0  # a bystander
    far[indices[:6], :2] = projected[:6]  # who agrees with half the body
    for people, used in ((np.stack([far, near]), 1), (np.stack([near, far]), 0)):
        assert person_used(people, projected, indices) == used
    undetected = near.copy()
    undetected[:, 2] = 0.0
    assert person_used(undetected[None], projected, indices) is None
    assert person_used(np.zeros((0, 0, 3)), projected, indices) is None
