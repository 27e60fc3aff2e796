"""Reading ahead of a camera's images (kctrack.trial.videos.Prefetched)."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

from kctrack.trial.videos import Prefetched


def _images(n: int, fail_at: int | None = None) -> Iterator[np.ndarray]:
    for i in range(n):
        if i == fail_at:
            raise OSError("the decoder failed")
        yield np.full((4, 4), i, np.uint8)


def test_prefetched_images_come_in_order_and_end():
    ahead = Prefetched(_images(7), depth=2)
    seen = [int(image[0, 0]) for image in ahead]
    assert seen == list(range(7))
    assert next(ahead, None) is None  # ended for good
    ahead.close()


def test_a_reader_error_is_raised_where_its_image_would_come():
    ahead = Prefetched(_images(5, fail_at=3))
    assert [int(next(ahead)[0, 0]) for _ in range(3)] == [0, 1, 2]
    with pytest.raises(OSError, match="decoder failed"):
        next(ahead)
    ahead.close()


def test_close_stops_a_reader_blocked_on_a_full_queue():
    ahead = Prefetched(_images(1000), depth=1)
    next(ahead)
    time.sleep(0.05)  # the thread is now waiting for room
    ahead.close()  # joins it: returns only once the thread has stopped
    assert not ahead._thread.is_alive()
