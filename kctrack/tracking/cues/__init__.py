"""The tracker's cues: each kind of frame input a term of its own (:mod:`.base`).

A new cue is a new file here and one line in :data:`CUES`; the tracker
builds every registered cue whose resources it is given and hands each its
frame input by name.
"""

from __future__ import annotations

from kctrack.tracking.cues.base import Cue
from kctrack.tracking.cues.keypoints import KeypointCue
from kctrack.tracking.frame_result import CueResiduals

#: cue name -> its class; each has ``from_resources(body, rig, packed_rig, options, resources)``
CUES = {
    "keypoints": KeypointCue,
}

__all__ = ["CUES", "Cue", "CueResiduals", "KeypointCue"]
