"""Exceptions raised by kctrack.

Every error derives from :class:`KctrackError`; the subclasses carry the
context a user needs to fix the input (the file, the unknown name together
with the known ones, the joint and its limits).
"""

from __future__ import annotations

from collections.abc import Iterable


class KctrackError(Exception):
    """Root of every error kctrack raises on purpose."""


class InputError(KctrackError):
    """A user-supplied file or value is missing or malformed.

    The message names the offending file (when there is one) and what is
    wrong with it, in one line.
    """

    def __init__(self, message: str, path: object | None = None) -> None:
        self.path = None if path is None else str(path)
        super().__init__(f"{self.path}: {message}" if self.path else message)


class SettingsError(KctrackError, ValueError):
    """A setting (an option's value) out of its range."""


class UrdfError(InputError):
    """A URDF that does not parse or cannot be turned into a model."""


class MeshNotFound(InputError):
    """A mesh referenced by a URDF could not be located."""


class CalibrationError(InputError):
    """A calibration TOML that is malformed or unsupported."""


class ObservationError(InputError):
    """An observation table that is malformed."""


class PoseTableError(InputError):
    """A pose CSV that is malformed or misses a joint column."""


class UnknownName(KctrackError, KeyError):
    """A name (joint, camera, link) that the model does not know."""

    def __init__(self, kind: str, name: str, known: Iterable[str]) -> None:
        self.kind, self.name, self.known = kind, name, sorted(known)
        shown = ", ".join(self.known[:12]) + (" ..." if len(self.known) > 12 else "")
        super().__init__(f"unknown {kind} {name!r}; known: {shown}")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class PointsBehindCamera(KctrackError):
    """Points at or behind a camera's image plane were asked to be projected."""


class NoSolutionFound(KctrackError):
    """The QP solver failed to return a solution."""
