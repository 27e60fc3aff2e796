"""One run at a time in an output folder: a lock that the operating system releases.

Two ``kctrack run`` into the same ``--out`` would interleave their staged
files and publish a mix. :func:`locked` takes an exclusive ``flock`` on
``OUT/.kctrack.lock`` (which records the holder's process id) without
waiting: a second run is refused at once, naming the first. The kernel
drops the lock when its process ends, however it ends, so a killed run
never leaves the folder locked; the file itself is removed on the way out.

A SIGTERM inside the block is turned into :class:`Terminated`, so that the
same clean-up that a failure or Ctrl-C runs (staged files removed, nothing
published) runs for it too.
"""

from __future__ import annotations

import fcntl
import os
import signal
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from kctrack.outputs import OutputError

LOCK_NAME = ".kctrack.lock"


class Terminated(KeyboardInterrupt):
    """SIGTERM received: handled as an interruption."""


#: the signals received while a locked block ran (a library may swallow the exception
#: they raise and fail otherwise: trimesh reports a mesh being read as "not a file")
RECEIVED: list[int] = []


def _terminate(signum: int, frame: object) -> None:
    RECEIVED.append(signum)
    raise Terminated()


def _interrupt(signum: int, frame: object) -> None:
    RECEIVED.append(signum)
    raise KeyboardInterrupt()


def interrupted() -> bool:
    """Whether SIGINT or SIGTERM arrived while a locked block ran."""
    return bool(RECEIVED)


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold ``out``'s lock for the block (module docstring); ``out`` is created.

    A block that fails removes ``out`` again if it created it and left it empty.
    """
    created = not out.exists()
    RECEIVED.clear()
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise OutputError(f"cannot write ({exc.strerror})", out) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise OutputError(
                f"another kctrack run (process {holder}) is writing into this folder; "
                "wait for it or give another --out",
                out,
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        previous = signal.signal(signal.SIGTERM, _terminate)
        previous_int = signal.signal(signal.SIGINT, _interrupt)
        try:
            yield
        except BaseException:
            (out / LOCK_NAME).unlink(missing_ok=True)
            if created:
                try:
                    out.rmdir()
                except OSError:  # it holds something that was there or is kept
                    pass
            raise
        finally:
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)
            (out / LOCK_NAME).unlink(missing_ok=True)
    finally:
        os.close(fd)
