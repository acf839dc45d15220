"""The report's four braking systems (plus a wheel-deceleration ABS) as agents for
``friction_env/Braking-v0``. One interface: ``reset()``, ``act(obs, info) -> action``.

| agent | env action_mode | env obs_mode | feedback |
|---|---|---|---|
| :class:`NoABS` | total_torque | any | none: constant Tb through the 70/30 valve |
| :class:`IdealABS` | wheel_torque | any | true slip (``info["slip_true"]``), the report's idealised ABS |
| :class:`WheelDecelABS` | wheel_torque | estimated/oracle | measured wheel speeds only (obs 5-8) |
| :class:`PIDSlip` | slip_setpoint | oracle: PID/ideal; estimated: PID/EKF | pct x peak slip from the obs |

ABS thresholds and the wheel-deceleration logic are project choices (the report's ABS is
"idealised ... cycles between two slip values"; real ABS logic is proprietary); see
docs/parameter-provenance.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from friction_env._validate import ConfigError, check_range
from friction_env.params import valve_shares


def _to_action(value: np.ndarray, max_value: float) -> np.ndarray:
    return np.clip(2.0 * np.asarray(value, float) / max_value - 1.0, -1.0, 1.0).astype(np.float32)


class Agent:
    system = "agent"

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError


@dataclass
class NoABS(Agent):
    """Open-loop braking: a constant total torque Tb (report system 1)."""

    brake_torque_Nm: float = 12000.0
    max_total_torque_Nm: float = 12000.0
    system: str = "no_abs"

    def act(self, obs, info):
        return _to_action(np.array([self.brake_torque_Nm]), self.max_total_torque_Nm)


@dataclass
class IdealABS(Agent):
    """Cycles each wheel between two slip values using the true slip (report system 2):
    release (torque 0) when slip exceeds ``slip_high``, re-apply the driver's torque share
    when slip falls below ``slip_low``."""

    brake_torque_Nm: float = 12000.0
    slip_low: float = 0.08
    slip_high: float = 0.20
    front_fraction: float = 0.7
    max_wheel_torque_Nm: float = 3000.0
    system: str = "abs"

    def __post_init__(self) -> None:
        check_range("slip_low", self.slip_low, 0.0, 1.0)
        check_range("slip_high", self.slip_high, self.slip_low, 1.0)
        self.reset()

    def reset(self) -> None:
        self.applying = np.ones(4, dtype=bool)

    def driver_share(self) -> np.ndarray:
        return np.minimum(valve_shares(self.front_fraction) * self.brake_torque_Nm, self.max_wheel_torque_Nm)

    def slip(self, obs, info) -> np.ndarray:
        return np.asarray(info["slip_true"], float)

    def act(self, obs, info):
        s = self.slip(obs, info)
        self.applying = np.where(s > self.slip_high, False, np.where(s < self.slip_low, True, self.applying))
        return _to_action(np.where(self.applying, self.driver_share(), 0.0), self.max_wheel_torque_Nm)


@dataclass
class WheelDecelABS(IdealABS):
    """A realistic ABS using wheel speeds only: release when a wheel decelerates faster than
    ``release_decel_mps2`` (wheel surface) or its speed falls ``release_drop`` below the fastest
    wheel; re-apply when it re-accelerates and recovers to within ``reapply_drop``."""

    release_decel_mps2: float = 13.0
    release_drop: float = 0.15
    reapply_drop: float = 0.05
    dt_s: float = 0.025
    wheel_obs_index: int = 5
    wheel_obs_scale_mps: float = 30.0
    system: str = "abs_wheel_decel"

    def reset(self) -> None:
        super().reset()
        self.prev: np.ndarray | None = None

    def act(self, obs, info):
        i = self.wheel_obs_index
        w = np.asarray(obs[i:i + 4], float) * self.wheel_obs_scale_mps  # wheel surface speeds [m/s]
        ref = max(float(w.max()), 0.5)
        decel = np.zeros(4) if self.prev is None else (self.prev - w) / self.dt_s
        self.prev = w
        drop = 1.0 - w / ref
        release = (decel > self.release_decel_mps2) | (drop > self.release_drop)
        reapply = (decel < 0.0) & (drop < self.reapply_drop) | (drop < 0.5 * self.reapply_drop)
        self.applying = np.where(release, False, np.where(reapply, True, self.applying))
        return _to_action(np.where(self.applying, self.driver_share(), 0.0), self.max_wheel_torque_Nm)


@dataclass
class PIDSlip(Agent):
    """Slip-control braking (report systems 3 and 4): the set-point is ``setpoint_pct`` % of
    the peak slip in the observation (the tyre model at the true mu in oracle mode — PID/ideal
    — or at mu-hat in estimated mode — PID/EKF); the env's internal PID holds it."""

    setpoint_pct: float = 100.0
    n_hypotheses: int = 13
    max_slip_setpoint: float = 0.3
    system: str = "pid"

    def __post_init__(self) -> None:
        check_range("setpoint_pct", self.setpoint_pct, 0.0, 200.0)
        if self.n_hypotheses < 2:
            raise ConfigError("n_hypotheses must be >= 2")

    def act(self, obs, info):
        J = self.n_hypotheses
        psf, psr = float(obs[26 + J]), float(obs[27 + J])
        sp = np.array([psf, psf, psr, psr]) * self.setpoint_pct / 100.0
        return _to_action(sp, self.max_slip_setpoint)


def run_episode(env: Any, agent: Agent, seed: int = 0, max_steps: int = 100_000) -> dict[str, Any]:
    """Roll one episode; returns the trajectory and summary (distance, stability, peaks)."""
    obs, info = env.reset(seed=seed)
    agent.reset()
    xs, ys, ax, ay, ts = [], [], [], [], []
    extra: list[np.ndarray] = []
    term = trunc = False
    for _ in range(max_steps):
        a = agent.act(obs, info)
        obs, _r, term, trunc, info = env.step(a)
        xs.append(info["position_m"][0])
        ys.append(info["position_m"][1])
        ts.append(info["t_s"])
        u = env.unwrapped.engine
        ax.append(float(u.DG[0, 32]))
        ay.append(float(u.DG[0, 33]))
        extra.append(obs.copy())
        if term or trunc:
            break
    return {"x_m": np.array(xs), "y_m": np.array(ys), "t_s": np.array(ts), "ax_mps2": np.array(ax),
            "ay_mps2": np.array(ay), "obs": np.array(extra), "stopped": bool(info["stopped"]),
            "stable": not bool(info["unstable"]), "terminated": bool(term), "truncated": bool(trunc),
            "stopping_distance_m": float(np.hypot(xs[-1], ys[-1])) if xs else 0.0,
            "distance_x_m": float(xs[-1]) if xs else 0.0}
