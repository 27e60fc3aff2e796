"""Which coordinates a frame's pixel displacements can estimate (the tracker pins the rest).

A coordinate moved by fewer than ``min_pixels`` associated pixels cannot be
estimated from them. One whose parts show fewer than ``min_share`` of the
pixels they usually show (a running mean over the frames where the
coordinate is fully seen) is a part going behind another: its few edge
pixels carry the occluder's flow, so it is pinned too, but only where
another cue (a detected keypoint) takes the coordinate over. Displacements
alone keep every coordinate they see, so exact ones stay exact.
"""

from __future__ import annotations

import numpy as np


class PixelCoverage:
    """The running pixel count per coordinate and the pinning rule (module docstring).

    ``support`` (P, nv): which coordinates move each part.
    """

    def __init__(self, support: np.ndarray, min_pixels: int, min_share: float) -> None:
        self.support = support
        self.min_pixels, self.min_share = min_pixels, min_share
        self.reference: np.ndarray | None = None  # running mean pixel count per coordinate

    def reset(self) -> None:
        """Forget the running counts (a track started again)."""
        self.reference = None

    def pinned(
        self, part: np.ndarray, taken_over: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Coordinates the displacements cannot estimate, and those nothing estimates.

        ``part`` (N,): each associated pixel's part; ``taken_over`` (nv,): the
        coordinates another cue estimates this frame (None: no other cue).
        """
        count = np.bincount(part, minlength=len(self.support)) @ self.support
        if self.reference is None:
            self.reference = count.astype(float)
        scarce = count < self.min_pixels
        shrunk = count < self.min_share * self.reference
        # the reference follows the counts of the frames the coordinate is fully seen in
        self.reference = np.where(
            scarce | shrunk, self.reference, 0.9 * self.reference + 0.1 * count
        )
        seen = np.zeros(len(count), bool) if taken_over is None else taken_over
        return scarce | (shrunk & seen), scarce & ~seen
