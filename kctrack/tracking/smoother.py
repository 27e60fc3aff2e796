r"""Fixed-lag Rauch-Tung-Striebel smoothing of the fused track: later images correct earlier poses.

The pose filter (:mod:`kctrack.tracking.pose_filter`) estimates each pose
from the images up to it. A recording is processed after the fact, so the
images after a frame can correct it too. With the filter's own model, the
pose moves by the displacement step, :math:`q_{f+1} = q_f \oplus \delta_f`
(tangent transition the identity), and the prediction :math:`q_{r,f+1}` (the
displacement-only estimate) has covariance :math:`S = P_f + Q + H^{-1}`
about the truth, whose inverse is the marginalised information
:math:`H'_{f+1}` the filter already formed. The RTS backward pass is then

.. math::

    q^s_f = q_f \oplus C_f \,(q^s_{f+1} \ominus q_{r,f+1}), \qquad
    C_f = P_f\, H'_{f+1}

(Rauch, Tung and Striebel 1965). Where the displacements measured nothing
(:math:`H'` zero), nothing flows back. A window of ``lag`` frames is kept:
each frame leaves it smoothed by the ``lag`` frames after it, so memory stays
flat and rows can be written as the track goes.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kctrack.body.body import Body


@dataclass
class _Entry:
    frame: int
    q: np.ndarray  # filtered pose
    prediction: np.ndarray | None  # displacement-only estimate of this pose
    gain: np.ndarray | None  # C of the frame before: P_{f-1} H'_f


class FixedLagSmoother:
    """Smooths poses over the ``lag`` frames after each (module docstring); 0 passes them on."""

    def __init__(self, body: Body, lag: int) -> None:
        self.body, self.lag = body, max(int(lag), 0)
        self._window: deque[_Entry] = deque()

    def push(
        self,
        frame: int,
        q: np.ndarray,
        inputs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> list[tuple[int, np.ndarray]]:
        """Add image ``frame``'s filtered pose; return the frames that leave the window.

        ``inputs`` (:attr:`Tracker.smoother_inputs`): this pose's
        displacement-only estimate :math:`q_{r,f}`, the previous pose's
        :math:`P_{f-1}` and the update's :math:`H'_f`. None: the track
        restarts here, and nothing flows back across.
        """
        if inputs is None:
            prediction, gain = None, None
        else:
            prediction, P_before, H_rel = inputs
            gain = P_before @ H_rel  # C_{f-1}
        self._window.append(_Entry(frame, np.asarray(q, float), prediction, gain))
        if len(self._window) <= self.lag:
            return []
        smoothed = self._backward()
        entry = self._window.popleft()
        return [(entry.frame, smoothed[0])]

    def flush(self) -> list[tuple[int, np.ndarray]]:
        """The frames still in the window, smoothed by what came after them."""
        smoothed = self._backward() if self._window else []
        out = [(e.frame, q) for e, q in zip(self._window, smoothed, strict=True)]
        self._window.clear()
        return out

    def _backward(self) -> list[np.ndarray]:
        """The RTS pass over the window, newest to oldest."""
        model = self.body.model
        entries = list(self._window)
        out = [e.q for e in entries]
        for k in range(len(entries) - 2, -1, -1):
            after = entries[k + 1]
            if after.gain is None or after.prediction is None:
                continue
            d = pin.difference(model, after.prediction, out[k + 1])
            out[k] = self.body.clip(pin.integrate(model, entries[k].q, after.gain @ d))
        return out
