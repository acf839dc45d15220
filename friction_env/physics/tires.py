"""Tyre force models behind one interface, compiled with numba.

Every model maps (slip s, slip angle alpha, normal force Fz, wheel-centre speed v, road
friction mu) to (Fx, Fy, Mz) in the wheel frame:

* ``s = (v_long - omega R_w) / max(|v_long|, |omega R_w|, v_low)``, positive when braking,
  in [-1, 1]; ``Fx`` has the sign of ``s`` (a braking force, the report's convention);
* ``alpha`` positive when the wheel points to the left of its velocity; ``Fy`` has the
  sign of ``alpha`` (positive to the left);
* ``Mz`` aligning moment about the contact patch's vertical axis (only the Magic Formula
  model has one; STI and Dugoff return 0 here).

Models
------
``sti``  The analytic model of Szostak, Allen and Rosenthal (report ref. 10; Allen et al.
         SAE 870495) in its published form, rewritten in SI with the contact-length ratio
         ``a_p / a_p0 = 1`` (K_a = 0, which Liu, Solis and Pan, SAE 2002-01-1579, show is the
         only place the contact length enters)::

             Cs = (CS/FZ) Fz                             longitudinal stiffness [N]
             Ca = A0 + A1 Fz - (A1 / A2) Fz^2            cornering stiffness [N/rad]
             S  = s / (1 - s)
             sigma = pi / (4 mu0 Fz) * sqrt(Ca^2 tan^2(alpha) + Cs^2 S^2)
             f(sigma) = (C1 s^3 + C2 s^2 + (4/pi) s) / (C1 s^3 + C3 s^2 + C4 s + 1)
             mu = mu0 (1 - K_mu v sqrt(sin^2 alpha + s^2 cos^2 alpha))   (sliding speed)
             |F| = mu Fz f(sigma), split along (Cs S, Ca tan alpha)

         which gives dFx/ds = Cs at s = 0 (the small-slip slope equals the longitudinal
         stiffness) and, for the C1..C4 published, f < 1 for all sigma, so |F| < mu0 Fz.
``dugoff`` Dugoff, Fancher and Segel (1970) with the same sliding-speed friction law.
``magic`` A Pacejka Magic-Formula shape ``sin(C atan(B k - E (B k - atan(B k))))`` with
         ``B C = 1`` applied to the normalised combined theoretical slip (similarity
         method), so the small-slip slopes are Cs and Ca, and ``|F| <= mu Fz``; aligning
         moment ``Mz = -t(alpha) Fy`` with pneumatic trail ``t0 cos(atan(Bt |alpha|))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numba as nb  # noqa: F401
import numpy as np

from .._jit import jit
from .._validate import ConfigError, check_positive, check_range

TIRE_STI = 0
TIRE_DUGOFF = 1
TIRE_MAGIC = 2
N_TIRE_PARAMS = 12

# shared slots
T_CX = 0  # longitudinal stiffness per unit load CS/FZ [-]
T_KMU = 8  # sliding-speed friction decay [s/m]
T_MU_FLOOR = 9  # lowest effective friction as a fraction of mu0 [-]
# STI
T_A0 = 1
T_A1 = 2
T_A2 = 3
T_C1 = 4
T_C2 = 5
T_C3 = 6
T_C4 = 7
# Dugoff / Magic
T_CY = 1  # cornering stiffness per unit load [1/rad]
T_MF_C = 2
T_MF_E = 3
T_MF_T0 = 4
T_MF_BT = 5

S_CAP = 1.0 - 1e-3  # 1 - s is floored at 1e-3 (S = s/(1-s) <= 999); f(sigma) then differs from 1 by < 1e-4


@dataclass(frozen=True)
class STIParams:
    """STI analytic tyre (ref. 10). Stiffnesses in SI; see the module docstring."""

    name: str
    cs_per_fz: float  #: CS/FZ, longitudinal stiffness per unit load [-]
    A0_N_per_rad: float
    A1_per_rad: float
    A2_N: float
    C1: float = 1.0
    C2: float = 0.34
    C3: float = 0.57
    C4: float = 0.32
    k_mu_s_per_m: float = 0.006  #: friction decay with sliding speed [s/m]
    mu_floor_fraction: float = 0.2

    kind = TIRE_STI

    def __post_init__(self) -> None:
        for f in ("cs_per_fz", "A0_N_per_rad", "A1_per_rad", "A2_N", "C1"):
            check_positive(f, getattr(self, f))
        for f in ("C2", "C3", "C4"):
            check_range(f, getattr(self, f), 0.0, None)
        check_range("k_mu_s_per_m", self.k_mu_s_per_m, 0.0, 0.05, unit="s/m")
        check_range("mu_floor_fraction", self.mu_floor_fraction, 0.0, 1.0, lo_open=True)

    def to_array(self) -> np.ndarray:
        a = np.zeros(N_TIRE_PARAMS)
        a[T_CX], a[T_A0], a[T_A1], a[T_A2] = self.cs_per_fz, self.A0_N_per_rad, self.A1_per_rad, self.A2_N
        a[T_C1], a[T_C2], a[T_C3], a[T_C4] = self.C1, self.C2, self.C3, self.C4
        a[T_KMU], a[T_MU_FLOOR] = self.k_mu_s_per_m, self.mu_floor_fraction
        return a


@dataclass(frozen=True)
class DugoffParams:
    name: str
    cs_per_fz: float
    ca_per_fz_per_rad: float
    k_mu_s_per_m: float = 0.006
    mu_floor_fraction: float = 0.2

    kind = TIRE_DUGOFF

    def __post_init__(self) -> None:
        check_positive("cs_per_fz", self.cs_per_fz)
        check_positive("ca_per_fz_per_rad", self.ca_per_fz_per_rad)
        check_range("k_mu_s_per_m", self.k_mu_s_per_m, 0.0, 0.05, unit="s/m")
        check_range("mu_floor_fraction", self.mu_floor_fraction, 0.0, 1.0, lo_open=True)

    def to_array(self) -> np.ndarray:
        a = np.zeros(N_TIRE_PARAMS)
        a[T_CX], a[T_CY] = self.cs_per_fz, self.ca_per_fz_per_rad
        a[T_KMU], a[T_MU_FLOOR] = self.k_mu_s_per_m, self.mu_floor_fraction
        return a


@dataclass(frozen=True)
class MagicFormulaParams:
    name: str
    cs_per_fz: float
    ca_per_fz_per_rad: float
    shape_C: float = 1.45
    curvature_E: float = 0.0
    trail_m: float = 0.035
    trail_decay_per_rad: float = 8.0
    k_mu_s_per_m: float = 0.006
    mu_floor_fraction: float = 0.2

    kind = TIRE_MAGIC

    def __post_init__(self) -> None:
        check_positive("cs_per_fz", self.cs_per_fz)
        check_positive("ca_per_fz_per_rad", self.ca_per_fz_per_rad)
        check_range("shape_C", self.shape_C, 1.0, 2.0, lo_open=True, hi_open=True)
        check_range("curvature_E", self.curvature_E, None, 1.0, hi_open=True)
        check_range("trail_m", self.trail_m, 0.0, 0.2, unit="m")
        check_range("trail_decay_per_rad", self.trail_decay_per_rad, 0.0, None)
        check_range("k_mu_s_per_m", self.k_mu_s_per_m, 0.0, 0.05, unit="s/m")
        check_range("mu_floor_fraction", self.mu_floor_fraction, 0.0, 1.0, lo_open=True)

    def to_array(self) -> np.ndarray:
        a = np.zeros(N_TIRE_PARAMS)
        a[T_CX], a[T_CY] = self.cs_per_fz, self.ca_per_fz_per_rad
        a[T_MF_C], a[T_MF_E] = self.shape_C, self.curvature_E
        a[T_MF_T0], a[T_MF_BT] = self.trail_m, self.trail_decay_per_rad
        a[T_KMU], a[T_MU_FLOOR] = self.k_mu_s_per_m, self.mu_floor_fraction
        return a


TireParams = Union[STIParams, DugoffParams, MagicFormulaParams]

#: Published STI coefficients for a P185/70R13 (imperial set converted: A0 914.02 lb/rad,
#: A1 12.9 /rad, A2 2028.24 lb, CS/FZ 18.7, C1..C4 1.0 0.34 0.57 0.32).
STI_P185_70R13 = STIParams("sti-p185-70r13", cs_per_fz=18.7, A0_N_per_rad=914.02 * 4.448222,
                           A1_per_rad=12.9, A2_N=2028.24 * 4.448222)
#: Project set for the Taurus's P205/65R15-class tyre (see the provenance table).
STI_TAURUS = STIParams("sti-taurus", cs_per_fz=17.5, A0_N_per_rad=6000.0, A1_per_rad=18.0, A2_N=13_500.0)
DUGOFF_TAURUS = DugoffParams("dugoff-taurus", cs_per_fz=17.5, ca_per_fz_per_rad=13.3)
MAGIC_TAURUS = MagicFormulaParams("magic-taurus", cs_per_fz=17.5, ca_per_fz_per_rad=13.3)

TIRES: dict[str, TireParams] = {
    "sti": STI_TAURUS,
    "dugoff": DUGOFF_TAURUS,
    "magic": MAGIC_TAURUS,
    "sti-p185-70r13": STI_P185_70R13,
}


def get_tire(tire: str | TireParams) -> TireParams:
    if isinstance(tire, (STIParams, DugoffParams, MagicFormulaParams)):
        return tire
    if isinstance(tire, str) and tire in TIRES:
        return TIRES[tire]
    raise ConfigError(f"tire = {tire!r} is unknown; allowed: {sorted(TIRES)} or a *Params instance")


# ------------------------------------------------------------------------ compiled core
@jit
def _mu_eff(tp, mu0, s, ta, v):
    """Friction falling with sliding speed v sqrt(sin^2 a + s^2 cos^2 a), from tan(a)."""
    t2 = ta * ta
    vs = abs(v) * math.sqrt((t2 + s * s) / (1.0 + t2))  # sliding speed [m/s]
    mu = mu0 * (1.0 - tp[T_KMU] * vs)
    floor = tp[T_MU_FLOOR] * mu0
    return mu if mu > floor else floor


@jit
def _cornering_stiffness_sti(tp, fz):
    ca = tp[T_A0] + tp[T_A1] * fz - tp[T_A1] / tp[T_A2] * fz * fz
    lo = 0.1 * tp[T_A0]  # documented floor: far beyond the load of peak stiffness
    return ca if ca > lo else lo


@jit
def _cap_slip(s):
    """The slip the force laws see: at most S_CAP (a locked wheel), at least -1."""
    if s > S_CAP:
        return S_CAP
    if s < -1.0:
        return -1.0
    return s


@jit
def _sti_ratio(tp, sig):
    """The STI composite force function f(sigma) (eq. of the report's ref. 10)."""
    s2 = sig * sig
    s3 = s2 * sig
    return (tp[T_C1] * s3 + tp[T_C2] * s2 + (4.0 / math.pi) * sig) / (tp[T_C1] * s3 + tp[T_C3] * s2 + tp[T_C4] * sig
                                                                      + 1.0)


@jit
def tire_force_tan_hyps(kind, tp, s, ta, fz, v, mus, fx_out, fy_out):
    """:func:`tire_force_tan` at one operating point (s, tan(alpha), load, speed) for every friction
    value of ``mus`` (J,) into fx_out, fy_out (J,): the identification's hypotheses. For the STI tyre
    the friction-independent parts (slip transforms, stiffnesses, sliding speed, the resultant
    stiffness force) are computed once; every other expression is :func:`tire_force_tan`'s, in its
    order (the same numbers). Other tyres call :func:`tire_force_tan` per value."""
    J = mus.shape[0]
    if kind != TIRE_STI or fz <= 0.0:
        for j in range(J):
            fx, fy, _mz = tire_force_tan(kind, tp, s, ta, fz, v, mus[j])
            fx_out[j] = fx
            fy_out[j] = fy
        return
    s_c = _cap_slip(s)
    big_s = s_c / (1.0 - s_c)
    t2 = ta * ta
    vs = abs(v) * math.sqrt((t2 + s_c * s_c) / (1.0 + t2))  # as _mu_eff
    cs = tp[T_CX] * fz
    ca = _cornering_stiffness_sti(tp, fz)
    gx = cs * big_s
    gy = ca * ta
    q = math.sqrt(gx * gx + gy * gy)
    for j in range(J):
        mu0 = mus[j]
        if mu0 <= 0.0 or q <= 0.0:
            fx_out[j] = 0.0
            fy_out[j] = 0.0
            continue
        mu = mu0 * (1.0 - tp[T_KMU] * vs)
        floor = tp[T_MU_FLOOR] * mu0
        if not mu > floor:
            mu = floor
        f = _sti_ratio(tp, math.pi / (4.0 * mu0 * fz) * q)
        fm = mu * fz * f / q
        fx_out[j] = fm * gx
        fy_out[j] = fm * gy


@jit
def tire_force_tan(kind, tp, s, ta, fz, v, mu0):
    """(Fx, Fy, Mz) from slip s and tan(alpha); the hot-path form of :func:`tire_force`."""
    if fz <= 0.0 or mu0 <= 0.0:
        return 0.0, 0.0, 0.0
    s_c = _cap_slip(s)
    big_s = s_c / (1.0 - s_c)
    mu = _mu_eff(tp, mu0, s_c, ta, v)
    cs = tp[T_CX] * fz
    if kind == TIRE_STI:
        ca = _cornering_stiffness_sti(tp, fz)
        gx = cs * big_s
        gy = ca * ta
        q = math.sqrt(gx * gx + gy * gy)
        if q <= 0.0:
            return 0.0, 0.0, 0.0
        f = _sti_ratio(tp, math.pi / (4.0 * mu0 * fz) * q)
        fm = mu * fz * f / q
        return fm * gx, fm * gy, 0.0
    elif kind == TIRE_DUGOFF:
        ca = tp[T_CY] * fz
        gx = cs * s_c
        gy = ca * ta
        q = math.sqrt(gx * gx + gy * gy)
        if q <= 0.0:
            return 0.0, 0.0, 0.0
        lam = mu * fz * (1.0 - s_c) / (2.0 * q)
        if lam < 1.0:
            fm = mu * fz * (1.0 - 0.5 * lam) / q
        else:
            fm = 1.0 / (1.0 - s_c)
        return fm * gx, fm * gy, 0.0
    else:  # Magic Formula, similarity combined slip
        ca = tp[T_CY] * fz
        gx = cs * big_s
        gy = ca * ta / (1.0 - s_c)
        q = math.sqrt(gx * gx + gy * gy)
        if q <= 0.0:
            return 0.0, 0.0, 0.0
        c = tp[T_MF_C]
        e = tp[T_MF_E]
        bk = q / (mu * fz * c)
        fm = mu * fz * math.sin(c * math.atan(bk - e * (bk - math.atan(bk)))) / q
        fx = fm * gx
        fy = fm * gy
        trail = tp[T_MF_T0] / math.sqrt(1.0 + (tp[T_MF_BT] * math.atan(abs(ta))) ** 2)
        return fx, fy, -trail * fy


@jit
def tire_force(kind, tp, s, alpha, fz, v, mu0):
    """(Fx, Fy, Mz) [N, N, N m] for one wheel; see the module docstring for signs."""
    return tire_force_tan(kind, tp, s, math.tan(alpha), fz, v, mu0)


@jit
def _fx_only(kind, tp, s, alpha, fz, v, mu0):
    fx, _fy, _mz = tire_force(kind, tp, s, alpha, fz, v, mu0)
    return fx


@jit
def peak_slip_core(kind, tp, mu0, fz, alpha, v):
    """Slip in (0, 1) of maximum Fx: grid scan then golden-section refinement."""
    n = 96
    best_i = 1
    best = -1e300
    for i in range(1, n + 1):
        s = i / n
        f = _fx_only(kind, tp, s, alpha, fz, v, mu0)
        if f > best:
            best = f
            best_i = i
    a = (best_i - 1) / n
    b = min(best_i + 1, n) / n
    gr = 0.6180339887498949
    c = b - gr * (b - a)
    d = a + gr * (b - a)
    fc = _fx_only(kind, tp, c, alpha, fz, v, mu0)
    fd = _fx_only(kind, tp, d, alpha, fz, v, mu0)
    for _ in range(40):
        if fc > fd:
            b = d
            d = c
            fd = fc
            c = b - gr * (b - a)
            fc = _fx_only(kind, tp, c, alpha, fz, v, mu0)
        else:
            a = c
            c = d
            fc = fd
            d = a + gr * (b - a)
            fd = _fx_only(kind, tp, d, alpha, fz, v, mu0)
    return 0.5 * (a + b)


@jit
def _tire_force_vec(kind, tp, s, alpha, fz, v, mu, out):
    for i in range(s.shape[0]):
        fx, fy, mz = tire_force(kind, tp, s[i], alpha[i], fz[i], v[i], mu[i])
        out[i, 0] = fx
        out[i, 1] = fy
        out[i, 2] = mz


# ------------------------------------------------------------------------- Python API
def tire_forces(tire: str | TireParams, slip, alpha_rad, Fz_N, v_mps, mu):
    """Vectorised (Fx, Fy, Mz) arrays for broadcastable inputs (SI units)."""
    t = get_tire(tire)
    arrs = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (slip, alpha_rad, Fz_N, v_mps, mu)))
    shape = arrs[0].shape
    flat = [np.ascontiguousarray(a.ravel()) for a in arrs]
    for name, a in zip(("slip", "alpha_rad", "Fz_N", "v_mps", "mu"), flat):
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{name} must be finite")
    if np.any((flat[0] < -1.0) | (flat[0] > 1.0)):
        raise ConfigError("slip must lie in [-1, 1]")
    if np.any(np.abs(flat[1]) >= math.pi / 2):
        raise ConfigError("alpha_rad must lie in (-pi/2, pi/2)")
    if np.any(flat[2] < 0.0):
        raise ConfigError("Fz_N must be >= 0")
    if np.any((flat[4] <= 0.0) | (flat[4] > 1.5)):
        raise ConfigError("mu must lie in (0, 1.5]")
    out = np.empty((flat[0].size, 3))
    _tire_force_vec(t.kind, t.to_array(), *flat, out)
    return out[:, 0].reshape(shape), out[:, 1].reshape(shape), out[:, 2].reshape(shape)


def peak_slip(tire: str | TireParams, mu: float, Fz_N: float, alpha_rad: float = 0.0,
              v_mps: float = 20.0) -> float:
    """Slip of maximum longitudinal force for the given friction, load, slip angle, speed."""
    t = get_tire(tire)
    mu = check_range("mu", mu, 0.0, 1.5, lo_open=True)
    fz = check_positive("Fz_N", Fz_N, "N")
    a = check_range("alpha_rad", alpha_rad, -1.5, 1.5, unit="rad")
    v = check_range("v_mps", v_mps, 0.0, 100.0, unit="m/s")
    return float(peak_slip_core(t.kind, t.to_array(), mu, fz, a, v))
