"""Input validation helpers shared by every configuration object.

Every error names the offending field and the allowed range, as the project
standard demands; nothing is silently clipped here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type or out of range."""


def check_number(name: str, value: Any, allowed: str = "") -> float:
    """``value`` as float when it is a real number (int, float, a numpy scalar or 0-d array of
    them); a string, a bool or anything else is a ConfigError naming ``name`` (``float("20")``
    and ``float(True)`` would pass it silently). ``allowed``: the range for the message."""
    ok = not isinstance(value, (bool, np.bool_, str, bytes)) and not (
        isinstance(value, np.ndarray) and (value.ndim != 0 or value.dtype.kind not in "iuf"))
    if ok:
        try:
            return float(value)
        except (TypeError, ValueError):
            pass
    where = f" in {allowed}" if allowed else ""
    raise ConfigError(f"{name} must be a real number{where}, got {type(value).__name__} {value!r}")


def check_finite(name: str, value: Any, allowed: str = "") -> float:
    v = check_number(name, value, allowed)
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite{' (' + allowed + ')' if allowed else ''}, got {v!r}")
    return v


def check_range(
    name: str,
    value: Any,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
) -> float:
    """Return ``value`` as float, raising ConfigError naming ``name`` and the range (a string, a
    bool, NaN or infinity is refused too)."""
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    rng = f"{'(' if lo_open or lo is None else '['}{lo_s}, {hi_s}{')' if hi_open or hi is None else ']'}"
    u = f" {unit}" if unit else ""
    v = check_finite(name, value, rng + u)
    bad = (lo is not None and (v < lo or (lo_open and v == lo))) or (
        hi is not None and (v > hi or (hi_open and v == hi))
    )
    if bad:
        raise ConfigError(f"{name} = {v:g}{u} is outside the allowed range {rng}{u}")
    return v


def check_int(name: str, value: Any, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as int when it is an integer (a Python or numpy integer, not a bool) in [lo, hi];
    otherwise a ConfigError naming ``name`` and the range (2.5 is not silently 2, "3" not 3)."""
    rng = f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"{name} must be an integer in {rng}, got {type(value).__name__} {value!r}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ConfigError(f"{name} = {v} is outside the allowed range {rng}")
    return v


def check_positive(name: str, value: Any, unit: str = "") -> float:
    return check_range(name, value, 0.0, None, lo_open=True, unit=unit)


MU_MIN_OPEN = 0.0
MU_MAX = 1.5


def check_mu(name: str, value: Any) -> float:
    """Road friction coefficients live in (0, 1.5]."""
    return check_range(name, value, MU_MIN_OPEN, MU_MAX, lo_open=True)


def reject_unknown_keys(cls: type, data: Mapping[str, Any], where: str) -> None:
    allowed = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(
            f"unknown key(s) {unknown} in {where}; allowed keys: {sorted(allowed)}"
        )
