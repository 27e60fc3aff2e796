"""Detections on the first camera's clock, for cameras with time offsets.

Camera ``c``'s image ``j`` shows the moment of the first camera's image
``j + offset[c]`` (contract section 8). :class:`ShiftedKeypoints` reads each
camera's detections at the first camera's images, interpolated between the
camera's own two nearest images; :func:`overlap` is where every camera has
an image.
"""

from __future__ import annotations

import numpy as np


class ShiftedKeypoints:
    """Detections on the first camera's clock: camera ``c`` read at its image ``t - offset[c]``.

    A fractional image is interpolated linearly between the camera's two
    nearest images, person by person (each person of the nearer image with
    the other image's person nearest to it; a keypoint detected in only one
    of the two is the nearer image's). ``source(c, j)`` gives camera ``c``'s
    people ``(P, K, 3)`` in its image ``j``; ``counts`` its number of images.
    """

    def __init__(
        self, source, counts: list[int], offsets: np.ndarray, shifts: np.ndarray | None = None
    ) -> None:
        self.source, self.counts, self.offsets = source, list(counts), np.asarray(offsets, float)
        #: per camera an image shift (2,) [px] taken off its keypoints (None: none)
        self.shifts = shifts
        # per camera its last two images read: the next image of the first camera's
        # interpolates between one of them and the one after
        self._recent: list[dict[int, np.ndarray]] = [{} for _ in self.counts]

    def _read(self, c: int, j: int) -> np.ndarray:
        """Camera ``c``'s people in its image ``j``, each image read once while it is needed."""
        recent = self._recent[c]
        if j not in recent:
            if len(recent) >= 2:
                del recent[max(recent, key=lambda k: abs(k - j))]  # the farthest from j
            recent[j] = self.source(c, j)
        return recent[j]

    def camera(self, c: int, t: int) -> np.ndarray:
        """Camera ``c``'s people at the first camera's image ``t`` (module doc)."""
        people = self._interpolated(c, t)
        if self.shifts is None or not people.size or not np.any(self.shifts[c]):
            return people
        out = people.copy()
        seen = out[:, :, 2] > 0
        out[seen, :2] -= self.shifts[c]
        return out

    def _interpolated(self, c: int, t: int) -> np.ndarray:
        tau = t - self.offsets[c]
        a = int(np.floor(tau + 1e-9))
        w = tau - a
        near, far = (a, a + 1) if w <= 0.5 else (a + 1, a)
        if not 0 <= near < self.counts[c]:
            return np.zeros((0, 0, 3))
        people = self._read(c, near)
        if w < 1e-9 or w > 1 - 1e-9 or not people.size or not 0 <= far < self.counts[c]:
            return people
        other = self._read(c, far)
        if not other.size:
            return people
        share = min(w, 1 - w)  # of the far image
        out = people.copy()
        for p, person in enumerate(people):
            both = (person[None, :, 2] > 0) & (other[:, :, 2] > 0)
            d = np.linalg.norm(person[None, :, :2] - other[:, :, :2], axis=2)
            score = [
                np.median(d[i][both[i]]) if both[i].any() else np.inf for i in range(len(other))
            ]
            i = int(np.argmin(score))
            if np.isfinite(score[i]):
                ok = both[i]
                out[p, ok, :2] = (1 - share) * person[ok, :2] + share * other[i, ok, :2]
        return out

    @property
    def frames(self) -> list[int]:
        """The first camera's images at which every camera has an image."""
        return list(overlap(self.counts, self.offsets))

    @property
    def last_frame(self) -> int:
        """The last of :attr:`frames` (-1 if none)."""
        frames = self.frames
        return frames[-1] if frames else -1

    def detections(self, t: int) -> list[np.ndarray]:
        """Per camera the people at the first camera's image ``t``."""
        return [self.camera(c, t) for c in range(len(self.counts))]

    def cameras_with_detections(self, t: int) -> int:
        """How many cameras see a person with a keypoint at image ``t``."""
        return sum(1 for p in self.detections(t) if p.size and (p[:, :, 2] > 0).any())


def overlap(counts: list[int], offsets: np.ndarray) -> range:
    """The first camera's images at which every camera has an image (whole-image shifts)."""
    shifts = np.round(offsets).astype(int)
    first = max(int(s) for s in shifts)
    last = min(n - 1 + int(s) for n, s in zip(counts, shifts, strict=True))
    return range(max(first, 0), last + 1)
