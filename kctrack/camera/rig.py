"""A rig: the calibrated cameras of a recording, looked up by name, in file order."""

from __future__ import annotations

from collections.abc import Iterator, Sequence

from kctrack.camera.camera import Camera
from kctrack.exceptions import CalibrationError, UnknownName


class Rig:
    """Calibrated cameras, looked up by name, in file order."""

    def __init__(self, cameras: Sequence[Camera], ignored: Sequence[str] = ()) -> None:
        self.cameras = list(cameras)
        #: tables of the calibration file that look like cameras but have no 'matrix'
        self.ignored = list(ignored)
        names = [c.name for c in self.cameras]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise CalibrationError(f"duplicate camera name(s): {', '.join(sorted(dup))}")
        self._index = {n: k for k, n in enumerate(names)}

    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self) -> Iterator[Camera]:
        return iter(self.cameras)

    def __getitem__(self, name: str) -> Camera:
        return self.cameras[self.index(name)]

    @property
    def names(self) -> list[str]:
        """Camera names in file order."""
        return [c.name for c in self.cameras]

    def index(self, name: str) -> int:
        """Position of camera ``name``; :class:`UnknownName` if absent."""
        try:
            return self._index[name]
        except KeyError:
            raise UnknownName("camera", name, self._index) from None
