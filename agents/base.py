"""The agent interface and the episode loop every benchmark uses.

An agent is bound to the env it drives (:meth:`Agent.bind`): it takes the control period, the
actuator limits and the observation layout from the env's public interface
(``env.unwrapped.obs_layout``, ``control_dt_s``, ``config``), never from duplicated defaults
or literal indices. :func:`run_episode` binds, resets, rolls out and returns the env's own episode
summary (its task's ``episode_summary``).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from friction_env._validate import ConfigError, check_int


@runtime_checkable
class AgentProtocol(Protocol):
    system: str

    def bind(self, env: Any) -> None: ...

    def reset(self) -> None: ...

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray: ...


class Agent:
    """Base class: ``bind(env)`` once, ``reset()`` per episode, ``act(obs, info) -> action``."""

    system = "agent"
    #: the env's action_mode this agent needs (None: any)
    action_mode: str | None = None

    def bind(self, env: Any) -> None:
        u = env.unwrapped
        cfg = getattr(u, "config", None)
        need = self.action_mode
        if need is not None and cfg is not None and getattr(cfg, "action_mode", need) != need:
            raise ConfigError(f"{type(self).__name__} needs action_mode={need!r}; the env has "
                              f"action_mode={cfg.action_mode!r}")
        self.env_config: Any = cfg
        self.layout = u.obs_layout
        self.control_dt_s = float(u.control_dt_s)

    def _bound(self) -> None:
        if not hasattr(self, "layout"):
            raise ConfigError(f"{type(self).__name__} is not bound to an env: call agent.bind(env) "
                              "(run_episode does) before act()")

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError


def to_action(value: np.ndarray, max_value: float) -> np.ndarray:
    """Physical values in [0, max_value] -> env actions in [-1, 1] (the envs' linear map)."""
    return np.clip(2.0 * np.asarray(value, float) / max_value - 1.0, -1.0, 1.0).astype(np.float32)


def episode_summary_fn(env: Any) -> Any:
    """The env's episode summary, ``fn(first_info, infos) -> dict`` (its task's
    :meth:`~friction_env.envs.task.Task.episode_summary`, or the env's own as Highway-v0's), or None."""
    u = getattr(env, "unwrapped", env)
    fn = getattr(u, "episode_summary", None)
    if fn is None:
        fn = getattr(getattr(u, "task", None), "episode_summary", None)
    return fn


def run_episode(env: Any, agent: Any, seed: int = 0, max_steps: int = 100_000) -> dict[str, Any]:
    """Bind the agent, roll one episode; returns the rollout and the env's own episode summary.

    Every env: ``obs`` (per step), ``rewards``, ``infos`` (per step), ``terminated``, ``truncated``,
    ``steps``. Then the summary the env's task defines (``episode_summary``), e.g. Braking-v0:
    ``stopping_distance_m``, ``distance_x_m``, ``stopped``, ``stable`` and the trajectory ``t_s``,
    ``x_m``, ``y_m``, ``ax_mps2``, ``ay_mps2``; Following-v0: ``collided``, ``impact_speed_mps``,
    ``min_ttc_s``, ``ttc_exposure_s``, ``max_drac_mps2``, ``mean_speed_mps``, ... (the safety
    benchmark's per-episode metrics); Highway-v0: ``crashed``, ``distance_m``, ``min_ttc_s``, ...
    (the highway benchmark's). An env without one gives the rollout alone."""
    check_int("max_steps", max_steps, 0)
    if hasattr(agent, "bind"):
        agent.bind(env)
    obs, info = env.reset(seed=seed)
    first_info = info
    agent.reset()
    extra: list[np.ndarray] = []
    rewards: list[float] = []
    infos: list[dict[str, Any]] = []
    term = trunc = False
    for _ in range(max_steps):
        a = agent.act(obs, info)
        obs, r, term, trunc, info = env.step(a)
        extra.append(obs.copy())
        rewards.append(float(r))
        infos.append(info)
        if term or trunc:
            break
    out: dict[str, Any] = {"obs": np.array(extra), "rewards": np.array(rewards), "infos": infos,
                           "terminated": bool(term), "truncated": bool(trunc), "steps": len(infos)}
    fn = episode_summary_fn(env)
    if fn is not None:
        out.update(fn(first_info, infos))
    return out
