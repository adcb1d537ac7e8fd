"""The one set of number checks for values that enter from files, flags and arrays.

Each raises :class:`~cildrive.core.errors.ConfigError` (or the error type given, e.g.
``ValueError`` for the simulator's array inputs) with ``key: reason``, so configs, loaders
and the simulator's inputs report a bad number the same way. ``bool`` is never a number
here, though Python treats it as one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cildrive.core.errors import ConfigError


def is_number(value: Any) -> bool:
    """An int or float (not a bool) that is finite (an int too large for a float is not)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # e.g. 10**400, which YAML reads from 400 digits
        return False


def finite(value: Any, key: str, *, error: type[Exception] = ConfigError) -> float:
    """``value`` as a float if it is a finite number; else ``error("key: ...")``."""
    if not is_number(value):
        raise error(f"{key}: must be a finite number, got {value!r}")
    return float(value)


def in_range(value: Any, key: str, *, low: float | None = None, high: float | None = None,
             low_open: bool = False, high_open: bool = False,
             error: type[Exception] = ConfigError) -> float:
    """``value`` if it is a finite number within the bounds (closed unless ``*_open``)."""
    v = finite(value, key, error=error)
    bad_low = low is not None and (v <= low if low_open else v < low)
    bad_high = high is not None and (v >= high if high_open else v > high)
    if bad_low or bad_high:
        lo = "" if low is None else f"{'(' if low_open else '['}{low}"
        hi = "" if high is None else f"{high}{')' if high_open else ']'}"
        if low is not None and high is not None:
            what = f"in {lo}, {hi}"
        elif low is not None:
            what = f"{'>' if low_open else '>='} {low}"
        else:
            what = f"{'<' if high_open else '<='} {high}"
        raise error(f"{key}: must be {what}, got {value!r}")
    return v


def positive(value: Any, key: str, *, error: type[Exception] = ConfigError) -> float:
    """``value`` if it is a finite number > 0."""
    return in_range(value, key, low=0.0, low_open=True, error=error)


def non_negative(value: Any, key: str, *, error: type[Exception] = ConfigError) -> float:
    """``value`` if it is a finite number >= 0."""
    return in_range(value, key, low=0.0, error=error)


def integer(value: Any, key: str, *, low: int | None = None, high: int | None = None,
            error: type[Exception] = ConfigError) -> int:
    """``value`` if it is an int (not a bool) within ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(f"{key}: must be an integer, got {value!r}")
    in_range(value, key, low=low, high=high, error=error)
    return value


def all_finite(array: Any, key: str, *, error: type[Exception] = ConfigError) -> np.ndarray:
    """``array`` as a float64 array if every element is finite; else one line with the count."""
    a = np.asarray(array, dtype=np.float64)
    bad = int(np.count_nonzero(~np.isfinite(a)))
    if bad:
        raise error(f"{key}: {bad} of {a.size} values are not finite (NaN or infinite)")
    return a
