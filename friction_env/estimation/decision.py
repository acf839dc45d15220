"""Decision parameters from mu (report eq. 8, Figs. 13 and 17), each with a band.

Point-mass kinematics: the maximum deceleration of a slip-controlled stop is
``A(mu) = eta(mu) mu g``, where ``eta`` is the tyre model's peak longitudinal force over
``mu Fz`` at the static loads (``eta`` < 1: the STI f(sigma) < 1 and friction falls with the
sliding speed). Aerodynamic drag ``c v^2`` (c = rho C_d A / (2 m)) adds to it, so the braking
distance is ``ln(1 + c v0^2 / A) / (2c)`` (``v0^2 / (2A)`` when c = 0). With first-order brakes
of time constant tau the deceleration builds as ``A (1 - exp(-t/tau))``, which adds
``v0 tau - A tau^2 / 2`` (exact up to terms in exp(-T/tau), T the stopping time; drag during the
lag neglected).

Bands: ``band="hypothesis"`` evaluates at mu -/+ one hypothesis step (0.05, as the report's
Fig. 17); ``band="posterior"`` at mu -/+ the posterior standard deviation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import jit
from .._validate import MU_MAX, ConfigError, check_mu, check_positive, check_range
from ..physics.params import AIR_DENSITY_KGPM3, G_MPS2, VehicleParams, get_vehicle
from ..physics.tires import TireParams, get_tire, peak_slip, peak_slip_core, tire_force


@dataclass(frozen=True)
class Banded:
    value: float
    lo: float
    hi: float


def _mu(mu: float) -> float:
    return check_mu("mu", mu)


@jit
def peak_force_ratio_core(kind, tp, mu, fz, v):
    """Compiled eta(mu) for static loads fz (4,)."""
    tot = 0.0
    zs = 0.0
    for i in range(fz.shape[0]):
        s = peak_slip_core(kind, tp, mu, fz[i], 0.0, v)
        fx, _fy, _mz = tire_force(kind, tp, s, 0.0, fz[i], v, mu)
        tot += fx
        zs += fz[i]
    return tot / (mu * zs)


#: the friction range of the decision tables: every mu entering them is clamped to it (:func:`clamp_mu`);
#: it reaches the largest road friction (friction_env._validate.MU_MAX)
MU_MIN = 0.05
MU_TABLE = np.round(np.arange(MU_MIN, MU_MAX + 1e-4, 0.01), 10)
FZ_TABLE = np.arange(500.0, 10000.1, 500.0)


@jit
def decision_tables(kind, tp, fz_static, mus, fzs, v):
    """eta(mu) at the static loads and peak slip(mu, Fz) at alpha = 0, speed v, on grids."""
    eta = np.empty(mus.shape[0])
    ps = np.empty((mus.shape[0], fzs.shape[0]))
    for a in range(mus.shape[0]):
        eta[a] = peak_force_ratio_core(kind, tp, mus[a], fz_static, v)
        for b in range(fzs.shape[0]):
            ps[a, b] = peak_slip_core(kind, tp, mus[a], fzs[b], 0.0, v)
    return eta, ps


@jit
def clamp_mu(mu):
    """mu clamped to the decision tables' range [:data:`MU_MIN`, :data:`MU_MAX`]."""
    return min(max(mu, MU_MIN), MU_MAX)


@jit
def interp_tables(eta, ps, mus, fzs, mu, fz_f, fz_r):
    """Linear interpolation of the decision tables: (eta, peak slip front, peak slip rear)."""
    x = (mu - mus[0]) / (mus[1] - mus[0])
    i = int(min(max(math.floor(x), 0), mus.shape[0] - 2))
    w = min(max(x - i, 0.0), 1.0)
    e = eta[i] + w * (eta[i + 1] - eta[i])
    return e, _interp_ps(ps, fzs, i, w, fz_f), _interp_ps(ps, fzs, i, w, fz_r)


@jit
def _interp_ps(ps, fzs, i, w, fz):
    """The peak-slip table at mu cell (i, w) and load fz (no allocation: the hot paths call
    :func:`interp_tables` tens of times per control step)."""
    y = (fz - fzs[0]) / (fzs[1] - fzs[0])
    j = int(min(max(math.floor(y), 0), fzs.shape[0] - 2))
    u = min(max(y - j, 0.0), 1.0)
    a0 = ps[i, j] + u * (ps[i, j + 1] - ps[i, j])
    a1 = ps[i + 1, j] + u * (ps[i + 1, j + 1] - ps[i + 1, j])
    return a0 + w * (a1 - a0)


def peak_force_ratio(mu: float, vehicle: str | VehicleParams = "taurus-1990-sim", tire: str | TireParams = "sti",
                     v_mps: float = 15.0) -> float:
    """eta(mu): load-weighted peak Fx / (mu Fz) of the tyre model at the static loads."""
    veh = get_vehicle(vehicle)
    t = get_tire(tire)
    fz = np.asarray(veh.static_wheel_loads_N, dtype=float)
    return float(peak_force_ratio_core(t.kind, t.to_array(), _mu(mu), fz, float(v_mps)))


def max_deceleration(mu: float, vehicle: str | VehicleParams = "taurus-1990-sim", tire: str | TireParams = "sti",
                     v_mps: float = 15.0) -> float:
    """A(mu) = eta(mu) mu g [m/s^2]."""
    return peak_force_ratio(mu, vehicle, tire, v_mps) * _mu(mu) * G_MPS2


@jit
def stopping_distance_core(v0, a, tau, c):
    """ln(1 + c v0^2 / A) / (2c) + v0 tau - A tau^2 / 2 [m] (v0^2 / (2A) for c = 0)."""
    if v0 <= 0.0:
        return 0.0
    x = c * v0 * v0 / a
    brake = v0 * v0 / (2.0 * a) if x < 1e-12 else math.log1p(x) / (2.0 * c)
    return brake + v0 * tau - 0.5 * a * tau * tau


def stopping_distance_from_decel(v0_mps: float, decel_mps2: float, brake_lag_s: float = 0.0,
                                 drag_per_mass_per_m: float = 0.0) -> float:
    """Stopping distance [m] for tyre deceleration A, brake lag tau and drag c v^2 (c in 1/m)."""
    v0 = check_range("v0_mps", v0_mps, 0.0, 100.0, unit="m/s")
    a = check_positive("decel_mps2", decel_mps2, "m/s^2")
    tau = check_range("brake_lag_s", brake_lag_s, 0.0, 2.0, unit="s")
    c = check_range("drag_per_mass_per_m", drag_per_mass_per_m, 0.0, 0.1, unit="1/m")
    return float(stopping_distance_core(v0, a, tau, c))


def drag_per_mass(vehicle: VehicleParams) -> float:
    """c = rho C_d A / (2 m) [1/m]."""
    return 0.5 * AIR_DENSITY_KGPM3 * vehicle.drag_area_m2 / vehicle.mass_total_kg


def _band_mus(mu: float, mu_std: float | None, band: str, step: float) -> tuple[float, float]:
    if band == "hypothesis":
        w = step
    elif band == "posterior":
        if mu_std is None:
            raise ConfigError("band='posterior' needs mu_std")
        w = check_range("mu_std", mu_std, 0.0, 1.0)
    else:
        raise ConfigError(f"band = {band!r}; allowed: 'hypothesis', 'posterior'")
    return max(mu - w, 0.01), min(mu + w, MU_MAX)


def stopping_distance(v0_mps: float, mu: float, mu_std: float | None = None, *, band: str = "hypothesis",
                      step: float = 0.05, vehicle: str | VehicleParams = "taurus-1990-sim",
                      tire: str | TireParams = "sti", brake_lag_s: float | None = None) -> Banded:
    """Minimum (slip-controlled) stopping distance [m] from v0 on friction mu, with a band.
    brake_lag_s defaults to the vehicle's brake time constant."""
    veh = get_vehicle(vehicle)
    tau = veh.brake_time_constant_s if brake_lag_s is None else brake_lag_s
    lo_mu, hi_mu = _band_mus(_mu(mu), mu_std, band, step)
    c = drag_per_mass(veh)
    f = lambda m: stopping_distance_from_decel(v0_mps, max_deceleration(m, veh, tire, max(v0_mps / 2, 1.0)), tau,  # noqa: E731
                                               c)
    return Banded(f(mu), f(hi_mu), f(lo_mu))


def brake_ratio(v0_mps: float, v_target_mps: float, gap_m: float, mu: float, mu_std: float | None = None, *,
                band: str = "hypothesis", step: float = 0.05, vehicle: str | VehicleParams = "taurus-1990-sim",
                tire: str | TireParams = "sti") -> Banded:
    """Eq. (8): br = (v0^2 - v^2) / (2 d dx), d the maximum deceleration A(mu)."""
    v0 = check_range("v0_mps", v0_mps, 0.0, 100.0, unit="m/s")
    v = check_range("v_target_mps", v_target_mps, 0.0, v0, unit="m/s")
    dx = check_positive("gap_m", gap_m, "m")
    veh = get_vehicle(vehicle)
    lo_mu, hi_mu = _band_mus(_mu(mu), mu_std, band, step)
    f = lambda m: (v0 * v0 - v * v) / (2.0 * max_deceleration(m, veh, tire, max(0.5 * (v0 + v), 1.0)) * dx)  # noqa: E731
    return Banded(f(mu), f(hi_mu), f(lo_mu))


def safe_speed(gap_m: float, mu: float, mu_std: float | None = None, *, band: str = "hypothesis",
               step: float = 0.05, vehicle: str | VehicleParams = "taurus-1990-sim", tire: str | TireParams = "sti",
               brake_lag_s: float | None = None) -> Banded:
    """Largest speed [m/s] whose minimum stopping distance fits in gap_m (the inverse of
    :func:`stopping_distance`, by bisection)."""
    gap = check_positive("gap_m", gap_m, "m")
    veh = get_vehicle(vehicle)
    tau = veh.brake_time_constant_s if brake_lag_s is None else brake_lag_s
    lo_mu, hi_mu = _band_mus(_mu(mu), mu_std, band, step)

    c = drag_per_mass(veh)

    def f(m: float) -> float:
        a = max_deceleration(m, veh, tire)
        lo, hi = 0.0, 100.0  # bisection on the monotone stopping distance (drag included)
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if stopping_distance_core(mid, a, tau, c) > gap:
                hi = mid
            else:
                lo = mid
        return 0.5 * (lo + hi)

    return Banded(f(mu), f(lo_mu), f(hi_mu))


def peak_slip_setpoint(mu: float, Fz_N: float, alpha_rad: float = 0.0, v_mps: float = 20.0,
                       mu_std: float | None = None, *, band: str = "hypothesis", step: float = 0.05,
                       tire: str | TireParams = "sti") -> Banded:
    """Slip of maximum Fx from the tyre model given mu-hat (Fig. 13)."""
    lo_mu, hi_mu = _band_mus(_mu(mu), mu_std, band, step)
    f = lambda m: peak_slip(tire, m, Fz_N, alpha_rad, v_mps)  # noqa: E731
    return Banded(f(mu), f(lo_mu), f(hi_mu))
