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

The reward is the sum of these terms, in this order; each is weighted by the config field of
its name (``reward_lock`` ...) and returned in the info under that name:

{rewards_table}

## Episode end

Terminated on a stop (vx <= ``stop_speed_mps``) or loss of stability; truncated at ``max_time_s``.

## Info

The same keys in the scalar env (Python scalars, arrays for the wider keys) and the vector env
(arrays with a leading car axis):

{info_table}

## Arguments

{arguments_table}
"""

from __future__ import annotations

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
from . import braking_core as BC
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
        for t in BC.REWARD_TERMS:
            check_range(t.key, getattr(self, t.key), 0.0, 1e6)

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
        self._k = config.control_dt_s / 0.025
        self._tau = st.vehicle.brake_time_constant_s
        c = config
        self._rp = (float(c.lock_slip), float(c.max_sideslip_rad), float(c.max_yaw_rate_radps), float(c.stop_speed_mps),
                    float(c.max_time_s), float(self._k))
        self._w = np.array([float(getattr(c, t.key)) for t in BC.REWARD_TERMS])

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

    def _evaluate_rows(self) -> np.ndarray:
        st = self.stack
        rows = np.empty((self.n, BC.N_ROW))  # a fresh array: the scalar info holds views of it
        BC.evaluate_rows(st.X, st.DG, st.OUT, st.HS, st.x_start, st.v0, st.t, st.tables, self._rp, self._w, rows)
        return rows

    def evaluate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        rows = self._evaluate_rows()
        return (rows[:, BC.C_REWARD].copy(), rows[:, BC.C_TERMINATED] > 0.5, rows[:, BC.C_TRUNCATED] > 0.5,
                BC.info_dict(rows))

    def evaluate_one(self, i: int) -> tuple[float, bool, bool, dict[str, Any]]:
        rows = self._evaluate_rows()
        v = rows[i].tolist()
        return v[BC.C_REWARD], v[BC.C_TERMINATED] > 0.5, v[BC.C_TRUNCATED] > 0.5, BC.info_dict(rows, i, v)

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
                         sensors_table=sensors_layout(3000.0, 15.0).table(), arguments_table=_arguments_table(),
                         rewards_table=BC.rewards_table(), info_table=BC.info_table())


class BrakingEnv(TaskEnv):
    __doc__ = __doc__
    task_cls = BrakingTask


class BrakingVectorEnv(TaskVectorEnv):
    __doc__ = "Native vector env of ``friction_env/Braking-v0``.\n\n" + (TaskVectorEnv.__doc__ or "")
    task_cls = BrakingTask
