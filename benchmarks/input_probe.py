"""Bad inputs to ``kctrack run`` and ``kctrack batch``, tried as a careful new user would.

Each case is an 8-image copy of the shared balancing trial (or a session
of two such trials) with one defect, run as a user runs it, with the SHA-256
of every input before and after. A case is handled well when the command

* exits 2 with one line on stderr, leaves nothing in OUT and changes no
  input, or
* exits 0 with every output, a warning that names what was dropped or
  assumed (the case's words), and changes no input.

    python benchmarks/input_probe.py [--trial DIR] [--only WORDS] [--keep DIR]

prints one line per case and the count handled well.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import tomli_w

TRIAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "pose2sim_balancing_trial"
IMAGES = 8
OUTPUTS = ("poses.csv", "keypoints.trc", "angles.mot", "body.bvh", "viewer.html", "report.png")
CAMS = ("cam01", "cam02", "cam03", "cam04")
KCTRACK = [sys.executable, "-m", "kctrack"]  # this Python's kctrack, whatever the PATH


def write_video(path: Path, images: list, fourcc: str = "mp4v") -> None:
    """``images`` as a video at 60 images/s."""
    h, w = images[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 60, (w, h))
    for image in images:
        writer.write(image)
    writer.release()


def make_base(source: Path, target: Path, images: int = IMAGES) -> dict[str, list]:
    """``target``: the first ``images`` images of ``source`` (videos, keypoints, calibration)."""
    shutil.copytree(source / "calibration", target / "calibration")
    shutil.copy(source / "Config.toml", target / "Config.toml")
    (target / "videos").mkdir(parents=True)
    frames = {}
    for cam in CAMS:
        capture = cv2.VideoCapture(str(source / "videos" / f"{cam}.mp4"))
        frames[cam] = [capture.read()[1] for _ in range(images + 4)]
        capture.release()
        write_video(target / "videos" / f"{cam}.mp4", frames[cam][:images])
        (target / "pose" / f"{cam}_json").mkdir(parents=True)
        for path in sorted((source / "pose" / f"{cam}_json").glob("*.json"))[:images]:
            shutil.copy(path, target / "pose" / f"{cam}_json" / path.name)
    return frames


def edit_json(trial: Path, cams: tuple[str, ...], change: Callable[[list], list]) -> None:
    """Every keypoint file of ``cams``, its people list changed."""
    for cam in cams:
        for path in sorted((trial / "pose" / f"{cam}_json").glob("*.json")):
            doc = json.loads(path.read_text())
            doc["people"] = change(doc["people"])
            path.write_text(json.dumps(doc))


def edit_config(trial: Path, section: str, key: str, value: object) -> None:
    """One key of the trial's Config.toml (rewritten)."""
    doc = tomllib.loads((trial / "Config.toml").read_text())
    doc[section][key] = value
    (trial / "Config.toml").write_text(tomli_w.dumps(doc))


def spoil_first(values: list[float]) -> Callable[[list], list]:
    """The first person's first keypoint set to ``values`` (u, v, c)."""

    def change(people: list) -> list:
        if people:
            people[0]["pose_keypoints_2d"][0:3] = values
        return people

    return change


def truncated_avi(trial: Path, frames: dict[str, list], cam: str) -> None:
    """``cam``'s video as an AVI whose header says IMAGES images, cut after fewer decode."""
    (trial / "videos" / f"{cam}.mp4").unlink()
    path = trial / "videos" / f"{cam}.avi"
    write_video(path, frames[cam][:IMAGES], "MJPG")
    data = path.read_bytes()
    chunks = [i for i in range(len(data) - 4) if data[i : i + 4] == b"00dc"]
    path.write_bytes(data[: chunks[5]])  # header IMAGES, five chunks kept


@dataclass
class Case:
    """A defect: ``setup(trial, out, frames)`` returns extra arguments (or another --out)."""

    name: str
    words: str  # what a warning or the refusal must say; "" for a clean input
    setup: Callable[[Path, Path, dict], dict]


def _cut(people: list) -> list:
    return [{"pose_keypoints_2d": p["pose_keypoints_2d"][:21]} for p in people]


def _calibration_without(trial: Path, name: str) -> None:
    path = next((trial / "calibration").glob("*.toml"))
    doc = tomllib.loads(path.read_text())
    doc = {k: v for k, v in doc.items() if not (isinstance(v, dict) and v.get("name") == name)}
    path.write_text(tomli_w.dumps(doc))


def _newer_calibration(trial: Path) -> None:
    time.sleep(0.05)
    path = next((trial / "calibration").glob("*.toml"))
    shutil.copy(path, path.with_name("Calib_new.toml"))


def _remove(path: Path) -> dict:
    path.unlink()
    return {}


CASES = [
    Case("a clean copy", "", lambda t, o, f: {}),
    Case("keypoints cut to 7, pose_model BODY_25B", "7 keypoints per person",
         lambda t, o, f: edit_json(t, CAMS, _cut) or {}),
    Case("a video cut mid-stream (header 8, decodes 5)", "ends after image",
         lambda t, o, f: truncated_avi(t, f, "cam02") or {}),
    Case("all videos shorter than the detections", "not used: the videos hold 5",
         lambda t, o, f: [write_video(t / "videos" / f"{c}.mp4", f[c][:5]) for c in CAMS] and {}),
    Case("all videos longer than the detections", "tracked on displacements only",
         lambda t, o, f: [write_video(t / "videos" / f"{c}.mp4", f[c][:12]) for c in CAMS] and {}),
    Case("one video shorter than the others", "different numbers of images",
         lambda t, o, f: write_video(t / "videos" / "cam03.mp4", f["cam03"][:6]) or {}),
    Case("a camera removed from the calibration", "pairs with no camera",
         lambda t, o, f: _calibration_without(t, "cam_04") or {}),
    Case("people: [] in every file of one camera", "nobody detected",
         lambda t, o, f: edit_json(t, ("cam03",), lambda p: []) or {}),
    Case("a camera folder with no files", "no keypoint files",
         lambda t, o, f: [p.unlink() for p in (t / "pose" / "cam03_json").glob("*")] and {}),
    Case("a camera without keypoint folder", "no keypoint files",
         lambda t, o, f: shutil.rmtree(t / "pose" / "cam03_json") or {}),
    Case("frame_rate = 0", "frame_rate",
         lambda t, o, f: edit_config(t, "project", "frame_rate", 0) or {}),
    Case("frame_rate = 'abc'", "frame_rate",
         lambda t, o, f: edit_config(t, "project", "frame_rate", "abc") or {}),
    Case("frame_rate = -60", "frame_rate",
         lambda t, o, f: edit_config(t, "project", "frame_rate", -60) or {}),
    Case("pose_model = 'FOO_99'", "pose_model",
         lambda t, o, f: edit_config(t, "pose", "pose_model", "FOO_99") or {}),
    Case("pose_model = 'HALPE_26' for BODY_25B detections", "25 keypoints per person",
         lambda t, o, f: edit_config(t, "pose", "pose_model", "HALPE_26") or {}),
    Case("frame_range past the videos", "frame_range",
         lambda t, o, f: edit_config(t, "project", "frame_range", [20, 30]) or {}),
    Case("keypoint at +-1e7 px with confidence 0.95", "taken as undetected",
         lambda t, o, f: edit_json(t, ("cam01",), spoil_first([1e7, -1e7, 0.95])) or {}),
    Case("keypoint with NaN", "taken as undetected",
         lambda t, o, f: edit_json(t, ("cam01",), spoil_first([math.nan, 10.0, 0.9])) or {}),
    Case("keypoint with Infinity", "taken as undetected",
         lambda t, o, f: edit_json(t, ("cam01",), spoil_first([math.inf, 10.0, 0.9])) or {}),
    Case("negative confidences", "taken as undetected",
         lambda t, o, f: edit_json(t, ("cam01",), spoil_first([100.0, 100.0, -0.8])) or {}),
    Case("confidences over 1", "taken as undetected",
         lambda t, o, f: edit_json(t, ("cam01",), spoil_first([100.0, 100.0, 3.0])) or {}),
    Case("--out the trial folder", "inside the trial", lambda t, o, f: {"out": t}),
    Case("--out inside the trial", "inside the trial", lambda t, o, f: {"out": t / "videos"}),
    Case("a second, newer calibration TOML", "calibration TOMLs",
         lambda t, o, f: _newer_calibration(t) or {}),
    Case("a zero-byte video", "cam02.mp4",
         lambda t, o, f: (t / "videos" / "cam02.mp4").write_bytes(b"") and {}),
    Case("a video that is not a video", "cam02.mp4",
         lambda t, o, f: (t / "videos" / "cam02.mp4").write_bytes(b"x" * 5000) and {}),
    Case("OUT/overlay is a file", "overlay",
         lambda t, o, f: o.mkdir() or (o / "overlay").write_text("x") and {}),
    Case("OUT/poses.csv is a folder", "poses.csv",
         lambda t, o, f: (o / "poses.csv").mkdir(parents=True) or {}),
    Case("a keypoint file that is not JSON", "json",
         lambda t, o, f: next((t / "pose" / "cam02_json").glob("*.json")).write_text("{") or {}),
    Case("a keypoint file with 'people' missing", "people",
         lambda t, o, f: next((t / "pose" / "cam02_json").glob("*.json")).write_text("{}") or {}),
    Case("no calibration", "calibration", lambda t, o, f: shutil.rmtree(t / "calibration") or {}),
    Case("no videos/", "videos/", lambda t, o, f: shutil.rmtree(t / "videos") or {}),
    Case("no pose/", "pose/", lambda t, o, f: shutil.rmtree(t / "pose") or {}),
    Case("a camera without video", "cam_04",
         lambda t, o, f: _remove(t / "videos" / "cam04.mp4")),
    Case("a broken Config.toml", "Config.toml",
         lambda t, o, f: (t / "Config.toml").write_text("[project\n") or {}),
    Case("a calibration TOML that is not TOML", "toml",
         lambda t, o, f: next((t / "calibration").glob("*.toml")).write_text("[x") or {}),
    Case("--static of a missing folder", "not found",
         lambda t, o, f: {"args": ["--static", str(t / "nope")]}),
]  # fmt: skip


def digests(root: Path, skip: Path | None = None) -> dict[str, str]:
    """SHA-256 of every file under ``root`` (those under ``skip`` left out)."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and (skip is None or skip not in p.parents)
    }


def verdict(code: int, err: str, out: Path, words: str, planted: set[str]) -> tuple[bool, str]:
    """Whether a run's end is handled well (module docstring), and why not."""
    lines = [line for line in err.strip().splitlines() if line]
    if code == 2:
        left = [p for p in out.rglob("*") if p.is_file() and p.name not in planted]
        if len(lines) != 1:
            return False, f"exit 2 with {len(lines)} lines"
        if left and out.exists():
            return False, f"exit 2 leaving {left[0].name}"
        if words.lower() not in lines[0].lower():
            return False, f"exit 2 without '{words}': {lines[0][:90]}"
        return True, "refused: " + lines[0][9:110]
    if code != 0:
        return False, f"exit {code}: {lines[-1][:100] if lines else ''}"
    missing = [n for n in OUTPUTS if not (out / n).is_file()]
    if missing:
        return False, f"exit 0 without {missing[0]}"
    if words and words not in err:
        return False, f"exit 0, no word of '{words}'"
    said = next((line for line in lines if words and words in line), "")
    return True, ("ran: " + said[9:110]) if said else "ran"


Result = tuple[str, bool, str]  # case, handled well, what happened


def run(args: list[str]) -> tuple[int, str]:
    """``kctrack ARGS`` in a subprocess: exit status and stderr."""
    done = subprocess.run([*KCTRACK, *args], capture_output=True, text=True)
    return done.returncode, done.stderr


def start(args: list[str]) -> subprocess.Popen:
    """``kctrack ARGS`` started in the background, its stderr piped."""
    return subprocess.Popen(
        [*KCTRACK, *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        # as from a terminal: a probe started in the background has SIGINT ignored
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def run_cases(base: Path, work: Path, frames: dict, only: str | None) -> list[Result]:
    """Every :data:`CASES` entry on its own copy of ``base``."""
    results = []
    for k, case in enumerate(CASES):
        if only and only not in case.name:
            continue
        trial, out = work / f"case{k:02d}" / "trial", work / f"case{k:02d}" / "out"
        shutil.copytree(base, trial)
        extra = case.setup(trial, out, frames)
        extra = extra if isinstance(extra, dict) else {}
        out = extra.get("out", out)
        planted = {p.name for p in out.rglob("*")} if out.exists() else set()
        before = digests(trial.parent, skip=out if out != trial else None)
        code, err = run(["run", str(trial), "--out", str(out), *extra.get("args", [])])
        good, why = verdict(code, err, out, case.words, planted)
        if digests(trial.parent, skip=out if out != trial else None) != before:
            good, why = False, "an input changed or a file appeared among the inputs"
        results.append((case.name, good, why))
        print(f"{'ok ' if good else 'BAD'} {case.name}: {why}", flush=True)
    return results


def concurrency_cases(base: Path, work: Path) -> list[Result]:
    """Two runs into one OUT, and a run interrupted by SIGINT and SIGTERM."""
    results = []
    for delay in (0.7, 3.0):
        out = work / f"two-{delay}"
        a = start(["run", str(base), "--out", str(out)])
        time.sleep(delay)
        code_b, err_b = run(["run", str(base), "--out", str(out)])
        _, err_a = a.communicate()
        lines = err_b.strip().splitlines()
        refused = len(lines) == 1 and "another kctrack run" in lines[0]
        good = a.returncode == 0 and code_b == 2 and refused
        good = good and all((out / n).is_file() for n in OUTPUTS)
        why = (
            f"first exit {a.returncode}, second exit {code_b}: {lines[-1][9:100] if lines else ''}"
        )
        results.append((f"two runs into one --out, {delay} s apart", good, why))
    for sig in (signal.SIGINT, signal.SIGTERM):
        out = work / f"signal-{sig.name}"
        proc = start(["run", str(base), "--out", str(out)])
        deadline = time.time() + 120
        while time.time() < deadline and not any(out.glob(".subject.urdf.*.tmp")):
            time.sleep(0.05)  # until the run has staged its first output
        proc.send_signal(sig)
        _, err = proc.communicate()
        left = [p.name for p in out.rglob("*")] if out.exists() else []
        good = proc.returncode != 0 and not left and "Traceback" not in err
        results.append((f"{sig.name} during a run", good, f"exit {proc.returncode}, left {left}"))
    for name, good, why in results:
        print(f"{'ok ' if good else 'BAD'} {name}: {why}", flush=True)
    return results


def batch_cases(base: Path, work: Path) -> list[Result]:
    """Resume from every input, figures kept across resumes, --out ROOT, a quiet shutdown."""
    root = work / "session"
    shutil.copytree(base / "calibration", root / "calibration")
    shutil.copy(base / "Config.toml", root / "Config.toml")
    for name in ("P01/P01_static", "P01/T01"):
        shutil.copytree(base / "videos", root / name / "videos")
        shutil.copytree(base / "pose", root / name / "pose")
    out = work / "batch-out"
    results = []
    code, err = run(["batch", str(root), "--out", str(out)])
    first = (out / "summary.csv").read_text() if (out / "summary.csv").is_file() else ""
    results.append(("batch on a session", code == 0 and "Traceback" not in err and ",ok," in first,
                    f"exit {code}"))  # fmt: skip
    code, err = run(["batch", str(root), "--out", str(out)])
    rows = (out / "summary.csv").read_text().splitlines()[1:]
    kept = all(",skipped," in r and ",0,0.0," not in r and ",nan," not in r for r in rows)
    results.append(("a resume keeps each trial's figures", code == 0 and kept, rows[0][:100]))
    edit_config(root, "project", "frame_range", [0, 6])
    code, err = run(["batch", str(root), "--out", str(out)])
    rows = (out / "summary.csv").read_text().splitlines()[1:]
    redone = all(",ok," in r for r in rows)
    results.append(
        ("the session's Config.toml changed: redone", code == 0 and redone, rows[0][:100])
    )
    code, err = run(["batch", str(root), "--out", str(root)])
    lines = err.strip().splitlines()
    results.append(
        ("batch --out ROOT", code == 2 and len(lines) == 1, lines[-1][9:100] if lines else "")
    )
    for name, good, why in results:
        print(f"{'ok ' if good else 'BAD'} {name}: {why}", flush=True)
    return results


def main() -> None:
    """Make the base copy, run every case, print the count."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trial", type=Path, default=TRIAL)
    parser.add_argument("--only", help="only the cases whose name holds these words")
    parser.add_argument("--keep", type=Path, help="keep the cases here")
    parser.add_argument(
        "--groups", default="inputs,concurrency,batch", help="which groups of cases to run"
    )
    args = parser.parse_args()
    if not (args.trial / "videos").is_dir():
        parser.error(f"{args.trial} is not a trial folder (the shared balancing trial)")
    work = args.keep or Path(tempfile.mkdtemp(prefix="kctrack-probe-"))
    work.mkdir(parents=True, exist_ok=True)
    base = work / "base"
    frames = make_base(args.trial, base)
    groups = args.groups.split(",")
    results = run_cases(base, work, frames, args.only) if "inputs" in groups else []
    results += concurrency_cases(base, work) if "concurrency" in groups else []
    results += batch_cases(base, work) if "batch" in groups else []
    good = sum(g for _, g, _ in results)
    print(f"\n{good} of {len(results)} cases handled well")
    if args.keep is None:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()
