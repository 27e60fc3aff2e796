"""Embree 4, called directly: an instanced scene of static part meshes, and packet queries.

embreex ships Embree 4's shared library but binds only single-ray queries
(``rtcIntersect1``) on separate scenes. Its library is loaded here with
:mod:`ctypes` to use two more of Embree's features:

- **instancing**: each part's triangles live in their own static scene (its
  BVH is built once, in the part frame ``i``); a top-level scene holds one
  instance per part whose transform is the part's placement ``oMi``. A new
  pose only updates the instance transforms and rebuilds the top-level BVH
  over the parts' boxes, which takes microseconds;
- **ray packets**: ``rtcIntersect8`` traverses 8 rays at a time (a camera's
  neighbouring pixels, coherent rays). On the development machine (AMD EPYC,
  AVX-512) it casts the benchmark's rays 8-17 % faster than 16-ray packets,
  with identical hits.

The compiled loops call Embree through :func:`call4`, which takes the C
function's address as a run-time argument, so that numba can cache them.
Struct layouts and enum values are those of Embree 4's public headers
(``rtcore_ray.h``, ``rtcore_common.h``, ``rtcore_geometry.h``).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import glob
import os
import weakref
from collections.abc import Callable
from ctypes import c_float, c_int, c_size_t, c_uint, c_void_p

import numba
import numpy as np
from llvmlite import ir
from numba.extending import intrinsic

from kctrack.exceptions import KctrackError

# enum values from Embree 4's headers
GEOMETRY_TYPE_TRIANGLE = 0
GEOMETRY_TYPE_INSTANCE = 121
BUFFER_TYPE_INDEX, BUFFER_TYPE_VERTEX = 0, 1
FORMAT_UINT3, FORMAT_FLOAT3 = 0x5003, 0x9003
FORMAT_FLOAT3X4_COLUMN_MAJOR = 0x9234
SCENE_FLAG_DYNAMIC, SCENE_FLAG_ROBUST = 1 << 0, 1 << 2
BUILD_QUALITY_LOW = 0
INTERSECT_CONTEXT_FLAG_COHERENT = 1
FEATURE_FLAGS_ALL = 0xFFFFFFFF
INVALID_ID = 0xFFFFFFFF
_ZERO, _FORMAT_XFM = np.uint64(0), np.uint64(FORMAT_FLOAT3X4_COLUMN_MAJOR)

# RTCRayHit8 as 32-bit words: 12 ray fields, then the hit's, each an array of PACKET lanes.
# The compiled kernels capture these at compile time: after changing one, delete the
# numba cache (kctrack/association/__pycache__/*.nb[ic]).
PACKET = 8
RAY_ORG = 0  # org_x, org_y, org_z
RAY_TNEAR = 3 * PACKET
RAY_DIR = 4 * PACKET  # dir_x, dir_y, dir_z
RAY_TIME = 7 * PACKET
RAY_TFAR = 8 * PACKET
RAY_MASK = 9 * PACKET
RAY_ID = 10 * PACKET
RAY_FLAGS = 11 * PACKET
HIT_PRIM_ID = 17 * PACKET  # after Ng_x, Ng_y, Ng_z, u, v
HIT_GEOM_ID = 18 * PACKET
HIT_INST_ID = 19 * PACKET
#: words allocated per packet: room for instPrimID and a larger instance stack too
PACKET_WORDS = 24 * PACKET


def _library_candidates() -> list[str]:
    """Paths where an Embree 4 shared library may be: embreex's wheel first, then the system."""
    import embreex

    package = os.path.dirname(embreex.__file__)
    site = os.path.dirname(package)
    patterns = [
        os.path.join(site, "embreex.libs", "*embree4*"),  # Linux and Windows wheels
        os.path.join(package, ".dylibs", "*embree4*"),  # macOS wheels
        os.path.join(package, "*embree4*"),
    ]
    found = sorted(p for pattern in patterns for p in glob.glob(pattern))
    system = ctypes.util.find_library("embree4")
    return found + ([system] if system else [])


def _load_library() -> ctypes.CDLL:
    candidates = _library_candidates()
    errors = []
    for path in candidates:
        try:
            lib = ctypes.CDLL(path)
        except OSError as exc:
            errors.append(f"{path}: {exc}")
            continue
        if hasattr(lib, "rtcIntersect8") and hasattr(lib, "rtcSetGeometryInstancedScene"):
            return lib
        errors.append(f"{path}: not Embree 4 (no rtcIntersect8)")
    raise KctrackError(
        "cannot load Embree 4's shared library (looked in the embreex package and the system"
        + (f"; {'; '.join(errors)}" if errors else ": nothing found")
        + "); reinstall embreex"
    )


_LIB = _load_library()


def _fn(name: str, restype: object, *argtypes: object) -> ctypes._CFuncPtr:
    f = getattr(_LIB, name)
    f.restype = restype
    f.argtypes = list(argtypes)
    return f


_P = c_void_p
rtcNewDevice = _fn("rtcNewDevice", _P, ctypes.c_char_p)
rtcReleaseDevice = _fn("rtcReleaseDevice", None, _P)
rtcGetDeviceError = _fn("rtcGetDeviceError", c_int, _P)
rtcNewScene = _fn("rtcNewScene", _P, _P)
rtcReleaseScene = _fn("rtcReleaseScene", None, _P)
rtcSetSceneFlags = _fn("rtcSetSceneFlags", None, _P, c_int)
rtcSetSceneBuildQuality = _fn("rtcSetSceneBuildQuality", None, _P, c_int)
rtcCommitScene = _fn("rtcCommitScene", None, _P)
rtcNewGeometry = _fn("rtcNewGeometry", _P, _P, c_int)
rtcReleaseGeometry = _fn("rtcReleaseGeometry", None, _P)
rtcSetNewGeometryBuffer = _fn(
    "rtcSetNewGeometryBuffer", _P, _P, c_int, c_uint, c_int, c_size_t, c_size_t
)
rtcCommitGeometry = _fn("rtcCommitGeometry", None, _P)
rtcAttachGeometry = _fn("rtcAttachGeometry", c_uint, _P, _P)
rtcSetGeometryInstancedScene = _fn("rtcSetGeometryInstancedScene", None, _P, _P)
rtcSetGeometryTransform = _fn("rtcSetGeometryTransform", None, _P, c_uint, c_int, _P)

#: addresses of the C functions the compiled loops call
INTERSECT = ctypes.cast(_LIB.rtcIntersect8, c_void_p).value  # packets of PACKET rays
SET_TRANSFORM = ctypes.cast(_LIB.rtcSetGeometryTransform, c_void_p).value
COMMIT_GEOMETRY = ctypes.cast(_LIB.rtcCommitGeometry, c_void_p).value


def _call_codegen(arity: int) -> Callable:
    """Code for ``call(address, a, ...)``: call ``void f(a, ...)`` at ``address``, 64-bit words."""

    def codegen(context, builder, signature, args):  # numba's lowering hook
        word = ir.IntType(64)
        fnty = ir.FunctionType(ir.VoidType(), [word] * arity)
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()), args[1:])
        return context.get_dummy_value()

    return codegen


_WORD = numba.types.uint64


@intrinsic
def call1(typingctx, address, a):  # numba's typing hook
    """Compiled code only: ``f(a)`` for the C function ``void f(a)`` at ``address``."""
    return numba.types.void(_WORD, _WORD), _call_codegen(1)


@intrinsic
def call4(typingctx, address, a, b, c, d):  # numba's typing hook
    """Compiled code only: ``f(a, b, c, d)`` for the C function at ``address``."""
    return numba.types.void(_WORD, *(_WORD,) * 4), _call_codegen(4)


def aligned_words(n: int, alignment: int = 64) -> np.ndarray:
    """A zeroed float32 array of ``n`` words whose data starts on an ``alignment``-byte boundary."""
    raw = np.zeros(n + alignment // 4, np.float32)
    skip = (-raw.ctypes.data % alignment) // 4
    return raw[skip : skip + n]


class InstancedScene:
    """A top-level Embree scene with one instance of each part's static triangle scene.

    ``meshes`` are (vertices (V, 3), faces (F, 3)) in each part's frame; the
    instance id Embree reports for a hit is the part's index.
    """

    def __init__(self, meshes: list[tuple[np.ndarray, np.ndarray]]) -> None:
        self.device = rtcNewDevice(None)
        if not self.device:
            raise KctrackError("Embree could not create a device on this machine")
        self._parts: list[int] = []
        self._instances: list[int] = []
        for vertices, faces in meshes:
            scene = rtcNewScene(self.device)
            rtcSetSceneFlags(scene, SCENE_FLAG_ROBUST)  # watertight: no ray slips through
            geom = rtcNewGeometry(self.device, GEOMETRY_TYPE_TRIANGLE)
            _fill(geom, BUFFER_TYPE_VERTEX, FORMAT_FLOAT3, c_float, vertices)
            _fill(geom, BUFFER_TYPE_INDEX, FORMAT_UINT3, c_uint, faces)
            rtcCommitGeometry(geom)
            rtcAttachGeometry(scene, geom)
            rtcReleaseGeometry(geom)
            rtcCommitScene(scene)
            self._parts.append(scene)
        self.top = rtcNewScene(self.device)
        rtcSetSceneFlags(self.top, SCENE_FLAG_DYNAMIC | SCENE_FLAG_ROBUST)
        rtcSetSceneBuildQuality(self.top, BUILD_QUALITY_LOW)  # rebuilt at every pose
        for k, scene in enumerate(self._parts):
            inst = rtcNewGeometry(self.device, GEOMETRY_TYPE_INSTANCE)
            rtcSetGeometryInstancedScene(inst, scene)
            if rtcAttachGeometry(self.top, inst) != k:
                raise KctrackError("Embree numbered the part instances unexpectedly")
            self._instances.append(inst)
        self.instances = np.array(self._instances, dtype=np.uint64)
        self._transforms = np.zeros((len(meshes), 12), np.float32)
        error = rtcGetDeviceError(self.device)
        if error:
            raise KctrackError(f"Embree failed to build the part scenes (error code {error})")
        self.arguments = aligned_words(16)  # RTCIntersectArguments, coherent rays
        self.arguments.view(np.uint32)[:2] = (INTERSECT_CONTEXT_FLAG_COHERENT, FEATURE_FLAGS_ALL)
        weakref.finalize(self, _release, self.device, self.top, self._parts, self._instances)

    def set_placements(self, R: np.ndarray, t: np.ndarray) -> None:
        """Place the parts: rotations ``R`` (P, 3, 3) and translations ``t`` (P, 3) of ``oMi``."""
        xfm = self._transforms  # 3x4 column major: R's columns, then t
        xfm[:, :9] = R.transpose(0, 2, 1).reshape(-1, 9)
        xfm[:, 9:] = t
        _set_transforms(SET_TRANSFORM, COMMIT_GEOMETRY, self.instances, xfm)
        rtcCommitScene(self.top)


def _fill(geom: int, kind: int, fmt: int, ctype: type, values: np.ndarray) -> None:
    """Copy ``values`` (n, 3) into a new Embree buffer of the geometry (Embree pads it)."""
    address = rtcSetNewGeometryBuffer(geom, kind, 0, fmt, 12, len(values))
    if not address:
        raise KctrackError("Embree could not allocate a geometry buffer")
    view = np.ctypeslib.as_array(ctypes.cast(address, ctypes.POINTER(ctype)), (len(values), 3))
    view[:] = values


def _release(device: int, top: int, parts: list[int], instances: list[int]) -> None:
    for inst in instances:
        rtcReleaseGeometry(inst)
    rtcReleaseScene(top)
    for scene in parts:
        rtcReleaseScene(scene)
    rtcReleaseDevice(device)


@numba.njit(
    (numba.uint64, numba.uint64, numba.uint64[::1], numba.float32[:, ::1]),
    cache=True,
    nogil=True,
)
def _set_transforms(set_transform, commit, instances, xfm):  # pragma: no cover - compiled
    for k in range(len(instances)):
        call4(set_transform, instances[k], _ZERO, _FORMAT_XFM, numba.uint64(xfm[k:].ctypes.data))
        call1(commit, instances[k])
