"""Cameras synchronised and calibrated from the person (``kctrack run --sync --refine-cameras``).

Prints, each beside the alternative:

1. **Rendered keypoints** (the bundled human, 4 cameras 3.5 m away, 60
   images at 30 images/s, 2 px detector noise): known offsets recovered by
   kctrack (:mod:`kctrack.fitting.time_offsets`) and by Pose2Sim's approach,
   written here (each camera's mean vertical keypoint speed, Butterworth
   filtered, its cross-correlation with the first camera's, the lag of the
   highest: whole images); and known calibration errors (up to 2 deg and
   50 mm) recovered by :mod:`kctrack.fitting.cameras`.
2. **The shared balancing trial**: a plain run; the same trial with both
   options; and a copy with cam_03's first 3 images removed (video and
   keypoints) and cam_04 turned by 1 deg in its calibration, with both
   options: the offsets found, cam_04's rotation, the TRC against the
   unperturbed run's, and the times.
3. **A rendered video trial** tracked by ``kctrack run`` with the true
   cameras, with one camera off, and with it off and ``--refine-cameras``.

Usage: ``python benchmarks/sync_cameras.py [--trial DIR] [--work DIR] [--rendered-only]
[--tracking-only]``.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from scipy.signal import butter, filtfilt

sys.path.insert(0, str(Path(__file__).resolve().parent))
from real_trial import TRIAL  # noqa: E402

from kctrack import Body, read_calibration  # noqa: E402
from kctrack.camera.rig import Rig  # noqa: E402
from kctrack.data import bundled_urdf  # noqa: E402
from kctrack.fitting.cameras import align_to_given, camera_change, refine_cameras  # noqa: E402
from kctrack.fitting.start_pose import fit_start_pose  # noqa: E402
from kctrack.fitting.time_offsets import estimate_offsets  # noqa: E402
from kctrack.io.calibration import write_calibration  # noqa: E402
from kctrack.keypoints.keypoint_map import named_map  # noqa: E402
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections  # noqa: E402
from kctrack.simulate.motion import smooth_motion  # noqa: E402
from kctrack.simulate.rig import ring_rig  # noqa: E402

SUB = 20  # the rendered motion is sampled this many times finer than the images


def cross_correlation_offsets(
    source, counts: list[int], fps: float, search: int = 10
) -> np.ndarray:
    """Pose2Sim's sync: the lag [whole images] of highest correlation of mean vertical speeds."""

    def speed(c: int) -> np.ndarray:
        v = []
        for j in range(counts[c]):
            people = source(c, j)
            if not people.size:
                v.append(np.full(people.shape[1] if people.ndim == 3 else 1, np.nan))
                continue
            p = int(np.argmax((people[:, :, 2] > 0.3).sum(axis=1)))
            y = people[p, :, 1].copy()
            y[people[p, :, 2] <= 0.3] = np.nan
            v.append(y)
        y = np.array(v)
        dy = np.nan_to_num(np.nanmean(np.diff(y, axis=0), axis=1))  # mean vertical speed
        b, a = butter(4, min(6.0 / (fps / 2), 0.99))
        return filtfilt(b, a, dy)

    ref = speed(0)
    out = np.zeros(len(counts))
    for c in range(1, len(counts)):
        s = speed(c)
        best, score = 0, -np.inf
        for lag in range(-search, search + 1):  # camera c's image j shows reference j + lag
            j = np.arange(len(s))
            ok = (j + lag >= 0) & (j + lag < len(ref))
            if ok.sum() < 10:
                continue
            r = np.corrcoef(s[ok], ref[j[ok] + lag])[0, 1]
            if r > score:
                best, score = lag, r
        out[c] = best
    return out


def rendered(seed: int = 0) -> None:
    body = Body.from_urdf(bundled_urdf("human"))
    rng = np.random.default_rng(seed)
    n, fps = 60, 30.0
    qs = smooth_motion(body, (n + 12) * SUB, fps * SUB, rng, amplitude=0.4, base_speed=0.4)
    rig = ring_rig(4, 3.5, np.array([0.0, 0.0, 0.9]), height=0.6,
                   distortion=np.array([-0.12, 0.03, 4e-4, -3e-4, 0.01]))  # fmt: skip
    kmap = named_map("BODY_25B", body)
    kp = kmap.on_body(body)
    settings = DetectorSettings(noise=2.0, missing=0.0, junk=0.0)
    print("1. rendered keypoints, 4 cameras, 60 images, 2 px noise")
    for truth in ([0.0, 0.3, -2.4, 4.0], [0.0, -0.5, 1.25, -3.75], [0.0, 0.0, 0.0, 0.0]):
        truth = np.array(truth)
        cache: dict[tuple[int, int], np.ndarray] = {}

        def source(c: int, j: int, truth=truth, cache=cache) -> np.ndarray:
            if (c, j) not in cache:
                f = int(round((j + truth[c] + 6) * SUB))
                r = np.random.default_rng(1000 * c + j)
                cache[c, j] = simulate_detections(body, rig, qs[f][None], kmap, r, settings)[0][c]
            return cache[c, j]

        t0 = time.perf_counter()
        found = estimate_offsets(body, rig, kp, source, [n] * 4)
        took = time.perf_counter() - t0
        xcorr = cross_correlation_offsets(source, [n] * 4, fps)
        print(f"   offsets {truth[1:]}: kctrack {np.round(found.offsets[1:], 3)} +- "
              f"{np.round(found.std[1:], 3)} (error max {np.abs(found.offsets - truth).max():.3f},"
              f" {took:.1f} s); cross-correlation {xcorr[1:]} (error max "
              f"{np.abs(xcorr - truth).max():.3f})")  # fmt: skip
    given = list(rig)
    errors = [np.r_[np.radians([1.2, -1.5, 0.4]), 0.03, -0.04, 0.015],
              np.r_[np.radians([0.0, 0.7, -0.7]), 0.0, 0.02, -0.01]]  # fmt: skip
    for c, e in zip((1, 3), errors, strict=True):
        given[c] = rig.cameras[c].moved(e)
    frames = range(0, 60, 2)  # 30, as run uses
    detections = [
        simulate_detections(body, rig, qs[(f + 6) * SUB][None], kmap, np.random.default_rng(f),
                            settings)[0]
        for f in frames
    ]  # fmt: skip
    starts = [fit_start_pose(body, Rig(given), kp, d, starts=2).q for d in detections]
    empty = np.zeros((0, len(kp), 3))
    mapped = [[kp.select(p) if p.size else empty for p in d] for d in detections]
    t0 = time.perf_counter()
    result = refine_cameras(body, Rig(given), kp, mapped, starts)
    took = time.perf_counter() - t0
    aligned, _ = align_to_given(
        list(result.rig), rig
    )  # what the keypoints determine: up to a motion
    for name, true, g, r, a in zip(rig.names, rig, given, result.rig, aligned, strict=True):
        print(f"   {name}: given {angle(true, g):.2f} deg {shift(true, g):.0f} mm off; refined "
              f"{angle(true, r):.3f} deg {shift(true, r):.1f} mm off; up to a rigid motion of the "
              f"whole rig {angle(true, a):.3f} deg {shift(true, a):.1f} mm")  # fmt: skip
    print(f"   (refined on {len(frames)} images in {took:.1f} s)")


def rendered_tracking() -> None:
    """``kctrack run`` on a rendered video trial with a camera off, with and without refining."""
    from kctrack import PoseTable, read_pose_csv
    from kctrack.cli import main as kctrack
    from kctrack.evaluation import keypoint_distances
    from kctrack.simulate.sequence import SimulationSettings, simulate
    from kctrack.simulate.trial import write_rendered_trial

    root = Path(tempfile.mkdtemp(prefix="kctrack-rendered-"))
    body = Body.from_urdf(bundled_urdf("human"))
    sim = simulate(body, SimulationSettings(frames=29, stride=50.0, seed=3, amplitude=0.3))
    detector = DetectorSettings(noise=1.0, missing=0.0, junk=0.0)
    rng = np.random.default_rng(0)
    trial = write_rendered_trial(root / "session" / "trial", body, sim.qs, sim.rig, "HALPE_26",
                                 rng, blur=0.0, noise=0.0, detector=detector)  # fmt: skip
    kp = named_map("HALPE_26", body).on_body(body)
    truth = PoseTable.from_configurations(body, range(len(sim.qs)), list(sim.qs))
    calibration = root / "session" / "calibration" / "calibration.toml"
    off = list(sim.rig)
    off[1] = sim.rig.cameras[1].moved(np.r_[np.radians([0.3, 1.0, -0.4]), 0.02, -0.01, 0.03])
    print("3. kctrack run on a rendered video trial (3 cameras, 30 images, 1 px keypoint noise)")
    cases = [("the true cameras", sim.rig, []), ("camera 2 off by 1.1 deg and 37 mm", Rig(off), []),
             ("the same with --refine-cameras", Rig(off), ["--refine-cameras"])]  # fmt: skip
    for k, (label, rig, extra) in enumerate(cases):
        calibration.unlink(missing_ok=True)
        write_calibration(calibration, rig)
        out = root / f"out{k}"
        argv = ["run", str(trial), "--no-scale", "--no-overlays", "--quiet", *extra, "--out"]
        assert kctrack([*argv, str(out)]) == 0
        errors = keypoint_distances(
            read_pose_csv(out / "poses.csv", body), body, kp, truth, body, kp
        )
        print(f"   {label}: keypoints {np.mean(errors) * 1000:.2f} mm from the truth on average, "
              f"{np.max(errors) * 1000:.2f} mm at most")  # fmt: skip


def angle(a, b) -> float:
    return camera_change(a, b)[0]


def shift(a, b) -> float:
    return camera_change(a, b)[1]


def run(trial: Path, out: Path, *extra: str) -> float:
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "kctrack", "run", str(trial), "--no-overlays", "--quiet"]
    subprocess.run([*cmd, *extra, "--out", str(out)], check=True, capture_output=True)
    return time.perf_counter() - t0


def trc_by_image(path: Path) -> dict[int, np.ndarray]:
    """TRC rows by image (``Frame#`` k is image k - 1), points ``(M, 3)``."""
    lines = path.read_text().splitlines()
    out = {}
    for line in lines[5:]:
        cells = line.split("\t")
        if len(cells) > 2:
            out[int(cells[0]) - 1] = np.array(cells[2:], float).reshape(-1, 3)
    return out


def perturbed_copy(trial: Path, target: Path, cut: int, turn_deg: float) -> Path:
    """``trial`` with cam03's first ``cut`` images removed and cam_04 turned by ``turn_deg``."""
    shutil.copytree(trial, target, ignore=shutil.ignore_patterns("cam03.mp4", "cam03_json"))
    capture = cv2.VideoCapture(str(trial / "videos" / "cam03.mp4"))
    fps = capture.get(cv2.CAP_PROP_FPS)
    images = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        images.append(image)
    h, w = images[0].shape[:2]
    writer = cv2.VideoWriter(str(target / "videos" / "cam03.mp4"),
                             cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))  # fmt: skip
    for image in images[cut:]:
        writer.write(image)
    writer.release()
    (target / "pose" / "cam03_json").mkdir()
    for path in sorted((trial / "pose" / "cam03_json").glob("*.json")):
        m = re.search(r"(\d+)(?=\D*$)", path.stem)
        k = int(m.group(1))
        if k >= cut:
            name = path.stem[: m.start()] + f"{k - cut:0{len(m.group(1))}d}" + path.stem[m.end() :]
            shutil.copy(path, target / "pose" / "cam03_json" / f"{name}.json")
    calibration = next((trial / "calibration").glob("*.toml"))
    cams = list(read_calibration(calibration))
    cams[3] = cams[3].moved(np.r_[0.0, np.radians(turn_deg), 0.0, 0.0, 0.0, 0.0])
    (target / "calibration" / calibration.name).unlink()
    write_calibration(target / "calibration" / calibration.name, Rig(cams))
    return target


def real(trial: Path, work: Path) -> None:
    print("2. the shared balancing trial (no overlays)")
    plain = run(trial, work / "plain")
    both = run(trial, work / "both", "--sync", "--refine-cameras")
    print(f"   times: plain {plain:.1f} s, --sync --refine-cameras {both:.1f} s "
          f"({both / plain:.2f}x)")  # fmt: skip
    given = read_calibration(next((trial / "calibration").glob("*.toml")))
    for label, out in (("unperturbed", work / "both"),):
        sync = (out / "sync.csv").read_text().strip().splitlines()[1:]
        print(f"   {label}: offsets " + ", ".join(
            f"{r.split(',')[0]} {float(r.split(',')[1]):+.3f} +- {float(r.split(',')[2]):.3f}"
            for r in sync))  # fmt: skip
        refined = read_calibration(out / "calibration.toml")
        print("   " + label + ": cameras changed by " + ", ".join(
            f"{g.name} {angle(g, r):.3f} deg {shift(g, r):.1f} mm"
            for g, r in zip(given, refined, strict=True)))  # fmt: skip
    copy = perturbed_copy(trial, work / "perturbed_trial", 3, 1.0)
    took = run(copy, work / "perturbed", "--sync", "--refine-cameras")
    sync = (work / "perturbed" / "sync.csv").read_text().strip().splitlines()[1:]
    print(f"   cam_03 less 3 images, cam_04 turned 1 deg ({took:.1f} s): offsets " + ", ".join(
        f"{r.split(',')[0]} {float(r.split(',')[1]):+.3f} +- {float(r.split(',')[2]):.3f}"
        for r in sync))  # fmt: skip
    back = read_calibration(work / "perturbed" / "calibration.toml")
    unperturbed = read_calibration(work / "both" / "calibration.toml")
    print(f"   cam_04 refined: {angle(given.cameras[3], back.cameras[3]):.3f} deg from its given "
          f"rotation, {angle(unperturbed.cameras[3], back.cameras[3]):.3f} deg from the "
          "unperturbed refinement's")  # fmt: skip
    a = trc_by_image(work / "both" / "keypoints.trc")
    b = trc_by_image(work / "perturbed" / "keypoints.trc")
    common = sorted(set(a) & set(b))
    d = np.mean([np.linalg.norm(a[k] - b[k], axis=1).mean() for k in common]) * 1000
    print(f"   its TRC against the unperturbed run's (both options), {len(common)} images: "
          f"{d:.1f} mm mean")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trial", type=Path, default=TRIAL)
    parser.add_argument("--work", type=Path, default=None, help="folder for the runs (kept)")
    parser.add_argument("--rendered-only", action="store_true")
    parser.add_argument("--tracking-only", action="store_true", help="only part 3")
    args = parser.parse_args()
    needs_trial = not (args.rendered_only or args.tracking_only)
    if needs_trial and not args.trial.is_dir():  # said before minutes of rendered work
        parser.error(f"no trial at {args.trial} (the shared balancing trial, or --trial; "
                     "--rendered-only needs none)")  # fmt: skip
    if not args.tracking_only:
        rendered()
    rendered_tracking()
    if not needs_trial:
        return
    work = args.work or Path(tempfile.mkdtemp(prefix="kctrack-sync-"))
    real(args.trial, work)
    print(f"runs kept in {work}")


if __name__ == "__main__":
    main()
