"""``kctrack batch``: every trial of a Pose2Sim session tree, in parallel on Dask.

A trial is a folder with ``videos/`` and ``pose/``. Its participant is the
folder that holds it; the participant's static trial is the sibling trial
whose name says static (or ``static_name``). The static trial runs first
and scales the subject; the participant's other trials depend on it in the
task graph and track with its ``subject.urdf``. A participant without a
static trial scales each trial on itself. Each trial's failure is its own:
it is reported with its one-line reason and log, and the others go on.
A trial whose outputs are complete and were made from the same inputs,
options and kctrack version (:mod:`kctrack.trial.resume`) is skipped, and its
earlier figures stay in the summary.
"""

from __future__ import annotations

import csv
import io
import os
import time
import traceback
from collections.abc import Callable
from contextlib import redirect_stderr
from dataclasses import dataclass, field
from pathlib import Path

from kctrack.exceptions import KctrackError
from kctrack.outputs import atomic_write
from kctrack.trial.resume import fingerprint, stored_row, write_stamp

OUTPUTS = ("poses.csv", "keypoints.trc", "angles.mot", "body.bvh", "viewer.html", "report.png")
COLUMNS = (
    "trial", "status", "reason", "frames", "seconds", "keypoint_residual_px",
    "pixels_per_frame", "out", "log",
)  # fmt: skip


@dataclass
class TrialJob:
    """One trial to run: its folder, path relative to the root, and its static trial."""

    path: Path
    relative: Path
    static: TrialJob | None = None
    is_static: bool = False


@dataclass
class TrialResult:
    """One row of the summary."""

    trial: str
    status: str
    reason: str = ""
    frames: int = 0
    seconds: float = 0.0
    keypoint_residual_px: float = float("nan")
    pixels_per_frame: int = 0
    out: str = ""
    log: str = ""
    extra: dict = field(default_factory=dict)


def is_trial(folder: Path) -> bool:
    """A folder with ``videos/`` and ``pose/``."""
    return (folder / "videos").is_dir() and (folder / "pose").is_dir()


def discover(root: str | Path, static_name: str | None = None) -> list[TrialJob]:
    """Every trial under ``root``, each with its participant's static trial (module docstring)."""
    root = Path(root)
    if not root.is_dir():
        raise KctrackError(f"{root}: session folder not found")
    trials = sorted({p.parent for p in root.rglob("videos") if p.is_dir() and is_trial(p.parent)})
    if not trials:
        raise KctrackError(f"{root}: no trial (a folder with videos/ and pose/) under it")
    jobs = {t: TrialJob(t, t.relative_to(root) if t != root else Path(t.name)) for t in trials}
    by_participant: dict[Path, list[TrialJob]] = {}
    for job in jobs.values():
        by_participant.setdefault(job.path.parent, []).append(job)
    for group in by_participant.values():

        def says_static(job: TrialJob) -> bool:
            name = job.path.name.lower()
            return name == static_name.lower() if static_name else "static" in name

        statics = [j for j in group if says_static(j)]
        if statics:
            statics[0].is_static = True
            for job in group:
                if job is not statics[0]:
                    job.static = statics[0]
    return list(jobs.values())


def outputs_among_inputs(jobs: list[TrialJob], out: Path) -> TrialJob | None:
    """The first trial whose outputs ``out/<trial>/`` would land in its own folder, or None."""
    root = out.resolve()
    for job in jobs:
        folder, target = job.path.resolve(), (out / job.relative).resolve()
        if folder == target or folder in target.parents or folder in [root, *root.parents]:
            return job
    return None


def run_one(
    trial: str, relative: str, out: str, urdf: str | None, scale: bool, depends: object = None
) -> TrialResult:
    """Run one trial (in a worker); never raises: failures come back as results."""
    import cv2

    cv2.setNumThreads(1)  # one trial per worker core
    from threadpoolctl import threadpool_limits

    from kctrack.trial.run import RunSettings, run_trial

    if isinstance(depends, TrialResult) and depends.status == "failed":
        return TrialResult(relative, "failed", f"its static trial failed: {depends.reason}")
    if isinstance(depends, TrialResult) and urdf is not None and not Path(urdf).is_file():
        return TrialResult(relative, "failed", f"its static trial wrote no {Path(urdf).name}")
    options = {"urdf": urdf, "scale": scale}
    inputs = fingerprint(Path(trial), options, Path(urdf) if urdf else None)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    log = out_dir / "kctrack.log"
    messages = io.StringIO()
    t0 = time.perf_counter()
    settings = RunSettings(scale=scale, **({"urdf": urdf} if urdf else {}))
    try:
        with redirect_stderr(messages), threadpool_limits(1, user_api="blas"):
            figures = run_trial(trial, out_dir, settings)
        status, reason = "ok", ""
    except KctrackError as exc:
        figures, status, reason = {}, "failed", str(exc)
    except Exception as exc:  # a bug, or an input nothing foresaw: this trial only
        figures, status = {}, "failed"
        reason = f"internal error ({type(exc).__name__}: {exc})"
        messages.write(traceback.format_exc())
    log.write_text(messages.getvalue() + (f"kctrack: error: {reason}\n" if reason else ""))
    result = TrialResult(
        relative,
        status,
        reason,
        int(figures.get("frames", 0)),
        round(time.perf_counter() - t0, 2),
        float(figures.get("keypoint_residual", float("nan"))),
        int(figures.get("pixels", 0)),
        str(out_dir),
        str(log),
    )
    if status == "ok":
        write_stamp(out_dir, inputs, {c: getattr(result, c) for c in COLUMNS})
    return result


def _kept(job: TrialJob, target: Path, urdf: str | None, scale: bool) -> TrialResult | None:
    """The earlier run's row, marked skipped, if ``target`` holds its outputs for these inputs."""
    inputs = fingerprint(job.path, {"urdf": urdf, "scale": scale}, Path(urdf) if urdf else None)
    row = stored_row(target, inputs, OUTPUTS)
    if row is None:
        return None
    kept = TrialResult(**{c: row[c] for c in COLUMNS if c in row})
    kept.status, kept.reason = "skipped", "outputs up to date"
    return kept


def run_batch(
    jobs: list[TrialJob],
    out: Path,
    client: object,
    force: bool = False,
    report: Callable[[TrialResult], None] | None = None,
) -> list[TrialResult]:
    """Submit every job to the Dask ``client`` as a task graph; results as they finish."""
    from distributed import as_completed

    futures, skipped, static_future = [], [], {}
    order = sorted(jobs, key=lambda j: not j.is_static)  # statics first: others depend on them
    for job in order:
        target = out / job.relative
        depends = static_future.get(id(job.static)) if job.static else None
        urdf, scale = None, True
        if job.static is not None:
            urdf, scale = str(out / job.static.relative / "subject.urdf"), False
            if depends is None and not (out / job.static.relative / "subject.urdf").is_file():
                # the static trial was skipped but has no subject: scale on this trial
                urdf, scale = None, True
        # a static trial that runs again may change the subject: its trials run again too
        kept = None if force or depends is not None else _kept(job, target, urdf, scale)
        if kept is not None:
            skipped.append(kept)
            continue
        future = client.submit(
            run_one, str(job.path), str(job.relative), str(target), urdf, scale, depends,
            key=f"trial-{job.relative}", pure=False,
        )  # fmt: skip
        if job.is_static:
            static_future[id(job)] = future
        futures.append(future)
    results = list(skipped)
    for result in skipped:
        if report is not None:
            report(result)
    for future in as_completed(futures):
        result = future.result()
        results.append(result)
        if report is not None:
            report(result)
    return sorted(results, key=lambda r: r.trial)


def write_summary(out: Path, results: list[TrialResult]) -> Path:
    """``OUT/summary.csv`` (contract section 7) and ``OUT/summary.html``, one row per trial."""
    path = out / "summary.csv"
    with atomic_write(path) as handle:
        writer = csv.writer(handle)
        writer.writerow(COLUMNS)
        for r in results:
            writer.writerow([getattr(r, c) for c in COLUMNS])
    colour = {"ok": "#dff5df", "failed": "#f8d7d7", "skipped": "#eeeeee"}
    rows = "".join(
        f"<tr style='background:{colour.get(r.status, '#fff')}'>"
        + "".join(f"<td>{getattr(r, c)}</td>" for c in COLUMNS)
        + "</tr>"
        for r in results
    )
    page = (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>kctrack batch</title></head>"
        "<body style='font:13px sans-serif'><table border='1' cellspacing='0' cellpadding='4'>"
        + "<tr>" + "".join(f"<th>{c}</th>" for c in COLUMNS) + "</tr>" + rows
        + "</table></body></html>"
    )  # fmt: skip
    with atomic_write(out / "summary.html") as handle:
        handle.write(page)
    return path


def memory_limit(workers: int) -> int:
    """Bytes per worker: 80 % of the machine's memory shared out."""
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    return int(0.8 * total / max(workers, 1))
