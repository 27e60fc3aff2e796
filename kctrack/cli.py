"""The ``kctrack`` command line; each command lives in :mod:`kctrack.commands`.

Bad input exits with status 2 and one line on stderr naming the file and
what is wrong; every output is checked before the work starts and written
all together at the end, or not at all (:mod:`kctrack.outputs`). A bug
exits 1 with one line naming a log file that holds the traceback.
Start-up imports nothing heavy, so ``--help`` answers at once.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path

from kctrack.commands import (
    batch,
    demo,
    evaluate,
    flow,
    init_pose,
    run,
    scale_body,
    simulate,
    track,
)
from kctrack.commands.common import DOCS, tolerant_std_streams

EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``kctrack``."""
    parser = argparse.ArgumentParser(
        prog="kctrack",
        description="Multi-view tracking of articulated bodies (URDF) in 3D.",
        epilog=DOCS,
    )
    from kctrack import __version__

    parser.add_argument("--version", action="version", version=f"kctrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in (track, init_pose, scale_body, run, batch, simulate, flow, evaluate, demo):
        module.add_parser(sub)
    for p in sub.choices.values():
        p.epilog = DOCS
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    print(f"kctrack: warning: {message}", file=sys.stderr)


def _internal_error(exc: BaseException) -> int:
    """One line naming a log that keeps the traceback; exit 1."""
    log = Path(tempfile.gettempdir()) / f"kctrack-error-{time.strftime('%Y%m%d-%H%M%S')}.log"
    try:
        log.write_text("".join(traceback.format_exception(exc)))
        where = f"; the traceback is in {log}"
    except OSError:
        where = ""
    print(
        f"kctrack: internal error ({type(exc).__name__}: {exc}); no output written{where}. "
        "This is a bug in kctrack, not in your input: please report it",
        file=sys.stderr,
    )
    return EXIT_INTERNAL


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status.

    A closed stdout or stderr (``kctrack run ... | head``) ends the messages,
    not the work (:class:`~kctrack.commands.common.ClosedPipeTolerant`).
    """
    with tolerant_std_streams():
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    warnings.showwarning = _one_line_warning
    try:
        args = build_parser().parse_args(argv)
        from kctrack.exceptions import KctrackError
        from kctrack.out_lock import interrupted
        from kctrack.solver.blas import limited_blas

        try:
            try:
                with limited_blas():  # the whole command, workers included
                    return args.func(args)
            except Exception:
                if interrupted():  # whatever a library made of the interruption
                    raise KeyboardInterrupt from None
                raise
        except KctrackError as exc:
            print(f"kctrack: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except OSError as exc:  # a file of the user's that cannot be read or written
            name = f"{exc.filename}: " if exc.filename else ""
            print(f"kctrack: error: {name}{exc.strerror or exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("kctrack: interrupted; no output written", file=sys.stderr)
        return 130
    except SystemExit:
        raise
    except Exception as exc:  # a bug: one line, the traceback in a log
        return _internal_error(exc)


if __name__ == "__main__":
    sys.exit(main())
