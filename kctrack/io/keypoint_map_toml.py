"""The keypoint map TOML of contract section 5: ``[[keypoint]]`` tables."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import tomli_w

from kctrack.body.body import Body
from kctrack.exceptions import InputError
from kctrack.keypoints.keypoint_map import KeypointMap, named_map
from kctrack.outputs import atomic_write


def read_keypoint_map(path: str | Path) -> KeypointMap:
    """Read a map TOML: each entry needs ``index`` and ``frame``; ``name``, ``offset`` optional."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"not a readable keypoint map TOML ({exc})", path) from None
    entries = doc.get("keypoint")
    if not isinstance(entries, list) or not entries:
        raise InputError("no [[keypoint]] tables", path)
    names, indices, frames, offsets = [], [], [], []
    for k, e in enumerate(entries):
        where = f"keypoint {k + 1}"
        if not isinstance(e, dict) or "index" not in e or "frame" not in e:
            raise InputError(f"{where}: needs 'index' and 'frame'", path)
        if not isinstance(e["index"], int) or isinstance(e["index"], bool) or e["index"] < 0:
            raise InputError(f"{where}: 'index' must be a whole number >= 0", path)
        if not isinstance(e["frame"], str):
            raise InputError(f"{where}: 'frame' must be a joint or link name", path)
        offset = e.get("offset", [0.0, 0.0, 0.0])
        try:
            offset = np.asarray(offset, dtype=float).reshape(3)
        except (TypeError, ValueError):
            raise InputError(f"{where}: 'offset' must be 3 numbers [m]", path) from None
        if not np.all(np.isfinite(offset)):
            raise InputError(f"{where}: 'offset' must be finite", path)
        names.append(str(e.get("name", f"kp{e['index']}")))
        indices.append(e["index"])
        frames.append(e["frame"])
        offsets.append(offset)
    return KeypointMap(
        tuple(names), np.array(indices, np.int64), tuple(frames), np.array(offsets), str(path)
    )


def write_keypoint_map(path: str | Path, kmap: KeypointMap) -> None:
    """Write ``kmap`` as the contract's TOML."""
    doc = {
        "keypoint": [
            {"name": n, "index": int(i), "frame": f, "offset": [float(x) for x in o]}
            for n, i, f, o in zip(kmap.names, kmap.indices, kmap.frames, kmap.offsets, strict=True)
        ]
    }
    with atomic_write(path, "wb") as handle:
        tomli_w.dump(doc, handle)


def load_keypoint_map(spec: str | Path, body: Body) -> KeypointMap:
    """A map from a TOML path or a bundled skeleton name (``BODY_25B``, ``HALPE_26``, ...)."""
    path = Path(spec)
    if path.suffix.lower() == ".toml" or path.is_file():
        if not path.is_file():
            raise InputError("keypoint map file not found", path)
        return read_keypoint_map(path)
    return named_map(str(spec), body)
