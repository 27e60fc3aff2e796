"""A trial's videos for ``kctrack run``: one BGR image iterator per camera, checked."""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np

from kctrack.camera.rig import Rig
from kctrack.image_flow import IMAGE_SUFFIXES, check_size, read_frames
from kctrack.outputs import silenced_stderr
from kctrack.trial.layout import Trial, TrialError


def _frame_count(source: Path) -> int:
    """Images in a video (its container's count) or an image folder."""
    if source.is_dir():
        return sum(1 for p in source.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    with silenced_stderr():  # ffmpeg's own lines about a broken file
        capture = cv2.VideoCapture(str(source))
    opened = capture.isOpened()
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if opened else 0
    capture.release()
    if not opened or count <= 0:
        raise TrialError("cannot read as a video", source)
    return count


def open_videos(
    trial: Trial, rig: Rig, say: Callable[[str], None], same_length: bool = True
) -> tuple[list[Iterator[np.ndarray]], list[int]]:
    """One BGR-image iterator per camera and each one's image count; sizes and counts checked.

    The counts must be equal unless ``same_length`` is False (``run --sync``).
    """
    counts = {rig.cameras[k].name: _frame_count(s) for k, s in trial.videos.items()}
    if same_length and len(set(counts.values())) > 1:
        shown = ", ".join(f"{n} {c}" for n, c in counts.items())
        raise TrialError(f"the cameras' videos hold different numbers of images ({shown})")
    readers = []
    threads = max(1, (os.cpu_count() or 1) // len(rig))  # the cameras decode side by side
    for k, cam in enumerate(rig):
        source = trial.videos[k]
        frames = read_frames(source, colour=True, threads=threads)
        try:
            first = next(frames)
        except StopIteration:
            raise TrialError("no image in the video", source) from None
        if check_size(first, cam, source):
            h, w = first.shape[:2]
            cw, ch = cam.size
            say(
                f"{source.name}: {w} x {h} px against the calibration's {cw:g} x {ch:g}; used as is"
            )

        def chain(first: np.ndarray = first, rest: Iterator[np.ndarray] = frames):
            yield first
            yield from rest

        readers.append(chain())
    return readers, [counts[cam.name] for cam in rig]


def frame_rate(trial: Trial) -> tuple[float, str]:
    """The trial's frame rate and its source: its Config.toml's, else the first video's, else 30."""
    if trial.frame_rate:
        return trial.frame_rate, "Config.toml"
    source = next(iter(trial.videos.values()))
    if source.is_file():
        capture = cv2.VideoCapture(str(source))
        fps = capture.get(cv2.CAP_PROP_FPS)
        capture.release()
        if fps and 0 < fps < 1e4:
            return float(fps), f"{source.name}'s"
    return 30.0, "assumed: no Config.toml rate, image folders"


class Prefetched:
    """An image iterator read ahead by a thread of its own, ``depth`` images at most.

    Decoding does not depend on the pose, so the next images are decoded
    while the tracker works on this one. An error of the reader is raised
    where the image would have come; :meth:`close` stops the thread.
    """

    _END = object()

    def __init__(self, images: Iterator[np.ndarray], depth: int = 2) -> None:
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, args=(images,), daemon=True)
        self._thread.start()

    def _read(self, images: Iterator[np.ndarray]) -> None:
        try:
            for image in images:
                if not self._put(image):
                    return
            self._put(self._END)
        except BaseException as exc:  # noqa: BLE001 - raised in the consumer's thread
            self._put(exc)

    def _put(self, item: object) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def __iter__(self) -> Prefetched:
        return self

    def __next__(self) -> np.ndarray:
        item = self._queue.get()
        if item is self._END:
            self._queue.put(item)  # every later call ends too
            raise StopIteration
        if isinstance(item, BaseException):
            raise item
        return item

    def close(self) -> None:
        """Stop reading ahead (the thread ends within a tenth of a second)."""
        self._stop.set()
        self._thread.join()
