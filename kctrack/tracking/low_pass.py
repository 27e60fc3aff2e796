r"""A zero-phase low-pass of the smoothed track, on the body's manifold, frame by frame.

Keypoint detectors jitter from image to image by centimetres; the filter
and its smoother (:mod:`kctrack.tracking.smoother`) follow them as far as
the displacements allow, and on real clothing the displacements are weak
where the detections jitter most (hands, feet). Human movement carries
little above a few hertz (Winter, *Biomechanics and Motor Control of Human
Movement*, 4th ed., section 2.2: 6 Hz for gait), which is why Pose2Sim and
OpenSim users low-pass their markers (Pose2Sim: Butterworth, 6 Hz,
forward and backward). The same is done here to the poses.

Each pose :math:`q_f` is replaced by the Whittaker-Henderson smoother's
value at f (Whittaker 1923; the discrete cubic smoothing spline), over a
window of the poses around it expressed in the tangent space at
:math:`q_f`, :math:`d_k = q_k \ominus q_f`:

.. math::

    \hat d = \arg\min_x \sum_k \lVert x_k - d_k \rVert^2
        + \lambda \sum_k \lVert x_{k+1} - 2 x_k + x_{k-1} \rVert^2
        = (I + \lambda D^\top D)^{-1} d, \qquad
    \hat q_f = q_f \oplus \hat d_f .

Away from the ends its frequency response is
:math:`H(\omega) = 1 / (1 + \lambda (2 - 2\cos\omega)^2)`, real (no phase
lag), and

.. math::

    \lambda = \big(2 - 2 \cos(2 \pi f_c / f_s)\big)^{-2}

halves the amplitude at the cutoff :math:`f_c` (image rate :math:`f_s`),
as a Butterworth filter run forward and backward does at its cutoff.
Its kernel decays within a few :math:`\lambda^{1/4}` images, so a window
of :func:`half_window` (:math:`20 \lambda^{1/4} + 2`) images on each side
gives the whole trial's solution to 1e-6 of the motion's range (6 Hz at
60 images/s: 35 images), and rows still leave as the track goes. A restart
(a body fitted afresh) ends a segment: nothing is smoothed across it.
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache

import numpy as np
import pinocchio as pin

from kctrack.body.body import Body
from kctrack.exceptions import SettingsError

#: the default cutoff [Hz]: Pose2Sim's Butterworth default, the rate of human movement
CUTOFF_HZ = 6.0


def smoothing_weight(cutoff_hz: float, fps: float) -> float:
    r""":math:`\lambda` that halves the amplitude at ``cutoff_hz`` (module docstring)."""
    if not 0.0 < cutoff_hz < fps / 2:
        raise SettingsError(
            f"the low-pass cutoff must lie between 0 and {fps / 2:g} Hz (half the image rate, "
            f"{fps:g} images/s), got {cutoff_hz:g}"
        )
    return float((2.0 - 2.0 * np.cos(2.0 * np.pi * cutoff_hz / fps)) ** -2)


def half_window(lam: float) -> int:
    """Images on each side of a pose that its smoothed value depends on, to 1e-6 (module doc)."""
    return int(np.ceil(20.0 * lam**0.25)) + 2


@lru_cache(maxsize=64)
def _row(lam: float, n: int, i: int) -> np.ndarray:
    r"""Row ``i`` of :math:`(I + \lambda D^T D)^{-1}` for ``n`` images: the weights of ``x_i``."""
    D = np.diff(np.eye(n), 2, axis=0)
    A = np.eye(n) + lam * D.T @ D
    row = np.linalg.solve(A, np.eye(n)[i])  # A is symmetric: row i is column i
    row.setflags(write=False)
    return row


class LowPass:
    """The zero-phase low-pass of the module docstring, fed poses in order.

    ``cutoff_hz`` 0 passes the poses on as they come.
    """

    def __init__(self, body: Body, cutoff_hz: float, fps: float) -> None:
        self.body = body
        self.lam = smoothing_weight(cutoff_hz, fps) if cutoff_hz != 0 else 0.0
        self.half = half_window(self.lam) if self.lam > 0 else 0
        self._poses: deque[tuple[int, np.ndarray]] = deque()  # the segment's window
        self._next = 0  # index in the window of the next pose to leave

    def _smoothed(self, i: int) -> tuple[int, np.ndarray]:
        frame, q = self._poses[i]
        model = self.body.model
        d = np.array([pin.difference(model, q, other) for _, other in self._poses])
        x = _row(self.lam, len(self._poses), i) @ d
        return frame, self.body.clip(pin.integrate(model, q, x))

    def push(
        self, frame: int, q: np.ndarray, restart: bool = False
    ) -> list[tuple[int, np.ndarray]]:
        """Add image ``frame``'s pose; the poses whose window is complete, smoothed.

        ``restart``: the track starts afresh here (the segment before ends).
        """
        if self.lam == 0.0:
            return [(frame, q)]
        out = self.flush() if restart else []
        self._poses.append((frame, np.asarray(q, dtype=float).copy()))
        while self._next < len(self._poses) and len(self._poses) - 1 - self._next >= self.half:
            out.append(self._smoothed(self._next))
            self._next += 1
            if self._next > self.half:  # the oldest pose is no longer in any window ahead
                self._poses.popleft()
                self._next -= 1
        return out

    def flush(self) -> list[tuple[int, np.ndarray]]:
        """The poses still in the window, smoothed with what the segment has; a new segment."""
        out = [self._smoothed(i) for i in range(self._next, len(self._poses))]
        self._poses.clear()
        self._next = 0
        return out
