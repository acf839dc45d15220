"""``friction_env/Braking-v0``: an emergency-braking maneuver with the EKF in the loop.

An episode starts at ``v0_mps`` with free-rolling wheels and ends when the car has stopped
(``stop_speed_mps``), when it loses stability (|sideslip| > ``max_sideslip_rad`` or |yaw
rate| > ``max_yaw_rate_radps``: terminated) or at ``max_time_s`` (truncated). The truth runs
at 1 kHz (RK4); sensors, the EKF + mu identification and the agent run every ``control_dt_s``.

Observation (``obs_mode="estimated"`` from the EKF, ``"oracle"`` the same quantities from the
truth; one layout, float32, J = number of mu hypotheses, 13 by default):

| index | quantity | unit | scaling |
|---|---|---|---|
| 0 | vx | m/s | / 30 |
| 1 | vy | m/s | / 5 |
| 2, 3 | yaw rate r, roll rate p | rad/s | / 1 |
| 4 | roll angle phi | rad | / 0.2 |
| 5-8 | wheel speeds omega fl, fr, rl, rr | rad/s | x R_w / 30 (wheel surface speed / 30 m/s) |
| 9-12 | slip fl..rr (braking positive) | - | clipped to [-1, 1] |
| 13-16 | slip angle fl..rr | rad | / 0.3 |
| 17-20 | Fx fl..rr (braking positive) | N | / 5000 |
| 21, 22 | Fy front axle, rear axle | N | / 10000 |
| 23 | mu-hat (oracle: true mu) | - | 1 |
| 24 | mu posterior std (oracle: 0) | - | 1 |
| 25 .. 24+J | Pr[mu_j] (oracle: the two hypotheses around mu, linearly) | - | 1 |
| 25+J | minimum stopping distance from mu and the current speed | m | / 100 |
| 26+J, 27+J | peak-slip set-point front, rear (tyre model at mu) | - | 1 |

All entries are clipped to [-10, 10]. ``obs_mode="sensors"`` gives the raw measurements and
inputs: [r, 5 p, omega R_w / 30 (4), ax / 10, ay / 10, steer / 0.5, T_i / max_wheel_torque (4),
t / max_time_s] (14 values).

Action (Box [-1, 1], mapped linearly from [-1, 1] to [0, max]):

| action_mode | shape | physical |
|---|---|---|
| ``total_torque`` | (1,) | Tb in [0, max_total_torque_Nm] through the 70/30 valve |
| ``wheel_torque`` | (4,) | T_i in [0, max_wheel_torque_Nm] |
| ``slip_setpoint`` | (4,) | slip set-point in [0, max_slip_setpoint], held by an internal PID |

The internal PID acts on the EKF slip (the true slip in oracle mode).

Reward per step: ``-(distance travelled)/v0`` (so an episode sums to minus the stopping
distance over v0, in seconds), ``-reward_lock`` per locked wheel (slip > ``lock_slip``, per
25 ms), ``-reward_sideslip (beta / max_sideslip)^2`` (per 25 ms), ``-reward_unstable`` once on
loss of stability, ``+reward_stop`` on a stable stop.

info: ``mu_true`` (mean over the four contact points), ``slip_true``, ``Fx_true_N``,
``Fy_true_N`` (per wheel), ``position_m`` (X, Y), ``speed_mps``, ``mu_hat``, ``mu_std``,
``distance_m`` (X travelled), ``stopped``, ``unstable``, ``locked_wheels``, ``cost`` (1 when
unstable or any wheel locked, else 0: a safety cost for constrained RL), ``ekf_diverged`` (the
EKF health flag), ``t_s``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .._validate import ConfigError
from .engine import BrakingEngine, make_config


def _check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    a = np.asarray(action, dtype=np.float64)
    if a.shape != shape:
        raise ConfigError(f"action must have shape {shape}, got {a.shape}")
    if not all(abs(x) <= 1.0 + 1e-6 for x in a.ravel().tolist()):  # NaN fails the comparison too
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"action must be finite, got {a.tolist()}")
        raise ConfigError(f"action must lie in [-1, 1], got {a.tolist()}")
    return a


class BrakingEnv(gym.Env):
    __doc__ = __doc__
    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 40}

    def __init__(self, render_mode: str | None = None, **kwargs: Any):
        self.config = make_config(kwargs)
        if render_mode not in (None, "rgb_array", "human"):
            raise ConfigError(f"render_mode = {render_mode!r}; allowed: None, 'rgb_array', 'human'")
        self.render_mode = render_mode
        self.engine = BrakingEngine(self.config, 1)
        n_act = 1 if self.config.action_mode == "total_torque" else 4
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        n_obs = self.engine.obs_size()
        self.observation_space = spaces.Box(-10.0, 10.0, (n_obs,), np.float32)
        self._path: list[tuple[float, float]] = []
        self._fig = None
        self._last_info: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        s = seed if seed is not None else (int(self.np_random.integers(2**31)) if not hasattr(self, "_seeded")
                                           else None)
        self._seeded = True
        self.engine.reset(0, s)
        self.engine.active[0] = True
        self._path = [(0.0, 0.0)]
        _, _, _, _, info = self.engine.reward_and_done(0)
        self._last_info = info
        return self.engine.observe(0), info

    def step(self, action):
        a = _check_action(action, self.action_space.shape)
        e = self.engine
        e.apply_action(a[None, :])
        e.advance()
        r, term, trunc, _cost, info = e.reward_and_done(0)
        self._last_info = info
        if self.render_mode is not None:
            self._path.append((float(e.X[0, 13]), float(e.X[0, 14])))
        obs = e.observe(0)
        if self.render_mode == "human":
            self.render()
        return obs, r, term, trunc, info

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            return None
        from .render import draw

        frame, self._fig = draw(self.engine, 0, self._path, self._last_info, self._fig, self.render_mode)
        return frame

    def close(self):
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None

    def __getstate__(self):
        d = self.__dict__.copy()
        d["_fig"] = None
        return d


class BrakingVectorEnv(gym.vector.VectorEnv):
    """N braking cars stepped together (one compiled truth call, one compiled estimator
    call per step). Sub-env i reset with seed s uses seed s + i, so it matches a scalar env
    reset with that seed exactly.

    autoreset_mode: ``"next_step"`` (Gymnasium's default: the step after an episode ends
    resets that sub-env and returns its first observation with reward 0) or ``"same_step"``
    (reset immediately; the final observation is in ``info["final_obs"]``, the final info in
    ``info["final_info"]``, with ``info["_final_obs"]`` marking the sub-envs).
    """

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, autoreset_mode: str = "next_step", **kwargs: Any):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs = {num_envs!r} must be a positive integer")
        if autoreset_mode not in ("next_step", "same_step"):
            raise ConfigError(f"autoreset_mode = {autoreset_mode!r}; allowed: 'next_step', 'same_step'")
        kwargs.pop("render_mode", None)
        self.config = make_config(kwargs)
        self.num_envs = num_envs
        self.autoreset = autoreset_mode
        self.metadata = dict(self.metadata)
        self.metadata["autoreset_mode"] = (gym.vector.AutoresetMode.NEXT_STEP if autoreset_mode == "next_step"
                                           else gym.vector.AutoresetMode.SAME_STEP)
        self.engine = BrakingEngine(self.config, num_envs)
        n_act = 1 if self.config.action_mode == "total_torque" else 4
        self.single_action_space = spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        self.single_observation_space = spaces.Box(-10.0, 10.0, (self.engine.obs_size(),), np.float32)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self._needs_reset = np.zeros(num_envs, dtype=bool)
        self._rng = np.random.default_rng()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        e = self.engine
        for i in range(self.num_envs):
            e.reset(i, (seed + i) if seed is not None else int(self._rng.integers(2**31)))
        e.active[:] = True
        self._needs_reset[:] = False
        _, _, _, info = e.reward_all()
        return e.observe_all(), self._mask(info)

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ConfigError(f"actions must have shape {self.action_space.shape}, got {a.shape}")
        if not float(np.max(np.abs(a))) <= 1.0 + 1e-6:
            raise ConfigError("actions must be finite and lie in [-1, 1]")
        e = self.engine
        resetting = self._needs_reset.copy()
        for i in np.nonzero(resetting)[0]:
            e.reset(i, int(self._rng.integers(2**31)))
        e.active[:] = ~resetting
        e.apply_action(a)
        if e.active.any():
            e.advance()
        e.active[:] = True
        rew, term, trunc, info = e.reward_all()
        rew = np.where(resetting, 0.0, rew)
        term = np.where(resetting, False, term)
        trunc = np.where(resetting, False, trunc)
        obs = e.observe_all()
        done = term | trunc
        if self.autoreset == "same_step" and done.any():
            final_obs = np.where(done[:, None], obs, 0.0).astype(np.float32)
            final_info = {k: v.copy() for k, v in info.items()}
            for i in np.nonzero(done)[0]:
                e.reset(i, int(self._rng.integers(2**31)))
            _, _, _, info0 = e.reward_all()
            obs = e.observe_all()
            info = info0
            merged = self._mask(info)
            merged["final_obs"] = final_obs
            merged["_final_obs"] = done.copy()
            merged["final_info"] = self._mask(final_info)
            merged["_final_info"] = done.copy()
        else:
            merged = self._mask(info)
        self._needs_reset = done if self.autoreset == "next_step" else np.zeros(self.num_envs, dtype=bool)
        return obs, rew, term, trunc, merged

    def _mask(self, info: dict[str, np.ndarray]) -> dict[str, Any]:
        out: dict[str, Any] = dict(info)
        ones = np.ones(self.num_envs, dtype=bool)
        for k in info:
            out["_" + k] = ones
        return out
