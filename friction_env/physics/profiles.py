"""Time profiles for maneuver inputs: a constant, breakpoints, or a function of time."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Union

import numpy as np

from .._validate import ConfigError, check_finite


@dataclass(frozen=True)
class Profile:
    """Piecewise-linear (``interp="linear"``) or zero-order-hold (``"step"``) profile.

    Before the first breakpoint the first value holds; after the last, the last value.
    """

    times_s: tuple[float, ...]
    values: tuple[float, ...]
    interp: str = "linear"

    def __post_init__(self) -> None:
        t = tuple(check_finite(f"times_s[{i}]", v) for i, v in enumerate(self.times_s))
        v = tuple(check_finite(f"values[{i}]", x) for i, x in enumerate(self.values))
        if len(t) == 0 or len(t) != len(v):
            raise ConfigError(f"profile needs equally many times_s and values (>= 1), got {len(t)} and {len(v)}")
        for i in range(1, len(t)):
            if not t[i] > t[i - 1]:
                raise ConfigError(
                    f"profile times_s must be strictly increasing; "
                    f"times_s[{i}] = {t[i]:g} <= times_s[{i-1}] = {t[i-1]:g}"
                )
        if self.interp not in ("linear", "step"):
            raise ConfigError(f"profile interp = {self.interp!r}; allowed: 'linear', 'step'")
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "values", v)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        tt = np.asarray(self.times_s)
        vv = np.asarray(self.values)
        t = np.asarray(t, dtype=float)
        if self.interp == "linear":
            return np.interp(t, tt, vv)
        idx = np.searchsorted(tt, t, side="right") - 1
        return vv[np.clip(idx, 0, len(vv) - 1)]


ProfileSpec = Union[float, int, Profile, np.ndarray, Callable[[np.ndarray], Any], tuple, list]


def ramp(t0_s: float, t1_s: float, v0: float, v1: float) -> Profile:
    """Linear ramp from v0 at t0_s to v1 at t1_s (e.g. the Fig. 7 steer ramp)."""
    return Profile((t0_s, t1_s), (v0, v1))


def sample(name: str, spec: ProfileSpec, t: np.ndarray, lo: float, hi: float, unit: str) -> np.ndarray:
    """Evaluate a profile on the grid t, checking finiteness and the range [lo, hi]."""
    if isinstance(spec, bool):
        raise ConfigError(f"{name} must be a number, a Profile, an (n, 2) array or a function of time")
    if isinstance(spec, (int, float, np.floating, np.integer)):
        vals = np.full(t.shape, float(spec))
    elif isinstance(spec, Profile):
        vals = spec(t)
    elif callable(spec):
        try:
            vals = np.asarray(spec(t), dtype=float)
            if vals.shape != t.shape:
                vals = np.broadcast_to(vals, t.shape).astype(float)
        except Exception:  # noqa: BLE001 - scalar-only callables are evaluated point by point
            vals = np.array([float(spec(ti)) for ti in t])
    else:
        arr = np.asarray(spec, dtype=float)
        if arr.ndim == 2 and arr.shape[1] == 2:
            vals = Profile(tuple(arr[:, 0]), tuple(arr[:, 1]))(t)
        elif isinstance(spec, tuple) and len(spec) == 2:
            vals = Profile(tuple(np.ravel(spec[0])), tuple(np.ravel(spec[1])))(t)
        else:
            raise ConfigError(
                f"{name}: an array profile must have shape (n, 2) with columns (t_s, value), got {arr.shape}"
            )
    if not np.all(np.isfinite(vals)):
        k = int(np.argmax(~np.isfinite(vals)))
        raise ConfigError(f"{name} must be finite; got {vals[k]!r} at t = {t[k]:g} s")
    bad = (vals < lo) | (vals > hi)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ConfigError(
            f"{name} = {vals[k]:g} {unit} at t = {t[k]:g} s is outside the allowed range [{lo:g}, {hi:g}] {unit}"
        )
    return vals
