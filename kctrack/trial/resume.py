"""When ``kctrack batch`` may keep a trial's earlier outputs: a fingerprint of what shaped them.

A trial's result depends on its own files, its calibration folder, every
``Config.toml`` of the cascade above it (trial, participant, session),
the subject URDF its static trial wrote, kctrack's version and the run's
options. On success the worker writes ``OUT/<trial>/.kctrack-run.json``: the
fingerprint (SHA-256 over each input's path, size and modification time,
and the subject URDF's bytes) and the summary row. A later batch keeps the
outputs only when every output exists and the fingerprint is the same, and
then reports the stored row's figures.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from kctrack.outputs import atomic_write
from kctrack.trial.layout import calibration_folder, config_files

STAMP = ".kctrack-run.json"


def input_files(trial: Path) -> list[Path]:
    """The files a run of ``trial`` reads: its own, its calibration folder's, the Config cascade."""
    files = {p for p in trial.rglob("*") if p.is_file()}
    calib = calibration_folder(trial)
    if calib is not None:
        files |= {p for p in calib.glob("*") if p.is_file()}
    files |= set(config_files(trial))
    return sorted(files)


def fingerprint(trial: Path, options: dict[str, object], subject: Path | None) -> str:
    """SHA-256 of the inputs (module docstring), the options and kctrack's version."""
    from kctrack import __version__

    digest = hashlib.sha256()
    digest.update(json.dumps({"version": __version__, **options}, sort_keys=True).encode())
    for path in input_files(trial):
        stat = path.stat()
        digest.update(f"{path}\0{stat.st_size}\0{stat.st_mtime_ns}\n".encode())
    if subject is not None and subject.is_file():
        digest.update(hashlib.sha256(subject.read_bytes()).digest())
    return digest.hexdigest()


def write_stamp(out: Path, key: str, row: dict[str, object]) -> None:
    """Record a successful run's fingerprint and summary row in ``out``."""
    with atomic_write(out / STAMP) as handle:
        json.dump({"fingerprint": key, "row": row}, handle)


def stored_row(out: Path, key: str, outputs: tuple[str, ...]) -> dict[str, object] | None:
    """The earlier run's row in ``out`` if its outputs are all there and had these inputs."""
    if not all((out / name).is_file() for name in outputs):
        return None
    try:
        stamp = json.loads((out / STAMP).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(stamp, dict) or stamp.get("fingerprint") != key:
        return None
    row = stamp.get("row")
    return row if isinstance(row, dict) else None
