"""Named road surfaces with published mu-slip curves (Burckhardt), for the truth model.

The curve (Burckhardt 1993, as tabulated in Kiencke & Nielsen, *Automotive Control Systems*,
Springer 2000/2005)::

    mu(s, v) = [c1 (1 - exp(-c2 s)) - c3 s] exp(-c4 s v)

with s the resultant slip and ``s v`` the sliding speed (the speed factor is applied to the
sliding speed, as the STI tyre's friction law does; Kiencke & Nielsen write it with the vehicle
speed, which would cut the dry-asphalt peak to 0.55 at 30 m/s — see
docs/parameter-provenance.md). Combined slip (Kiencke & Nielsen): braking slip s_L (this
project's ``s``), side slip s_S = sin(alpha), s_res = sqrt(s_L^2 + s_S^2); the force mu(s_res) Fz
acts along (s_L, s_S) / s_res.

A road segment holds either a plain friction value in (0, 1.5] (the configured tyre model at
that peak friction) or a surface: roads accept surface names anywhere they accept a mu
(``ConstantRoad("wet_asphalt")``, ``DistancePatchRoad((50.0,), ("dry_asphalt", "ice"))``, ...). In
the packed road a surface is the code ``SURFACE_CODE_BASE + index``. The *true mu* of a surface,
wherever one is reported or scored (``info["mu_true"]``, the oracle observation), is its curve's
peak at the current speed (Burckhardt's curve has no load dependence).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import jit
from .._validate import ConfigError

SURFACE_CODE_BASE = 100.0
#: the sliding-speed coefficient used for every surface (the lower end of Kiencke & Nielsen's
#: 0.02-0.04 s/m)
C4_S_PER_M = 0.02


#: the slips :meth:`Surface.peak` searches (5e-5 apart)
PEAK_SEARCH_SLIP = np.linspace(0.0, 1.0, 20001)


def _curve_peak(s: np.ndarray, m: np.ndarray) -> tuple[float, float]:
    """(slip, mu) of the largest mu of the curve m(s); on a flat top (no interior peak, ice at rest)
    the smallest slip within 1e-6 of the maximum."""
    k = int(np.argmax(m))
    top = float(m[k])
    if m[-1] >= top - 1e-9:
        k = int(np.argmax(m >= top - 1e-6))
    return float(s[k]), top


@dataclass(frozen=True)
class Surface:
    name: str
    c1: float
    c2: float
    c3: float
    c4_s_per_m: float = C4_S_PER_M

    def mu(self, slip: float | np.ndarray, v_mps: float = 0.0) -> np.ndarray:
        s = np.abs(np.asarray(slip, dtype=float))
        return (self.c1 * (1.0 - np.exp(-self.c2 * s)) - self.c3 * s) * np.exp(-self.c4_s_per_m * s * v_mps)

    def peak(self, v_mps: float = 0.0) -> tuple[float, float]:
        """(slip, mu) at the curve's peak at speed v (numerical, 5e-5 in slip); on a flat top
        (ice at rest) the smallest slip within 1e-6 of the maximum."""
        return _curve_peak(PEAK_SEARCH_SLIP, self.mu(PEAK_SEARCH_SLIP, v_mps))

    def locked(self, v_mps: float = 0.0) -> float:
        """mu of a locked wheel (s = 1) at speed v."""
        return float(self.mu(1.0, v_mps))


#: Burckhardt's coefficients as tabulated by Kiencke & Nielsen (dry asphalt cross-checked in two
#: independent public encodings, wet asphalt, snow and ice in one; see the provenance table)
SURFACES: dict[str, Surface] = {s.name: s for s in (
    Surface("dry_asphalt", 1.2801, 23.99, 0.52),
    Surface("wet_asphalt", 0.857, 33.822, 0.347),
    Surface("dry_concrete", 1.1973, 25.168, 0.5373),
    Surface("cobblestone_dry", 1.3713, 6.4565, 0.6691),
    Surface("cobblestone_wet", 0.4004, 33.708, 0.1204),
    Surface("snow", 0.1946, 94.129, 0.0646),
    Surface("ice", 0.05, 306.39, 0.0),
)}
NAMES = tuple(SURFACES)


def get_surface(name: str) -> Surface:
    if name not in SURFACES:
        raise ConfigError(f"surface {name!r} is not in the library; allowed: {list(NAMES)}")
    return SURFACES[name]


def surface_code(name: str) -> float:
    get_surface(name)
    return SURFACE_CODE_BASE + NAMES.index(name)


def code_name(code: float) -> str | None:
    """The surface name of a packed road value, None for a plain friction value."""
    if code < SURFACE_CODE_BASE:
        return None
    return NAMES[int(round(code - SURFACE_CODE_BASE))]


# compiled tables: coefficients, and the peak (mu, slip) on a speed grid
COEF = np.array([[s.c1, s.c2, s.c3, s.c4_s_per_m] for s in SURFACES.values()])
PEAK_DV = 0.5
PEAK_V = np.arange(0.0, 80.0 + 1e-9, PEAK_DV)


def _peak_tables() -> tuple[np.ndarray, np.ndarray]:
    """(PEAK_MU, PEAK_SLIP): :meth:`Surface.peak` of every surface at every PEAK_V, the curve's
    speed-independent factor computed once per surface (the same floats as calling ``peak``)."""
    s = PEAK_SEARCH_SLIP
    mu = np.empty((len(SURFACES), PEAK_V.size))
    slip = np.empty_like(mu)
    for i, srf in enumerate(SURFACES.values()):
        base = srf.c1 * (1.0 - np.exp(-srf.c2 * s)) - srf.c3 * s  # Surface.mu without its speed factor
        for j, v in enumerate(PEAK_V):
            slip[i, j], mu[i, j] = _curve_peak(s, base * np.exp(-srf.c4_s_per_m * s * v))
    return mu, slip


PEAK_MU, PEAK_SLIP = _peak_tables()


@jit
def surface_peak(k, v):
    """(peak mu, peak slip) of surface k at speed v (linear in the 0.5 m/s table)."""
    x = min(max(v, 0.0), PEAK_V[-1]) / PEAK_DV
    j = min(int(math.floor(x)), PEAK_V.shape[0] - 2)
    w = x - j
    mu = PEAK_MU[k, j] + w * (PEAK_MU[k, j + 1] - PEAK_MU[k, j])
    s = PEAK_SLIP[k, j] + w * (PEAK_SLIP[k, j + 1] - PEAK_SLIP[k, j])
    return mu, s


@jit
def surface_force_tan(k, s, ta, fz, v):
    """(Fx, Fy, Mz) of a tyre on surface k: braking slip s (signed), tan(slip angle) ta, load fz,
    wheel-centre speed v. Fx has the sign of s, Fy that of ta; no aligning moment."""
    c1 = COEF[k, 0]
    c2 = COEF[k, 1]
    c3 = COEF[k, 2]
    c4 = COEF[k, 3]
    ss = ta / math.sqrt(1.0 + ta * ta)  # sin(alpha)
    sl = min(max(s, -1.0), 1.0)
    sr = math.sqrt(sl * sl + ss * ss)
    if sr < 1e-9:
        ratio = c1 * c2 - c3  # lim mu(s_res) / s_res
    else:
        ratio = (c1 * (1.0 - math.exp(-c2 * sr)) - c3 * sr) * math.exp(-c4 * sr * v) / sr
    if ratio < 0.0:
        ratio = 0.0
    return ratio * fz * sl, ratio * fz * ss, 0.0
