"""What every command shares: the body options, loading the body, progress, number checks.

Kept free of the heavy imports (Pinocchio, numba, OpenCV) so that
``kctrack --help`` and argument errors answer at once; each command imports
what it needs when it runs.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from kctrack.body.body import Body


def _reference() -> Path:
    """``commands.md``, the reference of every command and format, as installed or in the clone."""
    here = Path(__file__).resolve().parents[1]
    installed = here / "docs" / "commands.md"
    return installed if installed.is_file() else here.parent / "docs" / "commands.md"


DOCS = f"every option and file format: {_reference()}"


class ClosedPipeTolerant:
    """A text stream whose reader may go away: a long run keeps working and publishes its outputs.

    ``kctrack run ... 2>&1 | head`` closes the pipe after a few lines; a write
    then raises :class:`BrokenPipeError`. From then on the stream's descriptor
    points at ``os.devnull`` (so that the interpreter's last flush succeeds,
    as Python's documentation on SIGPIPE advises) and writes are dropped.
    """

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.closed_pipe = False

    def _closed(self) -> None:
        self.closed_pipe = True
        try:
            fd = self.stream.fileno()
        except (OSError, ValueError, AttributeError):  # no descriptor (a test's capture)
            return
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, fd)
        finally:
            os.close(devnull)

    def write(self, text: str) -> int:
        """Write ``text``, or drop it once the reader has gone."""
        if not self.closed_pipe:
            try:
                return self.stream.write(text)
            except BrokenPipeError:
                self._closed()
        return len(text)

    def flush(self) -> None:
        """Flush, unless the reader has gone."""
        if not self.closed_pipe:
            try:
                self.stream.flush()
            except BrokenPipeError:
                self._closed()

    def __getattr__(self, name: str) -> object:  # isatty, fileno, encoding...
        return getattr(self.stream, name)


@contextmanager
def tolerant_std_streams() -> Iterator[None]:
    """``sys.stdout`` and ``sys.stderr`` as :class:`ClosedPipeTolerant` streams, restored after."""
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = ClosedPipeTolerant(saved[0]), ClosedPipeTolerant(saved[1])
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved


def body_args(p: argparse.ArgumentParser, required: bool = True) -> None:
    """``--urdf``, ``--package-dir``, ``--fixed-base``."""
    p.add_argument(
        "--urdf",
        required=required,
        default="human",
        help="URDF path, or a bundled name (human, paper_chain, erd_human, panda)",
    )
    p.add_argument(
        "--package-dir",
        action="append",
        default=[],
        help="folder to resolve package:// URIs (repeatable)",
    )
    p.add_argument("--fixed-base", action="store_true", help="fixed base (robot arms)")


def load_body(args: argparse.Namespace) -> Body:
    """The ``--urdf`` body (a path or a bundled name)."""
    from kctrack.body.body import Body
    from kctrack.data import body_urdf

    return Body.from_urdf(body_urdf(args.urdf), args.package_dir, fixed_base=args.fixed_base)


def constraint_args(p: argparse.ArgumentParser) -> None:
    """``--constraint NAME[=VALUE]``, repeatable, checked against the registry at once."""
    from kctrack.solver.constraints import CONSTRAINTS

    p.add_argument(
        "--constraint",
        action="append",
        default=[],
        type=constraint_spec,
        metavar="NAME[=VALUE]",
        help="a constraint in every step beyond the joint limits (repeatable): "
        + "; ".join(f"{name}: {cls.help}" for name, cls in sorted(CONSTRAINTS.items())),
    )


def constraint_spec(text: str) -> str:
    """An argparse type: a known constraint's ``NAME`` or ``NAME=VALUE``."""
    from kctrack.solver.constraints import parse_constraint

    try:
        parse_constraint(text)
    except ValueError as e:  # SettingsError, or a registered constraint's own parse
        raise argparse.ArgumentTypeError(f"{text}: {e}") from None
    return text


def non_negative(text: str) -> float:
    """An argparse type: a number >= 0."""
    value = float(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def frame_count(text: str) -> int:
    """An argparse type: a whole number of frames >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number of frames, got {text}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


class Progress:
    """Progress of a long run on stderr: a bar on a terminal, else a plain line every ~10 %."""

    def __init__(self, enabled: bool, what: str = "images") -> None:
        self.enabled, self.what = enabled, what
        self.tty = sys.stderr.isatty()
        self.t0: float | None = None  # from the first report: set-up before it is not counted
        self._last_line = -1

    def __call__(self, done: int, total: int, result: object = None) -> None:
        """Report ``done`` of ``total`` (and the result's residual, when it has one)."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if self.t0 is None:
            self.t0 = now
        rate = (done - 1) / (now - self.t0) if now > self.t0 else 0.0
        shown = f", {rate:.1f}/s" if rate > 0 else ""  # no rate before a second report
        residual = getattr(result, "residual_median", None)
        tail = f"  residual {residual:.3g} px" if residual is not None else ""
        if self.tty:
            width = 30
            filled = int(width * done / max(total, 1))
            sys.stderr.write(
                f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {self.what} "
                f"{shown[2:]:>7}{tail}"
            )
            if done == total:
                sys.stderr.write("\n")
        else:
            step = max(total // 10, 1)
            if done // step != self._last_line or done == total:
                self._last_line = done // step
                sys.stderr.write(f"kctrack: {done}/{total} {self.what}{shown}{tail}\n")
        sys.stderr.flush()
