"""``kctrack run``: a trial folder to poses in one streaming pass.

1. The trial's files (:mod:`kctrack.trial.layout`); cameras pair with videos
   and keypoint folders by name, else in sorted order.
2. The subject's size, fitted to the static trial's keypoints (or the
   trial's own, or not at all), written as ``subject.urdf``.
3. The start pose fitted to the first image with keypoints in two cameras.
4. Frame by frame: each camera's next image is decoded, DIS flow measured
   inside the body's box only (:mod:`kctrack.trial.body_flow`), and the
   tracker fuses those displacements with the next image's keypoints. Two
   images per camera are in memory at a time.
   With ``--sync``, the cameras' time offsets are found first and the trial
   is tracked on the first camera's clock (:mod:`kctrack.trial.sync`); with
   ``--refine-cameras``, the cameras are then refined from the person
   (:mod:`kctrack.trial.cameras`) and the trial is tracked with them.
5. The outputs of contract section 7 (and ``segment_lengths.csv`` when
   scaled, :mod:`kctrack.io.segment_lengths`): overlay videos, pose CSV, TRC and MOT
   written frame by frame as the track goes (:mod:`kctrack.io.track_stream`),
   the BVH, the viewer and the report at the end; all staged, and published
   together only when the run succeeds.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path

import cv2
import numpy as np

from kctrack.body.body import Body
from kctrack.data import body_urdf
from kctrack.fitting.landmarks import fitted_map
from kctrack.fitting.start_pose import fit_start_pose
from kctrack.io.bvh import write_bvh
from kctrack.io.calibration import read_calibration, write_calibration
from kctrack.io.camera_changes import write_camera_changes
from kctrack.io.keypoint_map_toml import load_keypoint_map, write_keypoint_map
from kctrack.io.openpose import KeypointFolders
from kctrack.io.pose_table import PoseTable
from kctrack.io.scaled_urdf import write_scaled_urdf
from kctrack.io.segment_lengths import write_segment_lengths
from kctrack.io.sync_table import write_sync
from kctrack.io.track_stream import TrackWriter
from kctrack.io.viewer import write_viewer
from kctrack.outputs import check_outputs, outputs
from kctrack.tracking.frame_result import FrameResult
from kctrack.tracking.frames import Frame, track_frames
from kctrack.tracking.low_pass import LowPass, smoothing_weight
from kctrack.tracking.sequence import (
    FusedSteps,
    keypoint_residual_series,
    keypoint_residual_table,
    pixel_residual_series,
    sides_exchanged_message,
)
from kctrack.tracking.tracker import Tracker
from kctrack.trial.body_flow import BodyRegions
from kctrack.trial.cameras import check_refinement_inputs, refine_trial_cameras
from kctrack.trial.frame_loop import VideoFrames, image_news, say
from kctrack.trial.inputs import (
    Used,
    check_inputs,
    depth_warning,
    image_warnings,
    seen_keypoints,
    skeleton_of,
    span,
    survey_detections,
)
from kctrack.trial.layout import Trial, TrialError
from kctrack.trial.overlay import OverlayWriter, body_shapes
from kctrack.trial.run_settings import RunSettings
from kctrack.trial.subject import fit_subject
from kctrack.trial.sync import check_sync_inputs, synced_range, synchronise
from kctrack.trial.videos import Prefetched, frame_rate, open_videos


def run_trial(
    trial_dir: str | Path,
    out: str | Path,
    settings: RunSettings | None = None,
    progress: Callable[[int, int, FrameResult], None] | None = None,
) -> dict[str, object]:
    """Process one trial into ``out`` (module docstring); returns figures for a summary.

    Whatever ends it early (an error, Ctrl-C, SIGTERM under ``kctrack run``)
    removes what it had staged: nothing of it is left in ``out``.
    """
    staged: list[tuple[Path, Path]] = []
    try:
        return _run_trial(trial_dir, out, settings, progress, staged)
    except BaseException:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        with contextlib.suppress(OSError):  # the overlay writers' folder, if nothing else is in it
            (Path(out) / "overlay").rmdir()
        raise


def _run_trial(
    trial_dir: str | Path,
    out: str | Path,
    settings: RunSettings | None,
    progress: Callable[[int, int, FrameResult], None] | None,
    staged: list[tuple[Path, Path]],
) -> dict[str, object]:
    settings = settings or RunSettings()
    out = Path(out)
    notes: list[str] = []  # said once every input is checked: a refusal is one line
    trial = Trial.discover(trial_dir)
    static = Trial.discover(settings.static) if settings.scale and settings.static else None
    rig = read_calibration(trial.calibration)
    trial.pair_videos(rig)
    if trial.pairing:
        notes.append(trial.pairing.replace("keypoint folders", "videos"))
    folders = KeypointFolders.open(trial.pose, rig)
    if folders.pairing:
        notes.append(folders.pairing)
    check_outputs([out / "overlay" / f"{c.name}.mp4" for c in rig], [])
    body = Body.from_urdf(body_urdf(settings.urdf))
    skeleton, skeleton_source = skeleton_of(trial, folders, settings.keypoint_map)
    kmap0 = load_keypoint_map(skeleton, body)
    survey = survey_detections(folders)
    warnings = check_inputs(trial, rig, folders, survey, kmap0, skeleton, skeleton_source)
    static_folders = None
    if static is not None:  # the static trial's keypoints are read with the same map
        static_folders = KeypointFolders.open(static.pose, rig)
        static_survey = survey_detections(static_folders)
        warnings += [
            f"static trial {static.root.name}: {w}"
            for w in check_inputs(
                static, rig, static_folders, static_survey, kmap0, skeleton, skeleton_source
            )
        ]
    fps, fps_source = frame_rate(trial)
    if fps_source.startswith("assumed"):
        warnings.append(f"{fps:g} images/s {fps_source}")
    if settings.cutoff_hz:
        smoothing_weight(settings.cutoff_hz, fps)  # a cutoff the image rate cannot carry: now
    readers, counts = open_videos(trial, rig, notes.append, same_length=not settings.sync)
    images = counts[0]  # the first camera's clock
    shown = f"{images}" if len(set(counts)) == 1 else " / ".join(map(str, counts))
    notes.append(f"calibration {trial.calibration} ({len(rig)} cameras), {shown} images per video")
    last = images - 1 if trial.frame_range is None else min(images, trial.frame_range[1]) - 1
    start = next(
        (
            f
            for f in folders.frames
            if folders.cameras_with_detections(f) >= 2 and trial.in_range(f)
        ),
        None,
    )
    if start is None or start > last:
        where = "" if trial.frame_range is None else " in Config.toml's frame_range"
        within = "" if start is None else f" within the videos' {images} images"
        raise TrialError(f"no image{where}{within} has keypoints in two cameras", trial.pose)
    if trial.frame_range is not None:
        a, b = trial.frame_range
        notes.append(f"images {a} to {b - 1} only, as Config.toml's frame_range = [{a}, {b}] says")
    warnings += image_warnings(start, last, images, folders, trial)
    tracked = [f for f in folders.frames if start <= f <= last and trial.in_range(f)]
    if settings.refine_cameras:
        check_refinement_inputs(rig, folders, tracked)
    if settings.sync:
        check_sync_inputs(rig, counts)
    for line in [*notes, *(f"warning: {w}" for w in warnings)]:
        say(line)
    subject = out / "subject.urdf"
    fit = None
    if settings.scale:
        kp0 = kmap0.on_body(body)
        fit, source_name = fit_subject(
            body,
            rig,
            kp0,
            trial,
            folders,
            static,
            static_folders,
            settings.scale_images,
            settings.landmarks,
            say,
        )
        out.mkdir(parents=True, exist_ok=True)
        tmp = out / f".subject.urdf.{os.getpid()}.tmp"
        write_scaled_urdf(body.urdf_path, tmp, *fit.scaling.urdf_factors(body, fit.factors))
        staged.append((tmp, subject))
        body = Body.from_urdf(tmp)
        loose = np.argsort(-fit.factor_std / fit.factors)[:2]
        sc, f, sd = fit.scaling, fit.factors, fit.factor_std
        shown = ", ".join(
            f"{sc.links[g]} x{f[g]:.3f} +- {sd[g]:.3f} (joints {sc.names[g]})" for g in loose
        )
        say(
            f"scaled on {len(fit.frames)} image(s) of {source_name} (segment_lengths.csv: each "
            f"segment's length factor +- 1 standard deviation); least determined: {shown}"
        )
    if fit is not None and settings.landmarks:  # where the size fit placed the keypoints
        kmap = fitted_map(body, fit.keypoints)
        moved = np.linalg.norm(fit.offsets, axis=1) * 1000
        top = np.argsort(-moved)[:3]
        say(
            "keypoints placed on the subject's segments (keypoint_map.toml): median "
            f"{np.median(moved):.0f} mm from the bundled landmarks (spread "
            f"{fit.spread * 1000:.0f} mm), most "
            + ", ".join(f"{kmap.names[k]} {moved[k]:.0f} mm" for k in top)
        )
    else:
        kmap = load_keypoint_map(skeleton, body)  # on the scaled body
    kp = kmap.on_body(body)
    synced, shifts = None, np.zeros(len(rig), int)
    if settings.sync:  # then tracked on the first camera's clock, where every camera has images
        synced, folders = synchronise(body, rig, kp, folders, counts, say)
        shifts = np.round(synced.offsets).astype(int)
        start, last, tracked = synced_range(folders, trial, last)
    refined = None
    if settings.refine_cameras:  # then tracked with the refined cameras
        refined = refine_trial_cameras(body, rig, kp, folders, tracked, say, settings.refine_focal)
        before, rig = rig, refined.rig
    fit0 = fit_start_pose(body, rig, kp, folders.detections(start))
    tracker = Tracker(body, rig, fit0.q, settings.tracker_at(fps), kp, fit0.covariance)
    regions = BodyRegions(body)
    overlays: list[OverlayWriter] = []
    previous = []
    for reader, shift in zip(readers, shifts, strict=True):  # skip to the start image
        image = None
        for _ in range(start - shift + 1):
            image = next(reader, None)
        if image is None:
            raise TrialError(f"a video ends before the start image {start}", trial.root)
        previous.append(image)
    grey = [cv2.cvtColor(p, cv2.COLOR_BGR2GRAY) for p in previous]
    if settings.overlays:
        for k, camera in enumerate(rig):
            h, w = previous[k].shape[:2]
            overlays.append(OverlayWriter(out / "overlay" / f"{camera.name}.mp4", fps, (w, h)))
    detections = folders.detections(start)
    names = list(kp.map.names)
    expected = last - start + 1

    low_pass = LowPass(body, settings.cutoff_hz, fps)
    steps = FusedSteps(tracker, round(settings.smooth_seconds * fps), low_pass)
    smoothed: list[tuple[int, np.ndarray]] = []

    def keep(ready: list[tuple[int, np.ndarray]]) -> None:
        """The smoothed poses that left the smoother: their rows written."""
        for f, q_s in ready:
            rows.add(f, q_s, kp.world_points(body, q_s))
        smoothed.extend(ready)

    def each(
        frames: list[np.ndarray],
        q: np.ndarray,
        people: list[np.ndarray],
        ready: list[tuple[int, np.ndarray]],
    ) -> None:
        """One tracked image: its overlays drawn, the rows that left the smoother written."""
        points, indices = kp.world_points(body, q), kp.map.indices
        # the geometry is computed in each overlay's worker thread, from these copies
        placements = body.part_placements(q) if overlays else []
        for k, (writer, camera) in enumerate(zip(overlays, rig, strict=False)):
            writer.write(
                frames[k],
                partial(body_shapes, regions, placements, camera, points, people[k], indices),
            )
        keep(ready)

    try:
        with outputs():
            if fit is not None:
                write_segment_lengths(out / "segment_lengths.csv", fit.segments())
            if fit is not None and settings.landmarks:
                write_keypoint_map(out / "keypoint_map.toml", kmap)
            if synced is not None:
                write_sync(out / "sync.csv", rig.names, synced.offsets, synced.std)
            if refined is not None:
                write_calibration(out / "calibration.toml", rig)
                write_camera_changes(
                    out / "cameras.csv",
                    before.names,
                    refined.rotation_deg,
                    refined.translation_mm,
                    refined.before_px,
                    refined.after_px,
                    refined.focal_percent,
                )
            workers = max(1, min(len(rig), os.cpu_count() or 1))
            with (
                TrackWriter(out, body, names, fps, expected) as rows,
                ThreadPoolExecutor(workers, thread_name_prefix="camera") as pool,
            ):
                each(previous, tracker.q, detections, steps.begin(start, detections))
                ahead = [Prefetched(reader) for reader in readers]  # decoded while it tracks
                source = VideoFrames(
                    ahead, grey, folders, regions, rig, settings.flow, start, last, pool
                )

                def sink(frame: Frame, result: FrameResult, ready: list) -> None:
                    image_news(steps, frame.frame, result)
                    each(frame.images, result.q, frame.detections, ready)
                    if progress is not None:
                        progress(len(steps.results) + 1, max(expected, 1), result)

                try:
                    track_frames(steps, source, sink)
                finally:
                    for reader in ahead:
                        reader.close()
                end, dry = source.end, source.dry
                if dry:
                    say(
                        f"warning: the video of {', '.join(dry)} ends after image {end} although "
                        f"its header says {images} images: {span(end + 1, last)} not tracked"
                    )
                results = steps.results
                if not results:
                    raise TrialError("fewer than two images to track", trial.root)
                keep(steps.finish())
            frames = [f for f, _ in smoothed]
            qs = [q for _, q in smoothed]
            table = PoseTable.from_configurations(body, frames, qs)
            write_viewer(out / "viewer.html", body, rig, frames, qs, fps, trial.root.name)
            write_bvh(out / "body.bvh", body, qs, fps)
            from kctrack.plots import plot_track_report

            series = dict(zip(rig.names, keypoint_residual_series(results, len(rig)), strict=True))
            plot_track_report(
                out / "report.png",
                body.joint_names,
                table,
                [r.n_used for r in results],
                [r.residual_median for r in results],
                title=f"kctrack run: {trial.root.name}",
                keypoint_residuals=series,
                keypoint_table=(names, keypoint_residual_table(results, len(names))),
                pixel_residuals=dict(
                    zip(rig.names, pixel_residual_series(results, len(rig)), strict=True)
                ),
            )
        for tmp, final in staged:
            tmp.replace(final)
        for writer in overlays:
            writer.close()
    except BaseException:
        for writer in overlays:
            writer.discard()
        raise
    residuals = np.concatenate([r.keypoint_residuals for r in results])
    sides = sides_exchanged_message(results, rig.names)
    if sides is not None:
        say(sides)
    depth = depth_warning(rig, list(kp.map.names), *seen_keypoints(results, body, kp, len(rig)))
    if depth is not None:
        say(f"warning: {depth}")
    detected = [
        sum(start <= f + shifts[k] <= end for f in survey.frames[k]) for k in range(len(rig))
    ]
    used = Used(
        rig.names,
        trial.calibration,
        skeleton,
        skeleton_source,
        fps,
        fps_source,
        detected,
        (start, end),
    )
    say(used.line())
    return {
        "frames": len(frames),
        "pixels": int(np.median([r.n_used for r in results])),
        "keypoint_residual": float(np.median(residuals)) if len(residuals) else float("nan"),
        "restarts": steps.restarts,
        "relaxed_steps": tracker.relaxed_steps,
    }
