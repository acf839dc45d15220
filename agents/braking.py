"""The report's four braking systems (plus a wheel-deceleration ABS) as agents for
``friction_env/Braking-v0``. Interface (:mod:`agents.base`): ``bind(env)``, ``reset()``,
``act(obs, info) -> action``; limits, time step and observation layout come from the bound env.

| agent | env action_mode | env obs_mode | feedback |
|---|---|---|---|
| :class:`NoABS` | total_torque | any | none: constant Tb through the 70/30 valve |
| :class:`IdealABS` | wheel_torque | any | true slip (``info["slip_true"]``), the report's idealised ABS |
| :class:`WheelDecelABS` | wheel_torque | any | wheel speeds only (``wheel_speed`` / ``z_wheel_speed``) |
| :class:`PIDSlip` | slip_setpoint | oracle: PID/ideal; estimated: PID/EKF | pct x ``peak_slip`` |

ABS thresholds and the wheel-deceleration logic are project choices (the report's ABS is
"idealised ... cycles between two slip values"; real ABS logic is proprietary); see
docs/parameter-provenance.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from friction_env._validate import ConfigError, check_range
from friction_env.physics.params import get_vehicle, valve_shares

from .base import Agent, run_episode, to_action

__all__ = ["Agent", "NoABS", "IdealABS", "WheelDecelABS", "PIDSlip", "run_episode"]


@dataclass
class NoABS(Agent):
    """Open-loop braking: a constant total torque Tb (report system 1)."""

    brake_torque_Nm: float = 12000.0
    system: str = "no_abs"
    action_mode = "total_torque"

    def act(self, obs, info):
        self._bound()
        return to_action(np.array([self.brake_torque_Nm]), self.env_config.max_total_torque_Nm)


@dataclass
class IdealABS(Agent):
    """Cycles each wheel between two slip values using the true slip (report system 2):
    release (torque 0) when slip exceeds ``slip_high``, re-apply the driver's torque share
    (through the bound vehicle's proportioning valve) when slip falls below ``slip_low``."""

    brake_torque_Nm: float = 12000.0
    slip_low: float = 0.08
    slip_high: float = 0.20
    system: str = "abs"
    action_mode = "wheel_torque"

    def __post_init__(self) -> None:
        check_range("slip_low", self.slip_low, 0.0, 1.0)
        check_range("slip_high", self.slip_high, self.slip_low, 1.0)
        self.reset()

    def bind(self, env: Any) -> None:
        super().bind(env)
        cfg = self.env_config
        self.max_wheel_torque_Nm = float(cfg.max_wheel_torque_Nm)
        self.front_fraction = get_vehicle(cfg.vehicle).brake_front_fraction

    def reset(self) -> None:
        self.applying = np.ones(4, dtype=bool)

    def driver_share(self) -> np.ndarray:
        return np.minimum(valve_shares(self.front_fraction) * self.brake_torque_Nm, self.max_wheel_torque_Nm)

    def slip(self, obs, info) -> np.ndarray:
        return np.asarray(info["slip_true"], float)

    def act(self, obs, info):
        self._bound()
        s = self.slip(obs, info)
        self.applying = np.where(s > self.slip_high, False, np.where(s < self.slip_low, True, self.applying))
        return to_action(np.where(self.applying, self.driver_share(), 0.0), self.max_wheel_torque_Nm)


@dataclass
class WheelDecelABS(IdealABS):
    """A realistic ABS using wheel speeds only: release when a wheel decelerates faster than
    ``release_decel_mps2`` (wheel surface) or its speed falls ``release_drop`` below the fastest
    wheel; re-apply when it re-accelerates and recovers to within ``reapply_drop``."""

    release_decel_mps2: float = 13.0
    release_drop: float = 0.15
    reapply_drop: float = 0.05
    system: str = "abs_wheel_decel"

    def bind(self, env: Any) -> None:
        super().bind(env)
        lay = self.layout
        name = "wheel_speed" if "wheel_speed" in lay else "z_wheel_speed"
        if name not in lay:
            raise ConfigError(f"WheelDecelABS needs a wheel-speed feature in the observation; layout: {lay.names}")
        self.wheel_feature = name

    def reset(self) -> None:
        super().reset()
        self.prev: np.ndarray | None = None

    def act(self, obs, info):
        self._bound()
        w = self.layout.physical(obs, self.wheel_feature)  # wheel surface speeds [m/s]
        ref = max(float(w.max()), 0.5)
        decel = np.zeros(4) if self.prev is None else (self.prev - w) / self.control_dt_s
        self.prev = w
        drop = 1.0 - w / ref
        release = (decel > self.release_decel_mps2) | (drop > self.release_drop)
        reapply = (decel < 0.0) & (drop < self.reapply_drop) | (drop < 0.5 * self.reapply_drop)
        self.applying = np.where(release, False, np.where(reapply, True, self.applying))
        return to_action(np.where(self.applying, self.driver_share(), 0.0), self.max_wheel_torque_Nm)


@dataclass
class PIDSlip(Agent):
    """Slip-control braking (report systems 3 and 4): the set-point is ``setpoint_pct`` % of
    the ``peak_slip`` feature (the tyre model at the true mu in oracle mode — PID/ideal — or at
    mu-hat in estimated mode — PID/EKF); the env's slip PID holds it."""

    setpoint_pct: float = 100.0
    system: str = "pid"
    action_mode = "slip_setpoint"

    def __post_init__(self) -> None:
        check_range("setpoint_pct", self.setpoint_pct, 0.0, 200.0)

    def bind(self, env: Any) -> None:
        super().bind(env)
        if "peak_slip" not in self.layout:
            raise ConfigError(f"PIDSlip needs the peak_slip feature (obs_mode estimated or oracle); "
                              f"layout: {self.layout.names}")
        self.max_slip_setpoint = float(self.env_config.max_slip_setpoint)

    def act(self, obs, info):
        self._bound()
        psf, psr = (float(x) for x in self.layout.get(obs, "peak_slip"))
        sp = np.array([psf, psf, psr, psr]) * self.setpoint_pct / 100.0
        return to_action(sp, self.max_slip_setpoint)
