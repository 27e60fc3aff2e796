"""Cholesky-based inverses against numpy's general inverse, and their refusals."""

from __future__ import annotations

import numpy as np
import pytest

from kctrack.solver.spd_inverse import spd_inverse, spd_inverse_diagonal


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_inverse_and_its_diagonal_match_numpy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(48, 120)) * rng.uniform(1e-3, 1e3, size=(48, 1))  # mixed units
    H = A @ A.T
    reference = np.linalg.inv(H)
    inverse = spd_inverse(H)
    np.testing.assert_array_equal(inverse, inverse.T)
    np.testing.assert_allclose(inverse @ H, np.eye(48), atol=1e-8)
    np.testing.assert_allclose(spd_inverse_diagonal(H), np.diag(reference), rtol=1e-9)


@pytest.mark.parametrize(
    "matrix",
    [
        np.diag([1.0, 0.0, 2.0]),  # singular
        np.diag([1.0, -1.0, 2.0]),  # indefinite
        np.array([[1.0, 2.0], [2.0, 1.0]]),  # symmetric, eigenvalue -1
        np.array([[1.0, np.nan], [np.nan, 1.0]]),
    ],
)
def test_not_positive_definite_gives_none(matrix: np.ndarray) -> None:
    assert spd_inverse(matrix) is None
    assert spd_inverse_diagonal(matrix) is None


def test_empty_matrix() -> None:
    assert spd_inverse(np.zeros((0, 0))).shape == (0, 0)
    assert spd_inverse_diagonal(np.zeros((0, 0))).shape == (0,)
