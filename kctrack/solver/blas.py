"""Dense linear algebra on one BLAS thread while kctrack computes (``KCTRACK_BLAS_THREADS``).

The solver's matrices are small (tens of unknowns), and a BLAS thread per
core only adds its wake-ups and contention when the cores are busy (numba,
Embree and OpenCV's threads, another process). On a 2-core AMD EPYC the
fused step of ``benchmarks/fusion.py``'s scene, called through the Python
API, took a median 13.1 / 13.8 ms with OpenBLAS's default threads and 14.2
/ 11.7 ms on one, alone on the machine; beside two busy processes 33.9 /
26.4 ms against 12.6 / 21.4 (one-off, 150 frames, two rounds each). The
command line has limited BLAS this way since it began
(``benchmarks/blas_threads.py``); :func:`one_blas_thread` does it for the
Python API's entry points too (:class:`~kctrack.tracking.tracker.Tracker`'s
steps, :func:`~kctrack.tracking.sequence.track_sequence`, the start and
size fits), and only while they run: the caller's own numpy keeps its threads.

``KCTRACK_BLAS_THREADS``: the threads to allow (default 1; 0 leaves BLAS
as it is).
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import ParamSpec, TypeVar

from kctrack.exceptions import SettingsError

P = ParamSpec("P")
R = TypeVar("R")


_CONTROLLER: list = [0, None]  # the modules imported when it was made, threadpoolctl's view


def _controller() -> object:
    """The BLAS libraries loaded, as threadpoolctl sees them (1 ms to make; a limit 20 us).

    Made again whenever modules were imported since (a module may load
    another BLAS library: Pinocchio's, a solver's), else reused.
    """
    if _CONTROLLER[1] is None or _CONTROLLER[0] != len(sys.modules):
        from threadpoolctl import ThreadpoolController

        _CONTROLLER[1] = ThreadpoolController()
        _CONTROLLER[0] = len(sys.modules)
    return _CONTROLLER[1]


def blas_thread_limit() -> int | None:
    """``KCTRACK_BLAS_THREADS`` (default 1); None for no limit (0)."""
    text = os.environ.get("KCTRACK_BLAS_THREADS", "1")
    if not text.strip().isdigit():
        raise SettingsError(f"KCTRACK_BLAS_THREADS must be a whole number >= 0, got {text!r}")
    n = int(text)
    return n if n > 0 else None


@contextmanager
def limited_blas() -> Iterator[None]:
    """BLAS on :func:`blas_thread_limit` threads inside the block, as it was after."""
    n = blas_thread_limit()
    if n is None:
        yield
        return
    with _controller().limit(limits=n, user_api="blas"):  # type: ignore[attr-defined]
        yield


def one_blas_thread(function: Callable[P, R]) -> Callable[P, R]:
    """``function`` run inside :func:`limited_blas`."""

    @functools.wraps(function)
    def limited(*args: P.args, **kwargs: P.kwargs) -> R:
        with limited_blas():
            return function(*args, **kwargs)

    return limited
