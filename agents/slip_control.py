"""PID wheel-slip control (the report's "slip control braking system", ref. 12) and a
closed-loop stop on the truth model with ideal slip feedback.

Gains and anti-windup are project choices (docs/parameter-provenance.md): the report gives
no PID gains.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from friction_env import dynamics as D
from friction_env import maneuver as M
from friction_env._validate import check_range


@dataclass(frozen=True)
class PIDGains:
    kp_Nm: float = 8000.0  #: N m per unit slip error
    ki_Nm_per_s: float = 60000.0
    kd_Nms: float = 0.0
    max_torque_Nm: float = 4000.0  #: per wheel


class PIDSlipController:
    """Four independent PID loops T_i = Kp e + Ki int e + Kd de/dt, e = s_set - s, clipped to
    [0, max_torque] with conditional integration (no wind-up while saturated)."""

    def __init__(self, gains: PIDGains = PIDGains(), dt_s: float = 0.01):
        self.g = gains
        self.dt = check_range("dt_s", dt_s, 1e-4, 0.1, unit="s")
        self.reset()

    def reset(self) -> None:
        self.integ = np.zeros(4)
        self.prev_e = None

    def torque(self, slip: np.ndarray, setpoint: np.ndarray) -> np.ndarray:
        e = np.asarray(setpoint, float) - np.asarray(slip, float)
        de = np.zeros(4) if self.prev_e is None else (e - self.prev_e) / self.dt
        self.prev_e = e
        trial = self.integ + e * self.dt
        t = self.g.kp_Nm * e + self.g.ki_Nm_per_s * trial + self.g.kd_Nms * de
        sat = (t <= 0.0) | (t >= self.g.max_torque_Nm)
        self.integ = np.where(sat & (np.sign(e) == np.sign(t - 0.5 * self.g.max_torque_Nm)), self.integ, trial)
        return np.clip(t, 0.0, self.g.max_torque_Nm)


def controlled_stop(mu: float, v0_mps: float = 24.6, vehicle: str = "taurus-1990-sim", tire: str = "sti",
                    setpoint_fraction: float = 1.0, control_dt_s: float = 0.01, steer_rad: float = 0.0,
                    max_time_s: float = 20.0, seed: int = 0) -> dict[str, np.ndarray]:
    """PID/ideal stop: true slip fed back, set-point = fraction x the tyre model's peak slip at
    the true friction and the wheel's current load and slip angle. Returns time histories."""
    from friction_env.tires import peak_slip_core

    core = M.build_core(vehicle, tire, mu, np.random.default_rng(seed))
    x = M.initial_state(v0_mps, core.vehicle.R_w_m)[None, :].copy()
    U = np.zeros((1, D.N_U))
    U[0, D.U_DELTA] = steer_rad
    t = np.zeros(1)
    dg = np.zeros((1, D.N_DIAG))
    dxo = np.zeros((1, D.N_DIAG))
    args = (core.p[None], np.array([core.tire_kind]), core.tp[None], np.array([core.road_axis]),
            core.road_breaks[None], core.road_left[None], core.road_right[None], np.array([core.road_y_split]))
    n_sub = int(round(control_dt_s / M.TRUTH_DT_S))
    ctl = PIDSlipController(dt_s=control_dt_s)
    rows = []
    while t[0] < max_time_s:
        D.outputs_batch(x, U, t, *args, dg, np.zeros((1, D.N_X)))
        d = dg[0]
        slip = d[D.D_S:D.D_S + 4]
        sp = np.array([peak_slip_core(core.tire_kind, core.tp, d[D.D_MU + i], max(d[D.D_FZ + i], 1.0),
                                      d[D.D_A + i], d[D.D_VW + i]) for i in range(4)]) * setpoint_fraction
        U[0, D.U_T:D.U_T + 4] = ctl.torque(slip, sp)
        rows.append(np.concatenate([[t[0]], x[0, [D.X_X, D.X_Y, D.X_VX]], slip, sp, [d[D.D_AX], d[D.D_AY]]]))
        if x[0, D.X_VX] <= 0.05:
            break
        D.step_batch(x, U, t, M.TRUTH_DT_S, n_sub, *args, dxo)
    a = np.array(rows)
    return {"t_s": a[:, 0], "x_m": a[:, 1], "y_m": a[:, 2], "vx_mps": a[:, 3], "slip": a[:, 4:8],
            "setpoint": a[:, 8:12], "ax_mps2": a[:, 12], "ay_mps2": a[:, 13]}
