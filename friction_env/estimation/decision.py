"""Decision parameters from mu (report eq. 8, Figs. 13 and 17), each with a band.

Point-mass kinematics: the maximum deceleration of a slip-controlled stop is
``A(mu) = eta(mu) mu g``, where ``eta`` is the tyre model's peak longitudinal force over
``mu Fz`` at the static loads (``eta`` < 1: the STI f(sigma) < 1 and friction falls with the
sliding speed). With first-order brakes of time constant tau the deceleration builds as
``A (1 - exp(-t/tau))``, which adds ``v0 tau - A tau^2 / 2`` to the classic ``v0^2 / (2A)``
(exact up to terms in exp(-T/tau), T the stopping time).

Bands: ``band="hypothesis"`` evaluates at mu -/+ one hypothesis step (0.05, as the report's
Fig. 17); ``band="posterior"`` at mu -/+ the posterior standard deviation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import ConfigError, check_positive, check_range
from ..params import G_MPS2, VehicleParams, get_vehicle
from ..tires import TireParams, get_tire, peak_slip, tire_forces


@dataclass(frozen=True)
class Banded:
    value: float
    lo: float
    hi: float


def _mu(mu: float) -> float:
    return check_range("mu", mu, 0.0, 1.5, lo_open=True)


def peak_force_ratio(mu: float, vehicle: str | VehicleParams = "taurus-1990-sim", tire: str | TireParams = "sti",
                     v_mps: float = 15.0) -> float:
    """eta(mu): load-weighted peak Fx / (mu Fz) of the tyre model at the static loads."""
    veh = get_vehicle(vehicle)
    t = get_tire(tire)
    mu = _mu(mu)
    fz = np.asarray(veh.static_wheel_loads_N)
    tot = 0.0
    for z in fz:
        s = peak_slip(t, mu, float(z), 0.0, v_mps)
        fx = float(tire_forces(t, s, 0.0, float(z), v_mps, mu)[0])
        tot += fx
    return tot / (mu * fz.sum())


def max_deceleration(mu: float, vehicle: str | VehicleParams = "taurus-1990-sim", tire: str | TireParams = "sti",
                     v_mps: float = 15.0) -> float:
    """A(mu) = eta(mu) mu g [m/s^2]."""
    return peak_force_ratio(mu, vehicle, tire, v_mps) * _mu(mu) * G_MPS2


def stopping_distance_from_decel(v0_mps: float, decel_mps2: float, brake_lag_s: float = 0.0) -> float:
    """v0^2 / (2A) + v0 tau - A tau^2 / 2 [m]."""
    v0 = check_range("v0_mps", v0_mps, 0.0, 100.0, unit="m/s")
    a = check_positive("decel_mps2", decel_mps2, "m/s^2")
    tau = check_range("brake_lag_s", brake_lag_s, 0.0, 2.0, unit="s")
    if v0 == 0.0:
        return 0.0
    return v0 * v0 / (2.0 * a) + v0 * tau - 0.5 * a * tau * tau


def _band_mus(mu: float, mu_std: float | None, band: str, step: float) -> tuple[float, float]:
    if band == "hypothesis":
        w = step
    elif band == "posterior":
        if mu_std is None:
            raise ConfigError("band='posterior' needs mu_std")
        w = check_range("mu_std", mu_std, 0.0, 1.0)
    else:
        raise ConfigError(f"band = {band!r}; allowed: 'hypothesis', 'posterior'")
    return max(mu - w, 0.01), min(mu + w, 1.5)


def stopping_distance(v0_mps: float, mu: float, mu_std: float | None = None, *, band: str = "hypothesis",
                      step: float = 0.05, vehicle: str | VehicleParams = "taurus-1990-sim",
                      tire: str | TireParams = "sti", brake_lag_s: float | None = None) -> Banded:
    """Minimum (slip-controlled) stopping distance [m] from v0 on friction mu, with a band.
    brake_lag_s defaults to the vehicle's brake time constant."""
    veh = get_vehicle(vehicle)
    tau = veh.brake_time_constant_s if brake_lag_s is None else brake_lag_s
    lo_mu, hi_mu = _band_mus(_mu(mu), mu_std, band, step)
    f = lambda m: stopping_distance_from_decel(v0_mps, max_deceleration(m, veh, tire, max(v0_mps / 2, 1.0)), tau)  # noqa: E731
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
    """Largest speed [m/s] whose minimum stopping distance fits in gap_m (inverse of
    :func:`stopping_distance`: v tau + v^2/(2A) - A tau^2/2 = gap)."""
    gap = check_positive("gap_m", gap_m, "m")
    veh = get_vehicle(vehicle)
    tau = veh.brake_time_constant_s if brake_lag_s is None else brake_lag_s
    lo_mu, hi_mu = _band_mus(_mu(mu), mu_std, band, step)

    def f(m: float) -> float:
        a = max_deceleration(m, veh, tire)
        return a * (-tau + math.sqrt(tau * tau + 2.0 * (gap + 0.5 * a * tau * tau) / a))

    return Banded(f(mu), f(lo_mu), f(hi_mu))


def peak_slip_setpoint(mu: float, Fz_N: float, alpha_rad: float = 0.0, v_mps: float = 20.0,
                       mu_std: float | None = None, *, band: str = "hypothesis", step: float = 0.05,
                       tire: str | TireParams = "sti") -> Banded:
    """Slip of maximum Fx from the tyre model given mu-hat (Fig. 13)."""
    lo_mu, hi_mu = _band_mus(_mu(mu), mu_std, band, step)
    f = lambda m: peak_slip(tire, m, Fz_N, alpha_rad, v_mps)  # noqa: E731
    return Banded(f(mu), f(lo_mu), f(hi_mu))
