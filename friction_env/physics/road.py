"""Road friction fields mu(t, X, Y), evaluated per wheel at its contact point.

All roads compile to one packed form read by the numba core::

    axis     0 = no variation, 1 = piecewise in time t [s], 2 = patches in distance X [m],
             3 = lane bands across Y, each with its own patches in distance X
    breaks   increasing breakpoints on that axis (length n)
    left     mu on the left  side (Y >= y_split) for each of the n + 1 segments
             (axis 3: the table band-major, band b segment k at b * (n + 1) + k)
    right    mu on the right side (Y <  y_split)
             (axis 3: the increasing band edges in Y, then +inf)
    y_split  lateral boundary [m] (global Y; the car starts at Y = 0 heading along +X)
             (axis 3: n + 1, the table's stride)

Segment k covers ``breaks[k-1] <= value < breaks[k]``. A segment's value is a friction in
(0, 1.5] (the configured tyre model at that peak friction) or a surface name from
:mod:`friction_env.physics.surfaces` (its Burckhardt curve), packed as ``SURFACE_CODE_BASE + index``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Union

import numba as nb  # noqa: F401
import numpy as np

from .._jit import jit
from .._validate import ConfigError, check_finite, check_mu, check_range
from .surfaces import NAMES as SURFACE_NAMES
from .surfaces import surface_code

Friction = Union[float, str]


def check_friction(name: str, value: object) -> Friction:
    """A friction value in (0, 1.5] or a surface name from the library (returned unchanged)."""
    if isinstance(value, str):
        if value not in SURFACE_NAMES:
            raise ConfigError(f"{name} = {value!r} is not a surface in the library; allowed: "
                              f"{list(SURFACE_NAMES)} or a friction value in (0, 1.5]")
        return value
    return check_mu(name, value)


def _code(value: Friction) -> float:
    return surface_code(value) if isinstance(value, str) else float(value)


def _codes(values) -> np.ndarray:
    return np.array([_code(v) for v in values], dtype=float)

AXIS_NONE = 0
AXIS_TIME = 1
AXIS_DISTANCE = 2
AXIS_LANES = 3
MAX_SEGMENTS = 32


@dataclass(frozen=True)
class PackedRoad:
    axis: int
    breaks: np.ndarray
    left: np.ndarray
    right: np.ndarray
    y_split_m: float


def _check_breaks(name: str, values: Sequence[float]) -> tuple[float, ...]:
    b = tuple(check_finite(f"{name}[{i}]", v) for i, v in enumerate(values))
    for i in range(1, len(b)):
        if not b[i] > b[i - 1]:
            raise ConfigError(f"{name} must be strictly increasing; {name}[{i}] = {b[i]:g} <= {b[i-1]:g}")
    if len(b) + 1 > MAX_SEGMENTS:
        raise ConfigError(f"{name}: at most {MAX_SEGMENTS - 1} breakpoints, got {len(b)}")
    return b


@dataclass(frozen=True)
class ConstantRoad:
    mu: Friction

    def __post_init__(self) -> None:
        check_friction("road.mu", self.mu)

    def pack(self) -> PackedRoad:
        c = _code(self.mu)
        return PackedRoad(AXIS_NONE, np.zeros(0), np.array([c]), np.array([c]), 0.0)


@dataclass(frozen=True)
class PiecewiseTimeRoad:
    """mu[k] applies for breaks_s[k-1] <= t < breaks_s[k] (the Fig. 2 road)."""

    breaks_s: tuple[float, ...]
    mu: tuple[Friction, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "breaks_s", _check_breaks("road.breaks_s", self.breaks_s))
        object.__setattr__(self, "mu", tuple(check_friction(f"road.mu[{i}]", m) for i, m in enumerate(self.mu)))
        if len(self.mu) != len(self.breaks_s) + 1:
            raise ConfigError(f"road.mu needs len(breaks_s) + 1 = {len(self.breaks_s) + 1} values, got {len(self.mu)}")

    def pack(self) -> PackedRoad:
        m = _codes(self.mu)
        return PackedRoad(AXIS_TIME, np.array(self.breaks_s, dtype=float), m, m.copy(), 0.0)


@dataclass(frozen=True)
class DistancePatchRoad:
    """mu[k] applies for breaks_m[k-1] <= X < breaks_m[k] along the road (global X)."""

    breaks_m: tuple[float, ...]
    mu: tuple[Friction, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "breaks_m", _check_breaks("road.breaks_m", self.breaks_m))
        object.__setattr__(self, "mu", tuple(check_friction(f"road.mu[{i}]", m) for i, m in enumerate(self.mu)))
        if len(self.mu) != len(self.breaks_m) + 1:
            raise ConfigError(f"road.mu needs len(breaks_m) + 1 = {len(self.breaks_m) + 1} values, got {len(self.mu)}")

    def pack(self) -> PackedRoad:
        m = _codes(self.mu)
        return PackedRoad(AXIS_DISTANCE, np.array(self.breaks_m, dtype=float), m, m.copy(), 0.0)


@dataclass(frozen=True)
class SplitMuRoad:
    """Left wheels (Y >= y_split_m) on mu_left, right wheels on mu_right."""

    mu_left: Friction
    mu_right: Friction
    y_split_m: float = 0.0

    def __post_init__(self) -> None:
        check_friction("road.mu_left", self.mu_left)
        check_friction("road.mu_right", self.mu_right)
        check_finite("road.y_split_m", self.y_split_m)

    def pack(self) -> PackedRoad:
        return PackedRoad(AXIS_NONE, np.zeros(0), np.array([_code(self.mu_left)]), np.array([_code(self.mu_right)]),
                          float(self.y_split_m))


@dataclass(frozen=True)
class RandomConstantRoad:
    """mu drawn once per run from N(mean, std), truncated to (0, 1.5] by redrawing (Fig. 7)."""

    mean: float
    std: float = 0.025
    seed_offset: int = field(default=0)

    def __post_init__(self) -> None:
        check_mu("road.mean", self.mean)
        check_range("road.std", self.std, 0.0, 0.5)

    def draw(self, rng: np.random.Generator) -> ConstantRoad:
        for _ in range(1000):
            m = float(rng.normal(self.mean, self.std))
            if 0.0 < m <= 1.5:
                return ConstantRoad(m)
        raise ConfigError("road: could not draw mu inside (0, 1.5] from N(mean, std)")  # pragma: no cover


@dataclass(frozen=True)
class RandomSurfaceRoad:
    """One surface per run, drawn uniformly from ``surfaces`` (names or friction values)."""

    surfaces: tuple[Friction, ...]

    def __post_init__(self) -> None:
        if not self.surfaces:
            raise ConfigError("road.surfaces must name at least one surface")
        object.__setattr__(self, "surfaces", tuple(check_friction(f"road.surfaces[{i}]", v)
                                                   for i, v in enumerate(self.surfaces)))

    def draw(self, rng: np.random.Generator) -> ConstantRoad:
        return ConstantRoad(self.surfaces[int(rng.integers(len(self.surfaces)))])


@dataclass(frozen=True)
class LaneRoad:
    """Bands across the road, each with its own friction along X: band b covers
    ``y_edges_m[b-1] <= Y < y_edges_m[b]`` (global Y; the first band extends to -inf, the last to
    +inf) and is a friction value, a surface name or a :class:`DistancePatchRoad` along X. The
    per-lane friction of a multi-lane road (Highway-v0 builds one per lane with
    ``friction_env.envs.highway.lane_road``). Packed as one grid over the union of the bands'
    breakpoints: at most 32 cells (bands x segments) and 31 breakpoints."""

    y_edges_m: tuple[float, ...]
    bands: tuple[Friction | ConstantRoad | DistancePatchRoad, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "y_edges_m", _check_breaks("road.y_edges_m", self.y_edges_m))
        if len(self.bands) != len(self.y_edges_m) + 1:
            raise ConfigError(f"road.bands needs len(y_edges_m) + 1 = {len(self.y_edges_m) + 1} entries, "
                              f"got {len(self.bands)}")
        bands = []
        for i, b in enumerate(self.bands):
            if isinstance(b, (ConstantRoad, DistancePatchRoad)):
                bands.append(b)
            elif isinstance(b, (str, int, float)) and not isinstance(b, bool):
                bands.append(ConstantRoad(check_friction(f"road.bands[{i}]", b)))
            else:
                raise ConfigError(f"road.bands[{i}]: a friction value, a surface name or a DistancePatchRoad; "
                                  f"got {type(b).__name__}")
        object.__setattr__(self, "bands", tuple(bands))
        n = len(self.breaks_m())
        if len(self.bands) * (n + 1) > MAX_SEGMENTS:
            raise ConfigError(f"road: {len(self.bands)} bands x {n + 1} segments (the union of the bands' "
                              f"breakpoints) exceed the {MAX_SEGMENTS} cells of the packed road")

    def breaks_m(self) -> tuple[float, ...]:
        """The union of the bands' breakpoints along X."""
        return tuple(sorted({x for b in self.bands if isinstance(b, DistancePatchRoad) for x in b.breaks_m}))

    @staticmethod
    def _band_value(band: ConstantRoad | DistancePatchRoad, x: float) -> Friction:
        if isinstance(band, ConstantRoad):
            return band.mu
        k = 0
        while k < len(band.breaks_m) and x >= band.breaks_m[k]:
            k += 1
        return band.mu[k]

    def band_values(self, b: int) -> tuple[Friction, ...]:
        """Band b's friction on each segment of the union grid."""
        br = self.breaks_m()
        starts = (-np.inf,) + br
        band = self.bands[b]
        assert isinstance(band, (ConstantRoad, DistancePatchRoad))  # normalised in __post_init__
        return tuple(self._band_value(band, x) for x in starts)

    def pack(self) -> PackedRoad:
        br = self.breaks_m()
        table = _codes([v for b in range(len(self.bands)) for v in self.band_values(b)])
        edges = np.array(self.y_edges_m + (np.inf,), dtype=float)
        return PackedRoad(AXIS_LANES, np.array(br, dtype=float), table, edges, float(len(br) + 1))


Road = Union[ConstantRoad, PiecewiseTimeRoad, DistancePatchRoad, SplitMuRoad, LaneRoad, RandomConstantRoad,
             RandomSurfaceRoad]

#: The report's Fig. 2 road: 0.3, 0.85, 0.3, 0.5 with steps at 0.5, 1.5 and 2.25 s.
FIG2_ROAD = PiecewiseTimeRoad(breaks_s=(0.5, 1.5, 2.25), mu=(0.3, 0.85, 0.3, 0.5))


def as_road(road: Friction | Road) -> Road:
    if isinstance(road, (ConstantRoad, PiecewiseTimeRoad, DistancePatchRoad, SplitMuRoad, LaneRoad,
                         RandomConstantRoad, RandomSurfaceRoad)):
        return road
    if isinstance(road, str):
        return ConstantRoad(check_friction("road", road))
    if isinstance(road, (int, float)) and not isinstance(road, bool):
        return ConstantRoad(float(road))
    raise ConfigError(f"road must be a friction value in (0, 1.5], a surface name {list(SURFACE_NAMES)} "
                      f"or a road object, got {road!r}")


def resolve_road(road: Friction | Road, rng: np.random.Generator) -> Road:
    r = as_road(road)
    if isinstance(r, (RandomConstantRoad, RandomSurfaceRoad)):
        return r.draw(rng)
    return r


@jit
def mu_at(axis, breaks, left, right, y_split, t, x, y):
    """Friction at time t [s] and global contact point (x, y) [m]."""
    if axis == AXIS_TIME:
        v = t
    elif axis == AXIS_DISTANCE or axis == AXIS_LANES:
        v = x
    else:
        v = 0.0
    k = 0
    n = breaks.shape[0]
    if axis != AXIS_NONE:
        while k < n and v >= breaks[k]:
            k += 1
    if axis == AXIS_LANES:  # right holds the band edges (+inf padded), y_split the stride
        b = 0
        while y >= right[b]:
            b += 1
        return left[b * int(y_split + 0.5) + k]
    if y >= y_split:
        return left[k]
    return right[k]


def mu_profile(road: float | Road, t_s, x_m, y_m=0.0) -> np.ndarray:
    """Vectorised mu(t, X, Y) for plotting and tests (a random road must be drawn first)."""
    r = as_road(road)
    if isinstance(r, (RandomConstantRoad, RandomSurfaceRoad)):
        raise ConfigError("road: draw a random road with .draw(rng) before evaluating it")
    p = r.pack()
    t, x, y = np.broadcast_arrays(np.asarray(t_s, float), np.asarray(x_m, float), np.asarray(y_m, float))
    out = np.empty(t.shape)
    for idx in np.ndindex(t.shape):
        out[idx] = mu_at(p.axis, p.breaks, p.left, p.right, p.y_split_m, t[idx], x[idx], y[idx])
    return out

