"""The agent interface and the episode loop every benchmark uses.

An agent is bound to the env it drives (:meth:`Agent.bind`): it takes the control period, the
actuator limits and the observation layout from the env's public interface
(``env.unwrapped.obs_layout``, ``control_dt_s``, ``config``), never from duplicated defaults
or literal indices. :func:`run_episode` binds, resets and rolls out.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from friction_env._validate import ConfigError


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


def run_episode(env: Any, agent: Any, seed: int = 0, max_steps: int = 100_000) -> dict[str, Any]:
    """Bind the agent, roll one episode; returns the trajectory and summary (distance, stability)."""
    if hasattr(agent, "bind"):
        agent.bind(env)
    obs, info = env.reset(seed=seed)
    agent.reset()
    xs, ys, ax, ay, ts = [], [], [], [], []
    extra: list[np.ndarray] = []
    infos: list[dict[str, Any]] = []
    term = trunc = False
    for _ in range(max_steps):
        a = agent.act(obs, info)
        obs, _r, term, trunc, info = env.step(a)
        xs.append(info["position_m"][0])
        ys.append(info["position_m"][1])
        ts.append(info["t_s"])
        ax.append(float(info["ax_mps2"]))
        ay.append(float(info["ay_mps2"]))
        extra.append(obs.copy())
        infos.append(info)
        if term or trunc:
            break
    return {"x_m": np.array(xs), "y_m": np.array(ys), "t_s": np.array(ts), "ax_mps2": np.array(ax),
            "ay_mps2": np.array(ay), "obs": np.array(extra), "infos": infos,
            "stopped": bool(info.get("stopped", False)),  # Braking-v0's flag (other envs: False)
            "stable": not bool(info["unstable"]), "terminated": bool(term), "truncated": bool(trunc),
            "stopping_distance_m": float(np.hypot(xs[-1], ys[-1])) if xs else 0.0,
            "distance_x_m": float(xs[-1]) if xs else 0.0}
