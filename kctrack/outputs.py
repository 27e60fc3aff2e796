"""Writing outputs safely: all or none, never over an input, never over something not a file.

Every output of a command is written to a temporary file beside it and
renamed over its path only once the whole command has succeeded
(:func:`outputs`): a failure anywhere leaves no output, new or partial.
:func:`check_outputs` refuses, before any work, an output that names an
input, one that exists and is not a regular file (a symlink, a device, a
folder) and one whose folder cannot be written.
"""

from __future__ import annotations

import contextvars
import os
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from kctrack.exceptions import InputError


class OutputError(InputError):
    """An output that cannot or must not be written."""


#: the temporary files of the command under way: (temporary, final) pairs
_PENDING: contextvars.ContextVar[list[tuple[Path, Path]] | None] = contextvars.ContextVar(
    "kctrack_pending_outputs", default=None
)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _publish(tmp: Path, path: Path) -> None:
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600: give the file the usual mode
    os.replace(tmp, path)


@contextmanager
def outputs() -> Iterator[None]:
    """Defer every :func:`atomic_write` inside until the block succeeds; on failure, none."""
    pending: list[tuple[Path, Path]] = []
    token = _PENDING.set(pending)
    try:
        yield
    except BaseException:
        for tmp, _ in pending:
            tmp.unlink(missing_ok=True)
        raise
    finally:
        _PENDING.reset(token)
    try:
        for tmp, path in pending:
            _publish(tmp, path)
    except OSError as exc:
        for tmp, _ in pending:
            tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write ({exc.strerror})", path) from None


@contextmanager
def atomic_write(path: str | Path, mode: str = "w") -> Iterator[IO]:
    """Open a temporary file beside ``path``; it becomes ``path`` on success only.

    Inside :func:`outputs`, the rename waits for the whole block. Errors name
    ``path``, never the temporary file.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"cannot write ({exc.strerror})", path) from None
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, mode) as handle:
            yield handle
        pending = _PENDING.get()
        if pending is None:
            _publish(tmp, path)
        else:
            pending.append((tmp, path))
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write ({exc.strerror})", path) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextmanager
def silenced_stderr() -> Iterator[None]:
    """Native libraries' own lines on stderr (urdfdom, ffmpeg) go nowhere inside the block.

    kctrack says what went wrong in its own one line; the C++ and ffmpeg
    messages that precede it only confuse. Python's ``sys.stderr`` is flushed
    first and restored after.
    """
    import sys

    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no file descriptor 2 (embedded interpreters): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def check_outputs(
    outputs: Iterable[str | Path | None], inputs: Iterable[str | Path | None]
) -> None:
    """Refuse outputs that would overwrite an input, a non-file, each other, or can't be written."""
    ins = [Path(p) for p in inputs if p is not None]
    seen: list[Path] = []
    for out in (Path(p) for p in outputs if p is not None):
        if out.is_symlink() or (out.exists() and not out.is_file()):
            raise OutputError("exists and is not a regular file; give another output path", out)
        for src in ins:
            if src.exists() and out.exists() and os.path.samefile(src, out):
                raise OutputError(f"would overwrite the input {src}", out)
            if src.resolve() == out.resolve():
                raise OutputError(f"would overwrite the input {src}", out)
        if any(out.resolve() == other.resolve() for other in seen):
            raise OutputError("given as two outputs", out)
        seen.append(out)
        folder = out.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir():
            raise OutputError(f"{folder} is not a folder", out)
        if not os.access(folder, os.W_OK | os.X_OK):
            raise OutputError(f"the folder {folder} cannot be written", out)
