"""Input checks shared by the package: arrays of numbers become float64 vectors without a
copy where they already are (any stride), and anything else is a ValueError."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def vector(data: Any, name: str = "data") -> np.ndarray:
    """`data` as a one-dimensional float64 array: the array itself (any stride) when it is
    native float64 already, a converted copy for other real dtypes; ValueError otherwise."""
    try:
        a = np.asarray(data)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: not an array of numbers ({e})") from None
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{name}: must be real numbers, got dtype {a.dtype}")
    if a.ndim != 1:
        raise ValueError(f"{name}: must be one-dimensional, got shape {a.shape}")
    if a.dtype != np.dtype(np.float64):
        a = a.astype(np.float64)
    return a


def positive(value: Any, name: str) -> float:
    """`value` as a positive finite float; ValueError otherwise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a number") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} = {v}: must be a positive number")
    return v
