"""Adapter from the native vector env to stable-baselines3's ``VecEnv`` (lazy SB3 import).

SB3 resets finished sub-envs in the same step and expects ``infos[i]["terminal_observation"]``
and ``infos[i]["TimeLimit.truncated"]``; the adapter runs the vector env with
``autoreset_mode="same_step"`` and translates.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def make_sb3_vec_env(num_envs: int = 8, seed: int | None = 0, **kwargs: Any):
    """A stable-baselines3 VecEnv over ``num_envs`` braking cars stepped together."""
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    from .braking import BrakingVectorEnv

    class BrakingSB3VecEnv(VecEnv):
        def __init__(self) -> None:
            self.venv = BrakingVectorEnv(num_envs=num_envs, autoreset_mode="same_step", **kwargs)
            super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
            self._seed = seed
            self._actions: np.ndarray | None = None

        def reset(self):
            obs, _ = self.venv.reset(seed=self._seed)
            self._seed = None
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)

        def step_wait(self):
            obs, rew, term, trunc, info = self.venv.step(self._actions)
            dones = term | trunc
            infos: list[dict[str, Any]] = []
            for i in range(self.num_envs):
                d = {k: v[i] for k, v in info.items() if not k.startswith("_") and k not in
                     ("final_obs", "final_info")}
                if dones[i]:
                    d["terminal_observation"] = info["final_obs"][i]
                    d.update({k: v[i] for k, v in info["final_info"].items() if not k.startswith("_")})
                    d["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                infos.append(d)
            return obs, rew.astype(np.float32), dones, infos

        def close(self) -> None:
            pass

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.venv, attr_name)] * len(self._idx(indices))

        def set_attr(self, attr_name, value, indices=None) -> None:
            setattr(self.venv, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kw):
            return [getattr(self.venv, method_name)(*args, **kw)] * len(self._idx(indices))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._idx(indices))

        def seed(self, seed=None):
            self._seed = seed
            return [seed] * self.num_envs

        def _idx(self, indices):
            if indices is None:
                return list(range(self.num_envs))
            return [indices] if isinstance(indices, int) else list(indices)

    return BrakingSB3VecEnv()
