from __future__ import annotations

from pathlib import Path

import pytest

from kctrack import Body
from kctrack.data import body_urdf

BODIES = {
    "paper_chain": dict(fixed_base=False),
    "human": dict(fixed_base=False),
    "erd_human": dict(fixed_base=False),
    "panda": dict(fixed_base=True),
    "human_fixed": dict(fixed_base=True),
    "mimic_toy": dict(fixed_base=False),  # a mimic joint ordered before its parent
    "toy_continuous": dict(fixed_base=False),  # continuous, prismatic and mimic joints
}

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def body_cache() -> dict[str, Body]:
    return {}


def load_body(cache: dict[str, Body], name: str) -> Body:
    if name not in cache:
        local = DATA / f"{name}.urdf"
        urdf = local if local.is_file() else body_urdf(name.replace("_fixed", ""))
        cache[name] = Body.from_urdf(urdf, **BODIES[name])
    return cache[name]


@pytest.fixture(params=sorted(BODIES))
def any_body(request, body_cache) -> Body:
    return load_body(body_cache, request.param)
