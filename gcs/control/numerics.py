"""One formula, two number types.

The hot laws (rigid body, Euler kinematics, attitude TSMC, command filter, the inner step) are written
once over components: each component is either a plain float (one vehicle, computed with `math`,
about ten times faster than numpy on 3-vectors) or a numpy array, all of one shape (a batch of agents,
vectorised). `ns(x)` picks the namespace from the type of a component; the formulas use only
operators and the functions below, which mean the same in both namespaces.
"""
from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Union

import numpy as np

Num = Union[float, np.ndarray]  # a component: a float (one vehicle) or an array (a batch)
V3 = tuple[Num, Num, Num]  # a 3-vector by components


def clip_scalar(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def where_scalar(cond: bool, a: float, b: float) -> float:
    return a if cond else b


# The float laws of this module, as `simvehicle.compiled` compiles them (`SCALAR.clip`, `SCALAR.where`).
FLOAT_LAWS = (clip_scalar, where_scalar)


def _clip_array(x: np.ndarray, lo: Num, hi: Num) -> np.ndarray:
    return np.minimum(np.maximum(x, lo), hi)


def _any_array(x: np.ndarray) -> bool:
    return bool(x.any())  # the method: a third of np.any's cost on a small array


SCALAR = SimpleNamespace(
    sin=math.sin, cos=math.cos, tan=math.tan, sqrt=math.sqrt, asin=math.asin, atan2=math.atan2,
    abs=abs, minimum=min, maximum=max, clip=clip_scalar, where=where_scalar, any=bool, copysign=math.copysign, exp=math.exp,
)
ARRAY = SimpleNamespace(
    sin=np.sin, cos=np.cos, tan=np.tan, sqrt=np.sqrt, asin=np.arcsin, atan2=np.arctan2,
    abs=np.abs, minimum=np.minimum, maximum=np.maximum, clip=_clip_array, where=np.where, any=_any_array,
    copysign=np.copysign, exp=np.exp,
)


def ns(x: Num) -> SimpleNamespace:
    """The namespace for a component: numpy for arrays, `math` and builtins for floats."""
    return ARRAY if isinstance(x, np.ndarray) else SCALAR


def split_last(a: np.ndarray) -> tuple[Num, ...]:
    """(..., k) array -> k components: plain floats for a single vector, arrays of shape (...) otherwise."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return tuple(a.tolist())
    return tuple(a[..., i] for i in range(a.shape[-1]))


def split3(a: np.ndarray) -> V3:
    """(..., 3) array -> components (see `split_last`)."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        x, y, z = a.tolist()
        return x, y, z
    return a[..., 0], a[..., 1], a[..., 2]


def stack_last(*c: Num) -> np.ndarray:
    """Stack components of one shape (or floats) into (..., k)."""
    for x in c:
        if isinstance(x, np.ndarray):
            break
    else:
        return np.array(c, dtype=float)
    out = np.empty(np.broadcast(*c).shape + (len(c),))
    for i, x in enumerate(c):
        out[..., i] = x
    return out


def vec3(a: Num, b: Num, c: Num) -> np.ndarray:
    """Stack three components of one shape (or floats) into (..., 3)."""
    if not isinstance(a, np.ndarray) and not isinstance(b, np.ndarray) and not isinstance(c, np.ndarray):
        return np.array((a, b, c), dtype=float)
    out = np.empty(np.broadcast(a, b, c).shape + (3,))
    out[..., 0], out[..., 1], out[..., 2] = a, b, c
    return out


def as_num(x: Num) -> Num:
    """A 0-d array or numpy scalar as a plain float (the fast path); arrays of higher rank unchanged."""
    if isinstance(x, np.ndarray) and x.ndim > 0:
        return x
    return float(x)
