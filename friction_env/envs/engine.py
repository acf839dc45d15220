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
from ..estimation.decision import (
    FZ_TABLE,
    MU_TABLE,
    decision_tables,
    drag_per_mass,
    interp_tables,
    stopping_distance_core,
)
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


@jit
def observe_batch(oracle, X, DG, XA, OUT, PROB, hyps, eta_tab, ps_tab, mus, fzs, scale9, tau, cdrag, g, out):
    """Observations of every car (estimated or oracle layout) into out (N, 28 + J)."""
    n = X.shape[0]
    J = hyps.shape[0]
    state9 = np.empty(9)
    slip = np.empty(4)
    alpha = np.empty(4)
    fx = np.empty(4)
    fy = np.empty(2)
    prob = np.empty(J)
    fz = np.empty(4)
    for c in range(n):
        if oracle:
            for k in range(5):
                state9[k] = X[c, k]
            for k in range(4):
                state9[5 + k] = X[c, D.X_W + k]
                slip[k] = DG[c, D.D_S + k]
                alpha[k] = DG[c, D.D_A + k]
                fx[k] = DG[c, D.D_FX + k]
                fz[k] = DG[c, D.D_FZ + k]
            fy[0] = DG[c, D.D_FY] + DG[c, D.D_FY + 1]
            fy[1] = DG[c, D.D_FY + 2] + DG[c, D.D_FY + 3]
            mu = 0.25 * (DG[c, D.D_MU] + DG[c, D.D_MU + 1] + DG[c, D.D_MU + 2] + DG[c, D.D_MU + 3])
            mu_std = 0.0
            for j in range(J):
                prob[j] = 0.0
            j = 1
            while j < J - 1 and hyps[j] < mu:
                j += 1
            w = (mu - hyps[j - 1]) / (hyps[j] - hyps[j - 1])
            w = min(max(w, 0.0), 1.0)
            prob[j - 1] = 1.0 - w
            prob[j] = w
        else:
            for k in range(9):
                state9[k] = XA[c, k]
            for k in range(4):
                slip[k] = OUT[c, EC.O_S + k]
                alpha[k] = OUT[c, EC.O_ALPHA + k]
                fx[k] = XA[c, 9 + k]
                fz[k] = OUT[c, EC.O_FZ + k]
            fy[0] = XA[c, 13]
            fy[1] = XA[c, 14]
            mu = OUT[c, EC.O_MU_HAT]
            mu_std = OUT[c, EC.O_MU_STD]
            for j in range(J):
                prob[j] = PROB[c, j]
        v = state9[0]
        mu_c = min(max(mu, 0.05), 1.5)
        eta, psf, psr = interp_tables(eta_tab, ps_tab, mus, fzs, mu_c, 0.5 * (fz[0] + fz[1]), 0.5 * (fz[2] + fz[3]))
        sd = stopping_distance_core(v, eta * mu_c * g, tau, cdrag) if v > 0.1 else 0.0
        _assemble(state9, scale9, slip, alpha, fx, fy, mu, mu_std, prob, sd, psf, psr, out[c])


@jit
def reward_batch(X, DG, x_start, v0, t, lock_slip, max_beta, max_r, stop_speed, max_time, k, w_dist, w_lock, w_beta,
                 w_unstable, w_stop, r, term, trunc, cost, locked, stopped, unstable):
    """Reward, termination and safety cost of every car (see the env docstring)."""
    for c in range(X.shape[0]):
        vx = X[c, D.X_VX]
        nl = 0
        for w in range(4):
            if DG[c, D.D_S + w] > lock_slip:
                nl += 1
        beta = math.atan2(X[c, D.X_VY], max(abs(vx), 1.0))
        un = abs(beta) > max_beta or abs(X[c, D.X_R]) > max_r
        st = vx <= stop_speed
        rc = -w_dist * (X[c, D.X_X] - x_start[c]) / max(v0[c], 1e-6)
        rc -= w_lock * nl * k
        rc -= w_beta * (beta / max_beta) ** 2 * k
        if un:
            rc -= w_unstable
        if st and not un:
            rc += w_stop
        r[c] = rc
        term[c] = st or un
        trunc[c] = (not term[c]) and t[c] >= max_time - 1e-9
        cost[c] = 1.0 if (un or nl > 0) else 0.0
        locked[c] = nl
        stopped[c] = st
        unstable[c] = un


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
        self.active = np.ones(nn, dtype=bool)
        self._all_idx = np.arange(nn)
        self.valve_shares = self.vehicle.valve_shares[None, :]
        self.steer_profile = isinstance(config.steer, Profile)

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
        D.outputs_batch(self.X[i:i + 1], self.U[i:i + 1], self.t[i:i + 1], self.P_all[i:i + 1], self.kinds[i:i + 1],
                        self.TP[i:i + 1], self.RA[i:i + 1], self.RB[i:i + 1], self.RL[i:i + 1], self.RR[i:i + 1],
                        self.RY[i:i + 1], self.DG[i:i + 1], self.DX[i:i + 1])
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
        """Eq. (A.20) measurements with Table 4 noise (each car its own noise stream) and the
        measured inputs (brake-line pressure = actuator torque)."""
        full = idx.size == self.n
        X, dg = (self.X, self.DG) if full else (self.X[idx], self.DG[idx])
        zt = np.empty((idx.size, 8))
        zt[:, 0] = X[:, D.X_R]
        zt[:, 1] = X[:, D.X_P]
        zt[:, 2:6] = X[:, D.X_W:D.X_W + 4]
        zt[:, 6] = dg[:, D.D_AX]
        zt[:, 7] = dg[:, D.D_AY]
        if idx.size == 1:
            noise = self.rngs[int(idx[0])].standard_normal(8)[None, :]
        else:
            noise = np.stack([self.rngs[i].standard_normal(8) for i in idx])
        if full:
            np.multiply(self.noise_std, noise, out=self.Z)
            self.Z += zt
            self.UM[:] = self.U
            self.UM[:, D.U_T:D.U_T + 4] = X[:, D.X_TB:D.X_TB + 4]
        else:
            self.Z[idx] = zt + self.noise_std * noise
            um = self.U[idx].copy()
            um[:, D.U_T:D.U_T + 4] = X[:, D.X_TB:D.X_TB + 4]
            self.UM[idx] = um

    def apply_action(self, actions: np.ndarray) -> None:
        """Map actions (N, k) in [-1, 1] to wheel torque commands of the active cars."""
        cfg = self.cfg
        a = np.asarray(actions, dtype=float)
        act = self.active
        if cfg.action_mode == "total_torque":
            tq = (0.5 * cfg.max_total_torque_Nm) * (a[:, 0:1] + 1.0) * self.valve_shares
        elif cfg.action_mode == "wheel_torque":
            tq = 0.5 * (a + 1.0) * cfg.max_wheel_torque_Nm
        else:
            # internal PID on the EKF slip (the true slip in oracle mode), no wind-up while saturated
            sp = 0.5 * (a + 1.0) * cfg.max_slip_setpoint
            fb = self.DG[:, D.D_S:D.D_S + 4] if cfg.obs_mode == "oracle" else self.OUT[:, EC.O_S:EC.O_S + 4]
            e = sp - fb
            trial = self.integ + e * cfg.control_dt_s
            tq = cfg.pid_kp_Nm * e + cfg.pid_ki_Nm_per_s * trial
            keep = ((tq >= cfg.max_wheel_torque_Nm) & (e > 0)) | ((tq <= 0.0) & (e < 0))
            self.integ[act] = np.where(keep, self.integ, trial)[act]
            tq = np.clip(tq, 0.0, cfg.max_wheel_torque_Nm)
        if act.all():
            self.U[:, D.U_T:D.U_T + 4] = tq
        else:
            self.U[act, D.U_T:D.U_T + 4] = tq[act]

    def advance(self) -> None:
        """Truth over one control period for every active car, then sensors and estimators."""
        act = self.active
        full = bool(act.all())
        idx = self._all_idx if full else np.nonzero(act)[0]
        if self.steer_profile:
            self.U[idx, D.U_DELTA] = self.cfg.steer(self.t[idx])
        self.x_start[:] = self.X[:, D.X_X]
        if full:
            D.step_and_outputs(self.X, self.U, self.t, M.TRUTH_DT_S, self.n_sub, self.P_all, self.kinds, self.TP,
                               self.RA, self.RB, self.RL, self.RR, self.RY, self.DG, self.DX)
        else:
            sl = idx
            X, U, t, DG, DX = self.X[sl], self.U[sl], self.t[sl], self.DG[sl], self.DX[sl]
            D.step_and_outputs(X, U, t, M.TRUTH_DT_S, self.n_sub, self.P_all[sl], self.kinds[sl], self.TP[sl],
                               self.RA[sl], self.RB[sl], self.RL[sl], self.RR[sl], self.RY[sl], DG, DX)
            self.X[sl], self.t[sl], self.DG[sl] = X, t, DG
        self._measure(idx)
        # the estimator runs in every obs mode: info["mu_hat"] and the slip loop need it
        EC.estimator_step_batch(self.XA, self.PM, self.PROB, self.HS, self.UP, self.UM, self.Z, self.ZV,
                                self.cfg.control_dt_s, True, act, self.est.model, self.ws, self.OUT)
        if full:
            self.UP[:] = self.UM
        else:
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
        sd = stopping_distance_core(v, eta * mu * G_MPS2, self.vehicle.brake_time_constant_s,
                                    drag_per_mass(self.vehicle)) if v > 0.1 else 0.0
        return sd, psf, psr

    def observe_all(self) -> np.ndarray:
        """Observations of all cars, (N, obs_size) float32."""
        cfg = self.cfg
        if cfg.obs_mode == "sensors":
            rw = self.vehicle.R_w_m
            o = np.empty((self.n, 14))
            o[:, 0] = self.Z[:, 0]
            o[:, 1] = self.Z[:, 1] * 5.0
            o[:, 2:6] = self.Z[:, 2:6] * rw / 30.0
            o[:, 6:8] = self.Z[:, 6:8] / 10.0
            o[:, 8] = self.UM[:, 0] / 0.5
            o[:, 9:13] = self.UM[:, 1:5] / cfg.max_wheel_torque_Nm
            o[:, 13] = self.t / cfg.max_time_s
            return np.clip(o, -10.0, 10.0).astype(np.float32)
        out = np.empty((self.n, self.obs_size()))
        observe_batch(cfg.obs_mode == "oracle", self.X, self.DG, self.XA, self.OUT, self.PROB, self.hyps,
                      self.eta_tab, self.ps_tab, MU_TABLE, FZ_TABLE, self.scale9, self.vehicle.brake_time_constant_s,
                      drag_per_mass(self.vehicle), G_MPS2, out)
        return out.astype(np.float32)

    def observe(self, i: int) -> np.ndarray:
        return self.observe_all()[i]

    # ---------------------------------------------------------------- reward and termination
    def _rewards(self) -> tuple[np.ndarray, ...]:
        cfg = self.cfg
        n = self.n
        r, cost = np.empty(n), np.empty(n)
        term, trunc = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
        locked = np.empty(n, dtype=np.int64)
        stopped, unstable = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
        reward_batch(self.X, self.DG, self.x_start, self.v0, self.t, cfg.lock_slip, cfg.max_sideslip_rad,
                     cfg.max_yaw_rate_radps, cfg.stop_speed_mps, cfg.max_time_s, cfg.control_dt_s / 0.025,
                     cfg.reward_distance, cfg.reward_lock, cfg.reward_sideslip, cfg.reward_unstable, cfg.reward_stop,
                     r, term, trunc, cost, locked, stopped, unstable)
        return r, term, trunc, cost, locked, stopped, unstable

    def reward_all(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Rewards, terminated, truncated and the info arrays (leading axis: car)."""
        r, term, trunc, cost, locked, stopped, unstable = self._rewards()
        X, dg = self.X, self.DG
        info = {
            "mu_true": dg[:, D.D_MU:D.D_MU + 4].mean(axis=1), "slip_true": dg[:, D.D_S:D.D_S + 4].copy(),
            "Fx_true_N": dg[:, D.D_FX:D.D_FX + 4].copy(), "Fy_true_N": dg[:, D.D_FY:D.D_FY + 4].copy(),
            "position_m": X[:, D.X_X:D.X_Y + 1].copy(), "speed_mps": X[:, D.X_VX].copy(),
            "mu_hat": self.OUT[:, EC.O_MU_HAT].copy(), "mu_std": self.OUT[:, EC.O_MU_STD].copy(),
            "distance_m": X[:, D.X_X].copy(), "stopped": stopped, "unstable": unstable,
            "locked_wheels": locked, "cost": cost, "ekf_diverged": self.HS[:, EC.H_DIVERGED] > 0,
            "t_s": self.t.copy(),
        }
        return r, term, trunc, info

    def reward_and_done(self, i: int) -> tuple[float, bool, bool, float, dict[str, Any]]:
        """Scalar view for car i (the scalar env's path)."""
        r, term, trunc, cost, locked, stopped, unstable = self._rewards()
        x = self.X[i]
        d = self.DG[i].copy()
        info = {
            "mu_true": 0.25 * (d[D.D_MU] + d[D.D_MU + 1] + d[D.D_MU + 2] + d[D.D_MU + 3]),
            "slip_true": d[D.D_S:D.D_S + 4],
            "Fx_true_N": d[D.D_FX:D.D_FX + 4], "Fy_true_N": d[D.D_FY:D.D_FY + 4],
            "position_m": x[D.X_X:D.X_Y + 1].copy(), "speed_mps": float(x[D.X_VX]),
            "mu_hat": float(self.OUT[i, EC.O_MU_HAT]), "mu_std": float(self.OUT[i, EC.O_MU_STD]),
            "distance_m": float(x[D.X_X]), "stopped": bool(stopped[i]), "unstable": bool(unstable[i]),
            "locked_wheels": int(locked[i]), "cost": float(cost[i]),
            "ekf_diverged": bool(self.HS[i, EC.H_DIVERGED] > 0), "t_s": float(self.t[i]),
        }
        return float(r[i]), bool(term[i]), bool(trunc[i]), float(cost[i]), info
