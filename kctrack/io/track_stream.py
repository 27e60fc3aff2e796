"""A track's poses written as its frames come: the pose CSV, the TRC and the MOT together.

``kctrack run`` tracks long recordings; each frame's row goes to disk as soon
as it is tracked, so memory does not grow with the recording. The files are
staged by :func:`kctrack.outputs.atomic_write`: inside an
:func:`kctrack.outputs.outputs` block they appear together at its end, and
not at all if the run fails. TRC and MOT headers carry the row count: the
expected count is written first, and the headers are rewritten on close if
the track ended with another.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import IO

import numpy as np

from kctrack.body.body import Body
from kctrack.io.mot import mot_columns, mot_header, mot_rows
from kctrack.io.pose_table import PoseTable, pose_csv_header, pose_csv_rows
from kctrack.io.trc import trc_header, trc_row
from kctrack.outputs import atomic_write


class TrackWriter:
    """``poses.csv``, ``keypoints.trc`` and ``angles.mot`` in ``out``, a row per :meth:`add`.

    Args:
        out: the output folder.
        body: the tracked body.
        markers: the keypoint map's names, the TRC's markers.
        fps: frame rate [Hz].
        expected: the number of rows the headers first announce.
    """

    def __init__(
        self, out: Path, body: Body, markers: Sequence[str], fps: float, expected: int
    ) -> None:
        self.body, self.markers, self.fps, self.expected = body, list(markers), fps, expected
        self.count = 0
        self._last: PoseTable | None = None
        self._first = 0
        self._stack = ExitStack()
        self._csv = self._open(out / "poses.csv")
        self._trc = self._open(out / "keypoints.trc")
        self._mot = self._open(out / "angles.mot")
        self._mot_names: list[str] = []
        self._csv_rows = csv.writer(self._csv, lineterminator="\n")

    def _open(self, path: Path) -> IO:
        return self._stack.enter_context(atomic_write(path, "w+"))

    def __enter__(self) -> TrackWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if exc[0] is None:
                self._fix_counts()
        finally:
            self._stack.__exit__(*exc)

    def add(self, frame: int, q: np.ndarray, points: np.ndarray) -> None:
        """Image ``frame``'s pose ``q`` and its markers ``points`` (M, 3) [m, world]."""
        row = PoseTable.from_configurations(self.body, [frame], [q], like=self._last)
        if self._last is None:
            self._first = int(frame)
            self._csv_rows.writerow(pose_csv_header(self.body, row))
            self._trc.write(
                trc_header("keypoints.trc", self.markers, self.expected, self.fps, frame)
            )
            self._mot_names, _ = mot_columns(self.body, row, self.fps)
            self._mot.write(mot_header("angles", self._mot_names, self.expected))
        self._csv_rows.writerows(pose_csv_rows(row))
        self._trc.write(trc_row(frame, points, self.fps))
        self._mot.write(mot_rows(mot_columns(self.body, row, self.fps)[1]))
        self._last = row
        self.count += 1

    def _fix_counts(self) -> None:
        """Rewrite the TRC and MOT headers when the rows are not the count first announced."""
        if self.count == self.expected:
            return
        for handle, old, new in (
            (
                self._trc,
                trc_header("keypoints.trc", self.markers, self.expected, self.fps, self._first),
                trc_header("keypoints.trc", self.markers, self.count, self.fps, self._first),
            ),
            (
                self._mot,
                mot_header("angles", self._mot_names, self.expected),
                mot_header("angles", self._mot_names, self.count),
            ),
        ):
            handle.seek(0)
            text = handle.read()
            handle.seek(0)
            handle.truncate()
            handle.write(new + text[len(old) :])
