"""The subject's size and keypoint placement for ``kctrack run``: on the static trial or this one.

Pose2Sim's workflow scales on a static trial. A static trial recorded on
another day, of another take or with another detector gives segment lengths
that do not fit this trial's detections, and every image then pays for it.
So with ``--static`` the size is fitted to both, and each segment group's
two factors are compared: they disagree where they differ by more than
:data:`DISAGREE_SIGMAS` of their combined standard deviations and by more
than :data:`DISAGREE_SHARE` of the segment. Then the trial's own fit is used,
and the segments are named with both lengths: the trial's detections are
what the track must fit.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.fitting.scale import ScaleFit, fit_scale
from kctrack.io.openpose import KeypointFolders
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.trial.layout import Trial, TrialError

#: factors further apart than this many combined standard deviations...
DISAGREE_SIGMAS = 2.5
#: ...and than this share of the segment disagree
DISAGREE_SHARE = 0.05


def _images(source: Trial, folders: KeypointFolders, count: int) -> dict[int, list[np.ndarray]]:
    usable = [
        f for f in folders.frames if folders.cameras_with_detections(f) >= 2 and source.in_range(f)
    ]
    if not usable:
        raise TrialError("no image with keypoints in two cameras to scale on", source.pose)
    chosen = usable[:: max(1, len(usable) // count)][:count]
    return {f: folders.detections(f) for f in chosen}


def disagreements(static: ScaleFit, own: ScaleFit) -> list[str]:
    """The segment groups whose factors disagree (module docstring), as a person reads them."""
    sc = own.scaling
    out = []
    for g, (a, b) in enumerate(zip(static.factors, own.factors, strict=True)):
        sd = float(np.hypot(static.factor_std[g], own.factor_std[g]))
        if abs(a - b) > max(DISAGREE_SIGMAS * sd, DISAGREE_SHARE * b):
            length = float(np.mean(np.linalg.norm(sc.t0[sc.group == g], axis=1))) * 1000
            out.append(f"{sc.links[g]} {a * length:.0f} mm against {b * length:.0f} mm")
    return out


def fit_subject(
    body: Body,
    rig: Rig,
    kp: BodyKeypoints,
    trial: Trial,
    folders: KeypointFolders,
    static: Trial | None,
    static_folders: KeypointFolders | None,
    images: int,
    landmarks: bool,
    say: Callable[[str], None],
) -> tuple[ScaleFit, str]:
    """The fit to use and the name of the trial it came from (``body`` left as it was)."""
    if static is None or static_folders is None:
        fit = fit_scale(body, rig, kp, _images(trial, folders, images), landmarks=landmarks)
        return fit, trial.root.name
    own = fit_scale(body, rig, kp, _images(trial, folders, images), landmarks=landmarks)
    fit = fit_scale(body, rig, kp, _images(static, static_folders, images), landmarks=landmarks)
    differ = disagreements(fit, own)
    if not differ:
        return fit, static.root.name
    say(
        f"the static trial {static.root.name} disagrees with this trial's detections ("
        + "; ".join(differ)
        + "): scaled on this trial instead"
    )
    return own, trial.root.name
