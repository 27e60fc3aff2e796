r"""The interface every cue of the tracker implements.

A *cue* turns one kind of a frame's input (the detections of a keypoint
detector, later silhouettes or contacts) into a term of the frame's
objective (:mod:`kctrack.solver.terms`). The tracker hands each cue its own
input, keyed by the cue's :attr:`~Cue.name`, and asks it:

* which coordinates the input observes this frame (:meth:`~Cue.observes`):
  the displacement step pins a coordinate its pixels cannot estimate only
  where some cue takes it over (:mod:`kctrack.tracking.pixel_coverage`);
* its term at a configuration (:meth:`~Cue.term`), for its stage:
  ``"pose"`` cues measure the pose itself and join the update after the
  displacement step (:mod:`kctrack.tracking.pose_update`). That is the only
  stage today; a cue that measures the motion from the previous image (an
  IMU's rates) would join the displacement step, and the tracker refuses a
  stage it does not know;
* its residuals at the estimate, by name (:meth:`~Cue.report`), and its
  noise scale (:meth:`~Cue.noise`), which weighs the rest prior;
* what it sees lost and refits (:meth:`~Cue.refit`; None for most cues).

A new cue is one file in this package and one line in its registry
(:data:`kctrack.tracking.cues.CUES`).
"""

from __future__ import annotations

from typing import Literal, Protocol

import numpy as np

from kctrack.solver.configuration import Configuration
from kctrack.solver.gauss_newton import LoopSettings, StepSolve
from kctrack.solver.terms.base import Term
from kctrack.tracking.frame_result import CueResiduals


class Cue(Protocol):
    """One cue of the tracker (module docstring)."""

    #: the key of its frame input and of its results
    name: str
    stage: Literal["pose"]
    #: the Pinocchio joints whose kinematics its terms read (None: none)
    joints: np.ndarray | None
    #: whether its terms read the parts' kinematics
    needs_parts: bool

    def observes(self, inputs: object) -> np.ndarray:
        """Mask (nv,) of the coordinates this frame's ``inputs`` observe."""
        ...

    def term(self, x: Configuration, inputs: object) -> Term | None:
        """The cue's term at ``x`` from this frame's ``inputs`` (None: nothing usable)."""
        ...

    def report(self, term: Term, state: object) -> CueResiduals:
        """Its residuals at the state's configuration."""
        ...

    def noise(self, term: Term, state: object) -> float:
        """Its per-axis noise scale [px] at the state, not floored (0 on exact data)."""
        ...

    def refit(
        self, term: Term, state: object, solve: StepSolve, loop: LoopSettings, unseen: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, list[str]] | None:
        """What the cue sees lost, refitted: the pose, the freed mask, the names (None: nothing)."""
        ...
