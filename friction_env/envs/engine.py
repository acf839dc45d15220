"""The batched braking engine shared by the scalar and the vector environment.

N cars, each with its own road, clock, sensor noise stream and estimator state, are advanced
together: the truth in one compiled :func:`friction_env.dynamics.step_batch` call, the
estimators in one compiled :func:`friction_env.estimation.core.estimator_step_batch` call.
A scalar env is this engine with N = 1, so vector and single envs agree exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .. import dynamics as D
from .. import maneuver as M
from .._jit import jit
from .._validate import ConfigError, check_mu, check_range
from ..estimation import core as EC
from ..estimation.decision import FZ_TABLE, MU_TABLE, decision_tables, interp_tables
from ..estimation.estimator import Estimator, MuIdConfig
from ..params import G_MPS2, get_vehicle
from ..profiles import Profile
from ..road import ConstantRoad, Road, as_road
from ..sensors import get_sensor_config
from ..tires import get_tire

OBS_MODES = ("estimated", "oracle", "sensors")
ACTION_MODES = ("wheel_torque", "total_torque", "slip_setpoint")


@dataclass(frozen=True)
class BrakingConfig:
    """Configuration of ``friction_env/Braking-v0`` (keyword arguments of ``gym.make``).

    vehicle, tire: names or objects (as :func:`friction_env.simulate`).
    road: a friction in (0, 1.5], a road object, or None with ``road_mu_range`` set.
    road_mu_range: (lo, hi): each episode draws a constant mu uniformly in [lo, hi].
    v0_mps: initial speed, or (lo, hi) drawn uniformly per episode.
    steer: front steer [rad], constant or a :class:`friction_env.Profile` of episode time.
    obs_mode, action_mode: see the env docstring.
    control_dt_s: agent/estimator period (a multiple of the 1 ms truth step).
    sensor_preset: Table 4 preset name or a SensorConfig.
    max_time_s: truncation time.
    """

    vehicle: Any = "taurus-1990-sim"
    tire: Any = "sti"
    road: Any = 0.85
    road_mu_range: tuple[float, float] | None = None
    v0_mps: float | tuple[float, float] = 24.6
    steer: Any = 0.0
    obs_mode: str = "estimated"
    action_mode: str = "total_torque"
    control_dt_s: float = 0.025
    sensor_preset: Any = "simulation"
    max_time_s: float = 15.0
    max_wheel_torque_Nm: float = 3000.0
    max_total_torque_Nm: float = 12000.0
    max_slip_setpoint: float = 0.3
    pid_kp_Nm: float = 8000.0
    pid_ki_Nm_per_s: float = 60000.0
    stop_speed_mps: float = 0.3
    max_sideslip_rad: float = 0.35
    max_yaw_rate_radps: float = 1.5
    lock_slip: float = 0.95
    reward_distance: float = 1.0
    reward_lock: float = 0.05
    reward_sideslip: float = 1.0
    reward_unstable: float = 10.0
    reward_stop: float = 1.0
    mu_mode: str = "fixed"
    mu_weights: Any = "braking"
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.obs_mode not in OBS_MODES:
            raise ConfigError(f"obs_mode = {self.obs_mode!r}; allowed: {list(OBS_MODES)}")
        if self.action_mode not in ACTION_MODES:
            raise ConfigError(f"action_mode = {self.action_mode!r}; allowed: {list(ACTION_MODES)}")
        if self.extra:
            raise ConfigError(f"unknown key(s) {sorted(self.extra)}; allowed: {config_keys()}")
        get_vehicle(self.vehicle)
        get_tire(self.tire)
        get_sensor_config(self.sensor_preset)
        if self.road_mu_range is not None:
            lo, hi = self.road_mu_range
            check_mu("road_mu_range[0]", lo)
            check_mu("road_mu_range[1]", hi)
            if hi < lo:
                raise ConfigError("road_mu_range must be (lo, hi) with lo <= hi")
        elif self.road is None:
            raise ConfigError("road is None: set road_mu_range")
        else:
            as_road(self.road)
        if isinstance(self.v0_mps, (tuple, list)):
            lo, hi = self.v0_mps
            check_range("v0_mps[0]", lo, 1.0, 70.0, unit="m/s")
            check_range("v0_mps[1]", hi, lo, 70.0, unit="m/s")
        else:
            check_range("v0_mps", self.v0_mps, 1.0, 70.0, unit="m/s")
        if not isinstance(self.steer, Profile):
            check_range("steer", self.steer, -M.MAX_STEER_RAD, M.MAX_STEER_RAD, unit="rad")
        dt = check_range("control_dt_s", self.control_dt_s, 0.001, 0.1, unit="s")
        if abs(round(dt / M.TRUTH_DT_S) * M.TRUTH_DT_S - dt) > 1e-12:
            raise ConfigError(f"control_dt_s = {dt:g} s must be a multiple of the truth step {M.TRUTH_DT_S:g} s")
        check_range("max_time_s", self.max_time_s, 0.1, 600.0, unit="s")
        check_range("max_wheel_torque_Nm", self.max_wheel_torque_Nm, 0.0, M.MAX_WHEEL_BRAKE_TORQUE_NM, lo_open=True)
        check_range("max_total_torque_Nm", self.max_total_torque_Nm, 0.0, M.MAX_TOTAL_BRAKE_TORQUE_NM, lo_open=True)
        check_range("max_slip_setpoint", self.max_slip_setpoint, 0.0, 1.0, lo_open=True)
        check_range("stop_speed_mps", self.stop_speed_mps, 0.05, 5.0, unit="m/s")
        if self.mu_mode not in ("fixed", "excitation"):
            raise ConfigError(f"mu_mode = {self.mu_mode!r}; allowed: 'fixed', 'excitation'")


def config_keys() -> list[str]:
    return [f.name for f in fields(BrakingConfig) if f.name != "extra"]


def make_config(kwargs: Mapping[str, Any]) -> BrakingConfig:
    known = set(config_keys())
    unknown = {k: v for k, v in kwargs.items() if k not in known}
    if unknown:
        raise ConfigError(f"unknown key(s) {sorted(unknown)}; allowed: {sorted(known)}")
    return BrakingConfig(**dict(kwargs))


@jit
def _assemble(state9, scale9, slip, alpha, fx, fy, mu, mu_std, prob, sd, psf, psr, out):
    """Observation vector (layout in the env docstring), clipped to [-10, 10]."""
    for k in range(9):
        out[k] = state9[k] / scale9[k]
    for k in range(4):
        out[9 + k] = min(max(slip[k], -1.0), 1.0)
        out[13 + k] = alpha[k] / 0.3
        out[17 + k] = fx[k] / 5000.0
    out[21] = fy[0] / 10000.0
    out[22] = fy[1] / 10000.0
    out[23] = mu
    out[24] = mu_std
    J = prob.shape[0]
    for j in range(J):
        out[25 + j] = prob[j]
    out[25 + J] = sd / 100.0
    out[26 + J] = psf
    out[27 + J] = psr
    for k in range(out.shape[0]):
        out[k] = min(max(out[k], -10.0), 10.0)


class BrakingEngine:
    """N braking cars (truth + sensors + estimator + optional PID slip loops)."""

    def __init__(self, config: BrakingConfig, n: int):
        self.cfg = config
        self.n = int(n)
        self.vehicle = get_vehicle(config.vehicle)
        self.tire = get_tire(config.tire)
        self.sensors = get_sensor_config(config.sensor_preset).replace(sample_dt_s=config.control_dt_s)
        self.p = self.vehicle.to_array()
        self.tp = self.tire.to_array()
        self.n_sub = int(round(config.control_dt_s / M.TRUTH_DT_S))
        self.est = Estimator(self.vehicle, self.tire, self.sensors,
                             ekf={"sample_dt_s": config.control_dt_s},
                             mu=MuIdConfig(weights=config.mu_weights, mode=config.mu_mode))
        self.hyps = self.est.hypotheses
        self.fz_static = np.asarray(self.vehicle.static_wheel_loads_N, dtype=float)
        self.scale9 = np.array([30.0, 5.0, 1.0, 1.0, 0.2] + [30.0 / self.vehicle.R_w_m] * 4)
        # decision parameters in the observation come from tables built once (mu step 0.01,
        # Fz step 500 N, alpha = 0, v = 15 m/s), linearly interpolated
        self.eta_tab, self.ps_tab = decision_tables(self.tire.kind, self.tp, self.fz_static, MU_TABLE, FZ_TABLE, 15.0)
        self.J = len(self.hyps)
        nn = self.n
        self.X = np.zeros((nn, D.N_X))
        self.U = np.zeros((nn, D.N_U))
        self.t = np.zeros(nn)
        self.DG = np.zeros((nn, D.N_DIAG))
        self.DX = np.zeros((nn, D.N_X))
        self.P_all = np.tile(self.p, (nn, 1))
        self.kinds = np.full(nn, self.tire.kind, dtype=np.int64)
        self.TP = np.tile(self.tp, (nn, 1))
        self.RA = np.zeros(nn, dtype=np.int64)
        self.RB = np.zeros((nn, 31))
        self.RL = np.zeros((nn, 32))
        self.RR = np.zeros((nn, 32))
        self.RY = np.zeros(nn)
        self.XA = np.zeros((nn, 21))
        self.PM = np.zeros((nn, 21, 21))
        self.PROB = np.zeros((nn, self.J))
        self.HS = np.zeros((nn, EC.N_HEALTH))
        self.UP = np.zeros((nn, D.N_U))
        self.UM = np.zeros((nn, D.N_U))
        self.Z = np.zeros((nn, 8))
        self.ZV = np.ones((nn, 8), dtype=bool)
        self.OUT = np.zeros((nn, EC.N_OUT))
        self.ws = EC.new_workspace(self.J)
        self.rngs = [np.random.default_rng(0) for _ in range(nn)]
        self.noise_std = np.sqrt(self.sensors.z_variances)
        self.integ = np.zeros((nn, 4))
        self.x_start = np.zeros(nn)
        self.v0 = np.zeros(nn)
        self.mu_road = np.zeros(nn)
        self.active = np.ones(nn, dtype=bool)
        self.need_est = config.obs_mode == "estimated" or config.action_mode == "slip_setpoint"
        self.steps = np.zeros(nn, dtype=np.int64)

    # ---------------------------------------------------------------- reset
    def reset(self, i: int, seed: int | None) -> None:
        if seed is not None:
            self.rngs[i] = np.random.default_rng(np.random.SeedSequence([int(seed), 0xB4A]))
        rng = self.rngs[i]
        cfg = self.cfg
        road: Road
        if cfg.road_mu_range is not None:
            road = ConstantRoad(float(rng.uniform(*cfg.road_mu_range)))
        else:
            road = as_road(cfg.road)
        core = M.build_core(self.vehicle, self.tire, road, rng)
        self.RA[i], self.RB[i], self.RL[i], self.RR[i], self.RY[i] = core.road_args
        v0 = float(rng.uniform(*cfg.v0_mps)) if isinstance(cfg.v0_mps, (tuple, list)) else float(cfg.v0_mps)
        self.v0[i] = v0
        self.X[i] = M.initial_state(v0, self.vehicle.R_w_m)
        self.t[i] = 0.0
        self.U[i] = 0.0
        self.U[i, D.U_DELTA] = self.steer_at(0.0)
        self.integ[i] = 0.0
        self.steps[i] = 0
        D.outputs_batch(self.X[i:i + 1], self.U[i:i + 1], self.t[i:i + 1], self.P_all[i:i + 1], self.kinds[i:i + 1],
                        self.TP[i:i + 1], self.RA[i:i + 1], self.RB[i:i + 1], self.RL[i:i + 1], self.RR[i:i + 1],
                        self.RY[i:i + 1], self.DG[i:i + 1], self.DX[i:i + 1])
        self.mu_road[i] = float(np.mean(self.DG[i, D.D_MU:D.D_MU + 4]))
        # estimator initialised with the true state (report), equal priors
        e = self.est
        e.reset(x0_truth=self.X[i])
        self.XA[i] = e.xa
        self.PM[i] = e.P
        self.PROB[i] = e.prob
        self.HS[i] = 0.0
        self.UP[i] = self.U[i]
        self._measure(np.array([i]))
        self.OUT[i] = 0.0
        self.OUT[i, EC.O_MU_HAT] = float(self.PROB[i] @ self.hyps)
        self.OUT[i, EC.O_MU_STD] = float(np.sqrt(self.PROB[i] @ (self.hyps - self.OUT[i, EC.O_MU_HAT]) ** 2))
        self.OUT[i, EC.O_S:EC.O_S + 4] = self.DG[i, D.D_S:D.D_S + 4]
        self.OUT[i, EC.O_FZ:EC.O_FZ + 4] = self.vehicle.static_wheel_loads_N

    def steer_at(self, t: float) -> float:
        s = self.cfg.steer
        return float(s(np.array([t]))[0]) if isinstance(s, Profile) else float(s)

    # ---------------------------------------------------------------- step
    def _measure(self, idx: np.ndarray) -> None:
        dg = self.DG
        for i in idx:
            zt = np.empty(8)
            zt[0] = self.X[i, D.X_R]
            zt[1] = self.X[i, D.X_P]
            zt[2:6] = self.X[i, D.X_W:D.X_W + 4]
            zt[6] = dg[i, D.D_AX]
            zt[7] = dg[i, D.D_AY]
            self.Z[i] = zt + self.noise_std * self.rngs[i].standard_normal(8)
            self.UM[i] = self.U[i]
            self.UM[i, D.U_T:D.U_T + 4] = self.X[i, D.X_TB:D.X_TB + 4]  # brake-line pressure (actuator torque)

    def apply_action(self, actions: np.ndarray) -> None:
        cfg = self.cfg
        a = np.asarray(actions, dtype=float)
        for i in range(self.n):
            if not self.active[i]:
                continue
            ai = a[i]
            if cfg.action_mode == "total_torque":
                tb = 0.5 * (ai[0] + 1.0) * cfg.max_total_torque_Nm
                ff = self.vehicle.brake_front_fraction
                self.U[i, D.U_T:D.U_T + 4] = [0.5 * ff * tb, 0.5 * ff * tb, 0.5 * (1 - ff) * tb, 0.5 * (1 - ff) * tb]
            elif cfg.action_mode == "wheel_torque":
                self.U[i, D.U_T:D.U_T + 4] = 0.5 * (ai + 1.0) * cfg.max_wheel_torque_Nm
            else:
                sp = 0.5 * (ai + 1.0) * cfg.max_slip_setpoint
                self.U[i, D.U_T:D.U_T + 4] = self.pid(i, sp, self.slip_feedback(i))

    def slip_feedback(self, i: int) -> np.ndarray:
        if self.cfg.obs_mode == "oracle":
            return self.DG[i, D.D_S:D.D_S + 4].copy()
        return self.OUT[i, EC.O_S:EC.O_S + 4].copy()

    def pid(self, i: int, setpoint: np.ndarray, slip: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        e = setpoint - slip
        trial = self.integ[i] + e * cfg.control_dt_s
        tq = cfg.pid_kp_Nm * e + cfg.pid_ki_Nm_per_s * trial
        sat_hi = tq >= cfg.max_wheel_torque_Nm
        sat_lo = tq <= 0.0
        keep = (sat_hi & (e > 0)) | (sat_lo & (e < 0))
        self.integ[i] = np.where(keep, self.integ[i], trial)
        return np.clip(tq, 0.0, cfg.max_wheel_torque_Nm)

    def advance(self) -> None:
        """Truth over one control period for every active car, then sensors and estimators."""
        act = self.active
        idx = np.nonzero(act)[0]
        for i in idx:
            self.U[i, D.U_DELTA] = self.steer_at(self.t[i])
        self.x_start[:] = self.X[:, D.X_X]
        if idx.size == self.n:
            D.step_batch(self.X, self.U, self.t, M.TRUTH_DT_S, self.n_sub, self.P_all, self.kinds, self.TP, self.RA,
                         self.RB, self.RL, self.RR, self.RY, self.DG)
            D.outputs_batch(self.X, self.U, self.t, self.P_all, self.kinds, self.TP, self.RA, self.RB, self.RL,
                            self.RR, self.RY, self.DG, self.DX)
        else:
            sl = idx
            X, U, t, DG, DX = self.X[sl], self.U[sl], self.t[sl], self.DG[sl], self.DX[sl]
            args = (self.P_all[sl], self.kinds[sl], self.TP[sl], self.RA[sl], self.RB[sl], self.RL[sl], self.RR[sl],
                    self.RY[sl])
            D.step_batch(X, U, t, M.TRUTH_DT_S, self.n_sub, *args, DG)
            D.outputs_batch(X, U, t, *args, DG, DX)
            self.X[sl], self.t[sl], self.DG[sl] = X, t, DG
        self.steps[idx] += 1
        self._measure(idx)
        if self.need_est:
            e = self.est
            EC.estimator_step_batch(self.XA, self.PM, self.PROB, self.HS, self.UP, self.UM, self.Z, self.ZV,
                                    self.cfg.control_dt_s, True, act, e.p_model, e.p_fz, e.q, e.rdiag,
                                    e.ekf.wheel_lock_radps, e.ekf.n_substeps, self.hyps, self.tire.kind, self.tp,
                                    e.pinv, e.use6, e.mu.eps, e.mode, e.mu.min_speed_mps, *self.ws, self.OUT)
        self.UP[act] = self.UM[act]

    # ---------------------------------------------------------------- observations
    def obs_size(self) -> int:
        if self.cfg.obs_mode == "sensors":
            return 8 + 5 + 1
        return 9 + 4 + 4 + 6 + 2 + self.J + 3

    def decision(self, mu: float, v: float, fz_front: float, fz_rear: float) -> tuple[float, float, float]:
        """(minimum stopping distance [m], peak slip front, rear) from mu (tables, see __init__)."""
        mu = min(max(mu, 0.05), 1.5)
        eta, psf, psr = interp_tables(self.eta_tab, self.ps_tab, MU_TABLE, FZ_TABLE, mu, fz_front, fz_rear)
        if v > 0.1:
            a = eta * mu * G_MPS2
            tau = self.vehicle.brake_time_constant_s
            sd = v * v / (2.0 * a) + v * tau - 0.5 * a * tau * tau  # decision.stopping_distance_from_decel
        else:
            sd = 0.0
        return sd, psf, psr

    def observe(self, i: int) -> np.ndarray:
        cfg = self.cfg
        if cfg.obs_mode == "sensors":
            rw = self.vehicle.R_w_m
            z = self.Z[i]
            o = np.concatenate([[z[0], z[1] * 5.0], z[2:6] * rw / 30.0, z[6:8] / 10.0,
                                [self.UM[i, 0] / 0.5], self.UM[i, 1:5] / cfg.max_wheel_torque_Nm,
                                [self.t[i] / cfg.max_time_s]])
            return o.astype(np.float32)
        if cfg.obs_mode == "oracle":
            x = self.X[i]
            dg = self.DG[i]
            state9 = np.empty(9)
            state9[0:5] = x[0:5]
            state9[5:9] = x[D.X_W:D.X_W + 4]
            slip = dg[D.D_S:D.D_S + 4]
            alpha = dg[D.D_A:D.D_A + 4]
            fx = dg[D.D_FX:D.D_FX + 4]
            fy = np.empty(2)
            fy[0] = dg[D.D_FY] + dg[D.D_FY + 1]
            fy[1] = dg[D.D_FY + 2] + dg[D.D_FY + 3]
            mu = float(np.mean(dg[D.D_MU:D.D_MU + 4]))
            mu_std = 0.0
            prob = np.zeros(self.J)
            j = int(np.clip(np.searchsorted(self.hyps, mu), 1, self.J - 1))
            w = (mu - self.hyps[j - 1]) / (self.hyps[j] - self.hyps[j - 1])
            w = min(max(w, 0.0), 1.0)
            prob[j - 1], prob[j] = 1.0 - w, w
            fz = dg[D.D_FZ:D.D_FZ + 4]
        else:
            xa = self.XA[i]
            o = self.OUT[i]
            state9 = xa[0:9]
            slip = o[EC.O_S:EC.O_S + 4]
            alpha = o[EC.O_ALPHA:EC.O_ALPHA + 4]
            fx = xa[9:13]
            fy = xa[13:15]
            mu = float(o[EC.O_MU_HAT])
            mu_std = float(o[EC.O_MU_STD])
            prob = self.PROB[i]
            fz = o[EC.O_FZ:EC.O_FZ + 4]
        v = float(state9[0])
        sd, psf, psr = self.decision(mu, v, 0.5 * (fz[0] + fz[1]), 0.5 * (fz[2] + fz[3]))
        o = np.empty(self.obs_size())
        _assemble(state9, self.scale9, slip, alpha, fx, fy, mu, mu_std, prob, sd, psf, psr, o)
        return o.astype(np.float32)

    # ---------------------------------------------------------------- reward and termination
    def reward_and_done(self, i: int) -> tuple[float, bool, bool, float, dict[str, Any]]:
        cfg = self.cfg
        x = self.X[i]
        dg = self.DG[i]
        vx = x[D.X_VX]
        dx_m = x[D.X_X] - self.x_start[i]
        slips = dg[D.D_S:D.D_S + 4]
        locked = int(np.sum(slips > cfg.lock_slip))
        beta = math.atan2(x[D.X_VY], max(abs(vx), 1.0))
        unstable = abs(beta) > cfg.max_sideslip_rad or abs(x[D.X_R]) > cfg.max_yaw_rate_radps
        stopped = vx <= cfg.stop_speed_mps
        r = -cfg.reward_distance * dx_m / max(self.v0[i] * cfg.control_dt_s, 1e-6) * cfg.control_dt_s
        r -= cfg.reward_lock * locked * cfg.control_dt_s / 0.025
        r -= cfg.reward_sideslip * (beta / cfg.max_sideslip_rad) ** 2 * cfg.control_dt_s / 0.025
        if unstable:
            r -= cfg.reward_unstable
        if stopped and not unstable:
            r += cfg.reward_stop
        terminated = bool(stopped or unstable)
        truncated = bool(not terminated and self.t[i] >= cfg.max_time_s - 1e-9)
        cost = 1.0 if (unstable or locked > 0) else 0.0
        d = dg.copy()  # one copy; the info arrays below are views of it
        info = {
            "mu_true": float(np.mean(d[D.D_MU:D.D_MU + 4])), "slip_true": d[D.D_S:D.D_S + 4],
            "Fx_true_N": d[D.D_FX:D.D_FX + 4], "Fy_true_N": d[D.D_FY:D.D_FY + 4],
            "position_m": np.array([x[D.X_X], x[D.X_Y]]), "speed_mps": float(vx),
            "mu_hat": float(self.OUT[i, EC.O_MU_HAT]), "mu_std": float(self.OUT[i, EC.O_MU_STD]),
            "distance_m": float(x[D.X_X]), "stopped": bool(stopped), "unstable": bool(unstable),
            "locked_wheels": locked, "cost": cost, "ekf_diverged": bool(self.HS[i, EC.H_DIVERGED] > 0),
            "t_s": float(self.t[i]),
        }
        return float(r), terminated, truncated, cost, info
