"""``friction_env/Braking-v0``: an emergency-braking maneuver with the EKF in the loop.

An episode starts at ``v0_mps`` with free-rolling wheels and ends when the car has stopped
(``stop_speed_mps``), when it loses stability (|sideslip| > ``max_sideslip_rad`` or |yaw
rate| > ``max_yaw_rate_radps``: terminated) or at ``max_time_s`` (truncated). The truth runs
at 1 kHz (RK4); sensors, the EKF + mu identification and the agent run every ``control_dt_s``.
The car is the shared vehicle stack (:mod:`friction_env.stack`); this module is the task.

## Observation

``obs_mode="estimated"`` from the EKF, ``"oracle"`` the same quantities from the truth; one
layout, float32, J = number of mu hypotheses (24 with the default "fine" grid, 13 with the
report's). ``env.unwrapped.obs_layout`` has the names, slices and scales;
``env.unwrapped.observation_structure`` the sizes.

{estimated_table}

All entries are clipped to [-10, 10]. ``obs_mode="sensors"`` gives the raw measurements and
inputs:

{sensors_table}

## Action

Box [-1, 1], mapped linearly from [-1, 1] to [0, max]:

| action_mode | shape | physical |
|---|---|---|
| ``total_torque`` | (1,) | Tb in [0, max_total_torque_Nm] through the 70/30 valve |
| ``wheel_torque`` | (4,) | T_i in [0, max_wheel_torque_Nm] |
| ``slip_setpoint`` | (4,) | slip set-point in [0, max_slip_setpoint], held by the stack's slip PID |

The slip PID acts on the EKF slip (the true slip in oracle mode).

## Rewards

Per step: ``-(distance travelled)/v0`` (so an episode sums to minus the stopping distance over
v0, in seconds), ``-reward_lock`` per locked wheel (slip > ``lock_slip``, per 25 ms),
``-reward_sideslip (beta / max_sideslip)^2`` (per 25 ms), ``-reward_unstable`` once on loss of
stability, ``+reward_stop`` on a stable stop.

## Episode end

Terminated on a stop (vx <= ``stop_speed_mps``) or loss of stability; truncated at ``max_time_s``.

## Info

``mu_true`` (mean over the four contact points), ``slip_true``, ``Fx_true_N``, ``Fy_true_N``
(per wheel), ``peak_slip_true`` (front, rear: the tyre model at the true mu and axle loads),
``ax_mps2``, ``ay_mps2`` (true accelerations), ``position_m`` (X, Y), ``speed_mps``,
``mu_hat``, ``mu_std``, ``mu_lo90``, ``mu_hi90`` (the smallest hypothesis set holding >= 90 % of
the posterior, padded by half a grid step), ``mu_mismatch`` (the estimated forces and slips fit
no hypothesis, sustained: "cannot tell"), ``mu_fit`` (the best hypothesis's mean squared
normalised force residual), ``distance_m`` (X travelled), ``stopped``, ``unstable``,
``locked_wheels``, ``cost`` (1 when unstable or any wheel locked, else 0: a safety cost for
constrained RL), ``ekf_diverged`` (the EKF health flag), ``t_s``.

## Arguments

{arguments_table}
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from gymnasium import spaces

from .. import dynamics as D
from .. import maneuver as M
from .. import sensor_core as SC
from .._jit import jit
from .._validate import ConfigError, check_range
from ..estimation import core as EC
from ..estimation.decision import interp_tables, stopping_distance_core
from ..estimation.ekf_core import E_FX, E_FYF, E_FYR, E_P, E_PHI, E_R, E_VX, E_VY, E_W
from ..estimation.estimator import WIDE_HYPOTHESES
from ..params import G_MPS2
from ..stack import Feature, ObsLayout, StackConfig
from ..stack import kernels as K
from .shell import TaskEnv, TaskVectorEnv
from .task import Task, TaskConfig

OBS_MODES = ("estimated", "oracle", "sensors")
ACTION_MODES = ("wheel_torque", "total_torque", "slip_setpoint")

#: the keys shared with :class:`friction_env.stack.StackConfig` (``sensor_preset`` is its ``sensors``)
_STACK_KEYS = ("vehicle", "tire", "road", "road_mu_range", "v0_mps", "steer", "control_dt_s", "mu_mode", "mu_weights",
               "mu_hypotheses", "mu_robust", "mu_shapes", "max_wheel_torque_Nm", "pid_kp_Nm", "pid_ki_Nm_per_s",
               "slip_handover_mps", "grade", "headwind_mps")


#: the stack's defaults, the single source for the keys Braking-v0 passes through
_S: dict[str, Any] = {f.name: f.default for f in fields(StackConfig)}


@dataclass(frozen=True)
class BrakingConfig(TaskConfig):
    """Configuration of ``friction_env/Braking-v0`` (keyword arguments of ``gym.make``).

    vehicle, tire: names or objects (as :func:`friction_env.simulate`).
    road: a friction in (0, 1.5], a road object, or None with ``road_mu_range`` set.
    road_mu_range: (lo, hi): each episode draws a constant mu uniformly in [lo, hi].
    v0_mps: initial speed, or (lo, hi) drawn uniformly per episode.
    steer: front steer [rad], constant or a :class:`friction_env.Profile` of episode time.
    obs_mode, action_mode: see the env docstring.
    control_dt_s: agent/estimator period (a multiple of the 1 ms truth step).
    sensor_preset: Table 4 preset name, a SensorConfig (sample_dt_s = control_dt_s) or a mapping.
    max_time_s: truncation time.
    grade, headwind_mps: road grade (rise over run) and headwind [m/s], constants or (lo, hi) per
        episode; unknown to the estimator.
    mu_mode, mu_hypotheses, mu_robust, mu_shapes: the identification (defaults
        :data:`friction_env.estimation.ENV_MU_DEFAULTS`: "interval", "fine", True, "library");
        "fixed", "report", False, "tyre" is the report's estimator (the Fig. 14 reproduction uses it).
    """

    vehicle: Any = _S["vehicle"]
    tire: Any = _S["tire"]
    road: Any = _S["road"]
    road_mu_range: tuple[float, float] | None = _S["road_mu_range"]
    v0_mps: float | tuple[float, float] = _S["v0_mps"]
    steer: Any = _S["steer"]
    obs_mode: str = "estimated"
    action_mode: str = "total_torque"
    control_dt_s: float = _S["control_dt_s"]
    sensor_preset: Any = _S["sensors"]
    max_time_s: float = 15.0
    max_wheel_torque_Nm: float = _S["max_wheel_torque_Nm"]
    max_total_torque_Nm: float = 12000.0
    max_slip_setpoint: float = 0.3
    pid_kp_Nm: float = _S["pid_kp_Nm"]
    pid_ki_Nm_per_s: float = _S["pid_ki_Nm_per_s"]
    slip_handover_mps: float = _S["slip_handover_mps"]
    stop_speed_mps: float = 0.3
    max_sideslip_rad: float = 0.35
    max_yaw_rate_radps: float = 1.5
    lock_slip: float = 0.95
    reward_distance: float = 1.0
    reward_lock: float = 0.05
    reward_sideslip: float = 1.0
    reward_unstable: float = 10.0
    reward_stop: float = 1.0
    mu_mode: str = _S["mu_mode"]
    mu_weights: Any = _S["mu_weights"]
    mu_hypotheses: Any = _S["mu_hypotheses"]
    mu_robust: bool = _S["mu_robust"]
    mu_shapes: Any = _S["mu_shapes"]
    grade: float | tuple[float, float] = _S["grade"]
    headwind_mps: float | tuple[float, float] = _S["headwind_mps"]
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.obs_mode not in OBS_MODES:
            raise ConfigError(f"obs_mode = {self.obs_mode!r}; allowed: {list(OBS_MODES)}")
        if self.action_mode not in ACTION_MODES:
            raise ConfigError(f"action_mode = {self.action_mode!r}; allowed: {list(ACTION_MODES)}")
        if self.extra:
            raise ConfigError(f"unknown key(s) {sorted(self.extra)}; allowed: {config_keys()}")
        self.stack_config()  # validates the vehicle, road, speeds, sensors, estimator and actuator keys
        check_range("max_time_s", self.max_time_s, 0.1, 600.0, unit="s")
        check_range("max_total_torque_Nm", self.max_total_torque_Nm, 0.0, M.MAX_TOTAL_BRAKE_TORQUE_NM, lo_open=True)
        check_range("max_slip_setpoint", self.max_slip_setpoint, 0.0, 1.0, lo_open=True)
        check_range("stop_speed_mps", self.stop_speed_mps, 0.05, 5.0, unit="m/s")
        check_range("max_sideslip_rad", self.max_sideslip_rad, 0.0, 1.5, lo_open=True, unit="rad")
        check_range("max_yaw_rate_radps", self.max_yaw_rate_radps, 0.0, 10.0, lo_open=True, unit="rad/s")
        check_range("lock_slip", self.lock_slip, 0.0, 1.0, lo_open=True)
        for k in ("reward_distance", "reward_lock", "reward_sideslip", "reward_unstable", "reward_stop"):
            check_range(k, getattr(self, k), 0.0, 1e6)

    @classmethod
    def keys(cls) -> list[str]:
        return config_keys()

    def stack_config(self) -> StackConfig:
        return StackConfig(sensors=self.sensor_preset, **{k: getattr(self, k) for k in _STACK_KEYS})


def config_keys() -> list[str]:
    return [f.name for f in fields(BrakingConfig) if f.name != "extra"]


def make_config(kwargs: Any) -> BrakingConfig:
    return BrakingConfig.from_kwargs(kwargs)


# ---------------------------------------------------------------------------- layouts
def estimated_layout(n_hyp: int) -> ObsLayout:
    """The estimated/oracle observation layout (J = n_hyp hypotheses)."""
    wl = ("fl", "fr", "rl", "rr")
    return ObsLayout([
        Feature("vx", 1, "m/s", 30.0, "longitudinal speed"),
        Feature("vy", 1, "m/s", 5.0, "lateral speed"),
        Feature("yaw_rate", 1, "rad/s", 1.0, "yaw rate r"),
        Feature("roll_rate", 1, "rad/s", 1.0, "roll rate p"),
        Feature("roll", 1, "rad", 0.2, "roll angle phi"),
        Feature("wheel_speed", 4, "m/s", 30.0, "wheel surface speeds omega R_w", labels=wl),
        Feature("slip", 4, "-", None, "longitudinal slip (braking positive)", "clipped to [-1, 1]", wl),
        Feature("slip_angle", 4, "rad", 0.3, "slip angles", labels=wl),
        Feature("Fx", 4, "N", 5000.0, "longitudinal tyre forces (braking positive)", labels=wl),
        Feature("Fy_axle", 2, "N", 10000.0, "lateral force per axle", labels=("front", "rear")),
        Feature("mu_hat", 1, "-", 1.0, "mu estimate (oracle: true mean mu)"),
        Feature("mu_std", 1, "-", 1.0, "mu posterior standard deviation (oracle: 0)"),
        Feature("mu_prob", n_hyp, "-", 1.0, "Pr[mu_j] over the hypotheses (oracle: the two around mu, linearly)"),
        Feature("stopping_distance", 1, "m", 100.0, "minimum stopping distance from mu and the current speed"),
        Feature("peak_slip", 2, "-", 1.0, "peak-slip set-point (tyre model at mu)", labels=("front", "rear")),
    ])


def sensors_layout(max_wheel_torque_Nm: float, max_time_s: float) -> ObsLayout:
    wl = ("fl", "fr", "rl", "rr")
    return ObsLayout([
        Feature("z_yaw_rate", 1, "rad/s", 1.0, "measured yaw rate"),
        Feature("z_roll_rate", 1, "rad/s", 0.2, "measured roll rate", "x 5"),
        Feature("z_wheel_speed", 4, "m/s", 30.0, "measured wheel surface speeds omega R_w", labels=wl),
        Feature("z_accel", 2, "m/s^2", 10.0, "measured accelerations", labels=("ax", "ay")),
        Feature("u_steer", 1, "rad", 0.5, "measured front steer"),
        Feature("u_torque", 4, "N m", max_wheel_torque_Nm, "measured brake torques", "/ max_wheel_torque_Nm", wl),
        Feature("time", 1, "s", max_time_s, "episode time", "/ max_time_s"),
    ])


# ---------------------------------------------------------------------------- kernels
# feature order of ``estimated_layout`` (its offsets array is indexed with these)
F_VX, F_VY, F_R, F_P, F_PHI, F_WHEEL, F_SLIP, F_ALPHA, F_FX, F_FY, F_MU, F_MU_STD, F_PROB, F_SD, F_PS = range(15)


@jit
def _assemble(state9, slip, alpha, fx, fy, mu, mu_std, prob, sd, psf, psr, off, scale, out):
    """Observation vector of ``estimated_layout``: physical values at the feature offsets ``off``,
    divided by the layout's per-entry ``scale``, clipped to [-10, 10] (slip to [-1, 1] first)."""
    for k in range(5):  # vx, vy, r, p, phi: features F_VX..F_PHI
        out[off[F_VX + k]] = state9[k]
    for k in range(4):
        out[off[F_WHEEL] + k] = state9[5 + k]
        out[off[F_SLIP] + k] = min(max(slip[k], -1.0), 1.0)
        out[off[F_ALPHA] + k] = alpha[k]
        out[off[F_FX] + k] = fx[k]
    out[off[F_FY]] = fy[0]
    out[off[F_FY] + 1] = fy[1]
    out[off[F_MU]] = mu
    out[off[F_MU_STD]] = mu_std
    for j in range(prob.shape[0]):
        out[off[F_PROB] + j] = prob[j]
    out[off[F_SD]] = sd
    out[off[F_PS]] = psf
    out[off[F_PS] + 1] = psr
    for k in range(out.shape[0]):
        out[k] = min(max(out[k] / scale[k], -10.0), 10.0)


@jit
def observe_batch(oracle, X, DG, XA, OUT, PROB, hyps, tables, rw, tau, cdrag, g, off, scale, out):
    """Observations of every car (estimated or oracle layout) into out (N, layout size)."""
    eta_tab, ps_tab, mus, fzs = tables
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
            state9[0] = X[c, D.X_VX]
            state9[1] = X[c, D.X_VY]
            state9[2] = X[c, D.X_R]
            state9[3] = X[c, D.X_P]
            state9[4] = X[c, D.X_PHI]
            for k in range(4):
                state9[5 + k] = X[c, D.X_W + k] * rw
                slip[k] = DG[c, D.D_S + k]
                alpha[k] = DG[c, D.D_A + k]
                fx[k] = DG[c, D.D_FX + k]
                fz[k] = DG[c, D.D_FZ + k]
            fy[0] = DG[c, D.D_FY] + DG[c, D.D_FY + 1]
            fy[1] = DG[c, D.D_FY + 2] + DG[c, D.D_FY + 3]
            eta, psf, psr, mu = K.true_decision(DG, c, tables)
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
            state9[0] = XA[c, E_VX]
            state9[1] = XA[c, E_VY]
            state9[2] = XA[c, E_R]
            state9[3] = XA[c, E_P]
            state9[4] = XA[c, E_PHI]
            for k in range(4):
                state9[5 + k] = XA[c, E_W + k] * rw
                slip[k] = OUT[c, EC.O_S + k]
                alpha[k] = OUT[c, EC.O_ALPHA + k]
                fx[k] = XA[c, E_FX + k]
                fz[k] = OUT[c, EC.O_FZ + k]
            fy[0] = XA[c, E_FYF]
            fy[1] = XA[c, E_FYR]
            mu = OUT[c, EC.O_MU_HAT]
            mu_std = OUT[c, EC.O_MU_STD]
            for j in range(J):
                prob[j] = PROB[c, j]
            eta, psf, psr = interp_tables(eta_tab, ps_tab, mus, fzs, min(max(mu, 0.05), 1.5), 0.5 * (fz[0] + fz[1]),
                                          0.5 * (fz[2] + fz[3]))
        v = state9[0]
        mu_c = min(max(mu, 0.05), 1.5)
        sd = stopping_distance_core(v, eta * mu_c * g, tau, cdrag) if v > 0.1 else 0.0
        _assemble(state9, slip, alpha, fx, fy, mu, mu_std, prob, sd, psf, psr, off, scale, out[c])


@jit(fastmath=False)  # strict IEEE: the same bits whether inlined in the scalar kernel or called alone
def reward_batch(X, DG, x_start, v0, t, rp, res):
    """Reward, termination and safety cost of every car (see the env docstring).

    rp: (lock_slip, max_sideslip, max_yaw_rate, stop_speed, max_time, per-25-ms factor, w_distance,
    w_lock, w_sideslip, w_unstable, w_stop); res: the output arrays (reward, terminated, truncated,
    cost, locked wheels, stopped, unstable)."""
    lock_slip, max_beta, max_r, stop_speed, max_time, k, w_dist, w_lock, w_beta, w_unstable, w_stop = rp
    r, term, trunc, cost, locked, stopped, unstable = res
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


# scalar-path info vector (one compiled call fills rewards, flags and info of one car)
I_MU, I_SLIP, I_FX, I_FY, I_PS, I_AX, I_AY, I_POS, I_V = 0, 1, 5, 9, 13, 15, 16, 17, 19
I_MU_HAT, I_MU_STD, I_STOP, I_UNST, I_LOCK, I_COST, I_DIV, I_T, I_R, I_TERM, I_TRUNC = range(20, 31)
I_MU_LO, I_MU_HI, I_MISMATCH, I_FIT = range(31, 35)
N_INFO = 35


@jit(fastmath=False)
def evaluate_one_kernel(c, X, DG, OUT, HS, x_start, v0, t, rp, tables, res, buf):
    """Rewards and flags of every car (:func:`reward_batch`), then car c's info into buf (N_INFO)."""
    reward_batch(X, DG, x_start, v0, t, rp, res)
    r, term, trunc, cost, locked, stopped, unstable = res
    buf[I_MU] = 0.25 * (DG[c, D.D_MU] + DG[c, D.D_MU + 1] + DG[c, D.D_MU + 2] + DG[c, D.D_MU + 3])
    for w in range(4):
        buf[I_SLIP + w] = DG[c, D.D_S + w]
        buf[I_FX + w] = DG[c, D.D_FX + w]
        buf[I_FY + w] = DG[c, D.D_FY + w]
    _e, buf[I_PS], buf[I_PS + 1], _mu = K.true_decision(DG, c, tables)
    buf[I_AX] = DG[c, D.D_AX]
    buf[I_AY] = DG[c, D.D_AY]
    buf[I_POS] = X[c, D.X_X]
    buf[I_POS + 1] = X[c, D.X_Y]
    buf[I_V] = X[c, D.X_VX]
    buf[I_MU_HAT] = OUT[c, EC.O_MU_HAT]
    buf[I_MU_STD] = OUT[c, EC.O_MU_STD]
    buf[I_MU_LO] = OUT[c, EC.O_MU_LO90]
    buf[I_MU_HI] = OUT[c, EC.O_MU_HI90]
    buf[I_MISMATCH] = OUT[c, EC.O_MISMATCH]
    buf[I_FIT] = OUT[c, EC.O_FIT]
    buf[I_STOP] = 1.0 if stopped[c] else 0.0
    buf[I_UNST] = 1.0 if unstable[c] else 0.0
    buf[I_LOCK] = locked[c]
    buf[I_COST] = cost[c]
    buf[I_DIV] = 1.0 if HS[c, EC.H_DIVERGED] > 0 else 0.0
    buf[I_T] = t[c]
    buf[I_R] = r[c]
    buf[I_TERM] = 1.0 if term[c] else 0.0
    buf[I_TRUNC] = 1.0 if trunc[c] else 0.0


# ---------------------------------------------------------------------------- the task
class BrakingTask(Task):
    """Emergency braking on the shared stack."""

    config_cls = BrakingConfig
    env_id = "friction_env/Braking-v0"

    def __init__(self, config: BrakingConfig, n: int):
        super().__init__(config, n)
        st = self.stack
        self.off = self.obs_layout.offsets()
        self.scale = self.obs_layout.scales()
        self._oracle = config.obs_mode == "oracle"
        self._feedback = "true" if self._oracle else "estimated"
        nn = self.n
        self._r, self._cost = np.empty(nn), np.empty(nn)
        self._term, self._trunc = np.empty(nn, dtype=bool), np.empty(nn, dtype=bool)
        self._locked = np.empty(nn, dtype=np.int64)
        self._stopped, self._unstable = np.empty(nn, dtype=bool), np.empty(nn, dtype=bool)
        self._res = (self._r, self._term, self._trunc, self._cost, self._locked, self._stopped, self._unstable)
        self._k = config.control_dt_s / 0.025
        self._tau = st.vehicle.brake_time_constant_s
        c = config
        self._rp = (float(c.lock_slip), float(c.max_sideslip_rad), float(c.max_yaw_rate_radps), float(c.stop_speed_mps),
                    float(c.max_time_s), float(self._k), float(c.reward_distance), float(c.reward_lock),
                    float(c.reward_sideslip), float(c.reward_unstable), float(c.reward_stop))

    def build_layout(self) -> ObsLayout:
        cfg = self.config
        if cfg.obs_mode == "sensors":
            return sensors_layout(cfg.max_wheel_torque_Nm, cfg.max_time_s)
        return estimated_layout(self.stack.J)

    def build_action_space(self) -> spaces.Box:
        n_act = 1 if self.config.action_mode == "total_torque" else 4
        return spaces.Box(-1.0, 1.0, (n_act,), np.float32)

    def apply_action(self, actions: np.ndarray) -> None:
        cfg = self.config
        a = np.asarray(actions, dtype=float)
        st = self.stack
        if cfg.action_mode == "total_torque":
            st.set_total_torque((0.5 * cfg.max_total_torque_Nm) * (a[:, 0:1] + 1.0))
        elif cfg.action_mode == "wheel_torque":
            st.set_wheel_torques(0.5 * (a + 1.0) * cfg.max_wheel_torque_Nm)
        else:
            st.slip_control(0.5 * (a + 1.0) * cfg.max_slip_setpoint, self._feedback)

    def observe(self) -> np.ndarray:
        cfg = self.config
        st = self.stack
        if cfg.obs_mode == "sensors":
            rw = st.vehicle.R_w_m
            o = np.empty((self.n, self.obs_layout.size))
            lay = self.obs_layout
            z, um = st.Z, st.UM
            o[:, lay.index("z_yaw_rate")] = z[:, SC.Z_R]
            o[:, lay.index("z_roll_rate")] = z[:, SC.Z_P] * 5.0
            o[:, lay.slice("z_wheel_speed")] = z[:, SC.Z_OMEGA:SC.Z_OMEGA + 4] * rw / 30.0
            o[:, lay.slice("z_accel")] = z[:, SC.Z_AX:SC.Z_AY + 1] / 10.0
            o[:, lay.index("u_steer")] = um[:, D.U_DELTA] / 0.5
            o[:, lay.slice("u_torque")] = um[:, D.U_T:D.U_T + 4] / cfg.max_wheel_torque_Nm
            o[:, lay.index("time")] = st.t / cfg.max_time_s
            return np.clip(o, -10.0, 10.0).astype(np.float32)
        out = np.empty((self.n, self.obs_layout.size))
        observe_batch(self._oracle, st.X, st.DG, st.XA, st.OUT, st.PROB, st.hyps, st.tables, st.vehicle.R_w_m,
                      self._tau, st.cdrag, G_MPS2, self.off, self.scale, out)
        return out.astype(np.float32)

    def _rewards(self) -> None:
        st = self.stack
        rp = self._rp
        reward_batch(st.X, st.DG, st.x_start, st.v0, st.t, rp, self._res)

    def evaluate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        self._rewards()
        st = self.stack
        X, dg = st.X, st.DG
        ps = np.empty((self.n, 2))
        K.true_peak_slip_batch(dg, st.tables, ps)
        info = {
            "mu_true": dg[:, D.D_MU:D.D_MU + 4].mean(axis=1), "slip_true": dg[:, D.D_S:D.D_S + 4].copy(),
            "Fx_true_N": dg[:, D.D_FX:D.D_FX + 4].copy(), "Fy_true_N": dg[:, D.D_FY:D.D_FY + 4].copy(),
            "peak_slip_true": ps, "ax_mps2": dg[:, D.D_AX].copy(), "ay_mps2": dg[:, D.D_AY].copy(),
            "position_m": X[:, D.X_X:D.X_Y + 1].copy(), "speed_mps": X[:, D.X_VX].copy(),
            "mu_hat": st.OUT[:, EC.O_MU_HAT].copy(), "mu_std": st.OUT[:, EC.O_MU_STD].copy(),
            "mu_lo90": st.OUT[:, EC.O_MU_LO90].copy(), "mu_hi90": st.OUT[:, EC.O_MU_HI90].copy(),
            "mu_mismatch": st.OUT[:, EC.O_MISMATCH] > 0.5, "mu_fit": st.OUT[:, EC.O_FIT].copy(),
            "distance_m": X[:, D.X_X].copy(), "stopped": self._stopped.copy(), "unstable": self._unstable.copy(),
            "locked_wheels": self._locked.copy(), "cost": self._cost.copy(),
            "ekf_diverged": st.HS[:, EC.H_DIVERGED] > 0, "t_s": st.t.copy(),
        }
        return self._r.copy(), self._term.copy(), self._trunc.copy(), info

    def evaluate_one(self, i: int) -> tuple[float, bool, bool, dict[str, Any]]:
        st = self.stack
        buf = np.empty(N_INFO)
        evaluate_one_kernel(i, st.X, st.DG, st.OUT, st.HS, st.x_start, st.v0, st.t, self._rp, st.tables, self._res,
                            buf)
        v = buf.tolist()
        info = {
            "mu_true": v[I_MU], "slip_true": buf[I_SLIP:I_SLIP + 4], "Fx_true_N": buf[I_FX:I_FX + 4],
            "Fy_true_N": buf[I_FY:I_FY + 4], "peak_slip_true": buf[I_PS:I_PS + 2], "ax_mps2": v[I_AX],
            "ay_mps2": v[I_AY], "position_m": buf[I_POS:I_POS + 2], "speed_mps": v[I_V], "mu_hat": v[I_MU_HAT],
            "mu_std": v[I_MU_STD], "mu_lo90": v[I_MU_LO], "mu_hi90": v[I_MU_HI], "mu_mismatch": v[I_MISMATCH] > 0.5,
            "mu_fit": v[I_FIT], "distance_m": v[I_POS], "stopped": v[I_STOP] > 0.5,
            "unstable": v[I_UNST] > 0.5, "locked_wheels": int(v[I_LOCK]), "cost": v[I_COST],
            "ekf_diverged": v[I_DIV] > 0.5, "t_s": v[I_T],
        }
        return v[I_R], v[I_TERM] > 0.5, v[I_TRUNC] > 0.5, info

    def episode_summary(self, first_info: Mapping[str, Any], infos: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        """Car 0's stop from the scalar env's infos (the reset's, then each step's): the trajectory
        (``t_s``, ``x_m``, ``y_m``, ``ax_mps2``, ``ay_mps2`` per step), ``stopped`` and ``stable`` at
        the end, ``stopping_distance_m`` (the straight-line distance from the start, the path's end
        point) and ``distance_x_m`` (along X)."""
        xs = [i["position_m"][0] for i in infos]
        ys = [i["position_m"][1] for i in infos]
        last = infos[-1] if infos else first_info
        return {"t_s": np.array([i["t_s"] for i in infos]), "x_m": np.array(xs), "y_m": np.array(ys),
                "ax_mps2": np.array([float(i["ax_mps2"]) for i in infos]),
                "ay_mps2": np.array([float(i["ay_mps2"]) for i in infos]),
                "stopped": bool(last["stopped"]), "stable": not bool(last["unstable"]),
                "stopping_distance_m": float(np.hypot(xs[-1], ys[-1])) if xs else 0.0,
                "distance_x_m": float(xs[-1]) if xs else 0.0}


def _arguments_table() -> str:
    rows = ["| key | default |", "|---|---|"]
    for f in fields(BrakingConfig):
        if f.name != "extra":
            rows.append(f"| ``{f.name}`` | ``{f.default!r}`` |")
    note = "Every key is validated; an unknown key or a value out of range is a ConfigError naming it."
    return "\n".join(rows) + "\n\n" + note


__doc__ = __doc__.format(estimated_table=estimated_layout(len(WIDE_HYPOTHESES)).table(),
                         sensors_table=sensors_layout(3000.0, 15.0).table(), arguments_table=_arguments_table())


class BrakingEnv(TaskEnv):
    __doc__ = __doc__
    task_cls = BrakingTask


class BrakingVectorEnv(TaskVectorEnv):
    __doc__ = "Native vector env of ``friction_env/Braking-v0``.\n\n" + (TaskVectorEnv.__doc__ or "")
    task_cls = BrakingTask
