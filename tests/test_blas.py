"""BLAS on one thread while kctrack computes (kctrack.solver.blas), the caller's as it was after."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from kctrack.exceptions import SettingsError
from kctrack.solver.blas import limited_blas, one_blas_thread


def _threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


@pytest.fixture
def two_threads():
    with threadpool_limits(2, user_api="blas"):
        if not _threads():
            pytest.skip("no BLAS library threadpoolctl can see")
        yield


def test_one_thread_inside_and_the_callers_after(two_threads, monkeypatch):
    monkeypatch.delenv("KCTRACK_BLAS_THREADS", raising=False)
    before = _threads()

    @one_blas_thread
    def inside() -> list[int]:
        np.linalg.inv(np.eye(48) * 2.0)
        return _threads()

    assert set(inside()) == {1}
    assert _threads() == before


def test_the_environment_sets_the_limit_and_zero_leaves_blas_alone(two_threads, monkeypatch):
    before = _threads()
    monkeypatch.setenv("KCTRACK_BLAS_THREADS", "0")
    with limited_blas():
        assert _threads() == before
    monkeypatch.setenv("KCTRACK_BLAS_THREADS", "2")
    with limited_blas():
        assert set(_threads()) == {2}
    monkeypatch.setenv("KCTRACK_BLAS_THREADS", "two")
    with pytest.raises(SettingsError, match="whole number"), limited_blas():
        pass


def test_a_bad_setting_is_one_line_from_the_command_line(tmp_path, monkeypatch, capsys):
    from kctrack.cli import main

    monkeypatch.setenv("KCTRACK_BLAS_THREADS", "-1")
    out = tmp_path / "sim"
    assert main(["simulate", "--urdf", "human", "--frames", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "KCTRACK_BLAS_THREADS must be a whole number >= 0, got '-1'" in err
    assert "Traceback" not in err and not out.exists()


def test_a_tracker_step_runs_on_one_thread(two_threads, body_cache, monkeypatch):
    """Called through the Python API, not the command line: the step's algebra on one thread."""
    from conftest import load_body

    from kctrack.simulate.rig import body_center, ring_rig
    from kctrack.tracking.tracker import Tracker

    monkeypatch.delenv("KCTRACK_BLAS_THREADS", raising=False)
    body = load_body(body_cache, "human")
    q = body.neutral()
    tracker = Tracker(body, ring_rig(3, 3.0, body_center(body, q)), q)
    seen: list[list[int]] = []
    for name in ("_iterative", "_linear"):  # one of them makes the step's estimate
        method = getattr(Tracker, name)

        def spy(self, *args, method=method):  # noqa: ANN001, ANN202
            seen.append(_threads())
            return method(self, *args)

        monkeypatch.setattr(Tracker, name, spy)
    before = _threads()
    uv = np.array([[320.0, 240.0]])
    tracker.step(0, uv, np.zeros((1, 2)), np.zeros(1, int))
    assert _threads() == before
    assert seen and all(set(t) == {1} for t in seen)
