"""Learned braking policies (stable-baselines3, imported lazily) behind the same agent
interface as the rule-based systems: ``reset()``, ``act(obs, info) -> action``.

    from agents.learned import train_braking, SB3Agent
    model = train_braking("PPO", total_timesteps=200_000, num_envs=16, road_mu_range=(0.2, 1.0))
    agent = SB3Agent(model)                      # evaluate with agents.braking.run_episode

Training uses the native vector env (one compiled call for all cars) through
:func:`friction_env.envs.sb3.make_sb3_vec_env`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from friction_env._validate import ConfigError

ALGORITHMS = ("PPO", "SAC", "TD3", "A2C")


def train_braking(algo: str = "PPO", total_timesteps: int = 100_000, num_envs: int = 8, seed: int = 0,
                  policy_kwargs: dict | None = None, algo_kwargs: dict | None = None, **env_kwargs: Any):
    """Train an SB3 model on ``friction_env/Braking-v0`` (env_kwargs: its config keys)."""
    if algo not in ALGORITHMS:
        raise ConfigError(f"algo = {algo!r}; allowed: {list(ALGORITHMS)}")
    if not isinstance(total_timesteps, int) or total_timesteps < 1:
        raise ConfigError(f"total_timesteps = {total_timesteps!r} must be a positive integer")
    import stable_baselines3 as sb3

    from friction_env.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=num_envs, seed=seed, **env_kwargs)
    cls = getattr(sb3, algo)
    kw: dict[str, Any] = {"seed": seed, "verbose": 0, "device": "cpu"}
    if policy_kwargs:
        kw["policy_kwargs"] = policy_kwargs
    kw.update(algo_kwargs or {})
    model = cls("MlpPolicy", venv, **kw)
    model.set_logger(quiet_logger())  # SB3's default logger would leave an empty /tmp/SB3-<date> folder per run
    model.learn(total_timesteps=total_timesteps)
    return model


def quiet_logger() -> Any:
    """An SB3 logger with no outputs and no folder (with verbose=0, SB3's default configures one in a
    new, empty ``$TMPDIR/SB3-<date>`` folder at every ``learn``)."""
    from stable_baselines3.common.logger import Logger

    return Logger(folder=None, output_formats=[])


class SB3Agent:
    """Wraps a trained SB3 model (deterministic actions by default)."""

    system = "learned"

    def __init__(self, model: Any, deterministic: bool = True):
        self.model = model
        self.deterministic = deterministic

    def bind(self, env: Any) -> None:
        """Refuse an env whose observation or action space differs from the model's."""
        u = env.unwrapped
        # a vector env (N cars) is checked on its per-car spaces
        obs_space = getattr(u, "single_observation_space", u.observation_space)
        act_space = getattr(u, "single_action_space", u.action_space)
        for what, mine, theirs in (("observation", self.model.observation_space, obs_space),
                                   ("action", self.model.action_space, act_space)):
            if getattr(mine, "shape", None) != getattr(theirs, "shape", None):
                raise ConfigError(f"the policy was trained on an {what} space of shape {mine.shape}; this env has "
                                  f"{theirs.shape} (another obs_mode, action_mode or hypothesis grid?)")
        self.layout = getattr(u, "obs_layout", None)

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        action, _ = self.model.predict(np.asarray(obs, dtype=np.float32), deterministic=self.deterministic)
        return np.asarray(action, dtype=np.float32)


# ------------------------------------------------------------------------- shipped policies
POLICY_DIR = __import__("pathlib").Path(__file__).resolve().parent / "policies"


def available() -> list[str]:
    """Names of the policies shipped in ``agents/policies`` (each a folder written by
    ``python -m agents.train``: model.zip, metadata.json, normalize.npz)."""
    if not POLICY_DIR.is_dir():
        return []
    return sorted(p.name for p in POLICY_DIR.iterdir()
                  if (p / "metadata.json").is_file() and (p / "model.zip").is_file())


def load(name_or_path: str) -> LearnedPolicy:
    """A shipped policy by name (:func:`available`) or a folder written by ``python -m agents.train``."""
    import pathlib

    p = pathlib.Path(name_or_path)
    if not (p / "metadata.json").is_file():
        p = POLICY_DIR / name_or_path
    if not (p / "metadata.json").is_file() or not (p / "model.zip").is_file():
        raise ConfigError(f"no policy {name_or_path!r} (a folder with metadata.json and model.zip); shipped: "
                          f"{available()}")
    return LearnedPolicy(p)


class LearnedPolicy(SB3Agent):
    """A trained policy behind the common agent interface, with the observation normalisation it
    was trained with and the env it was trained for (:meth:`make_env`). Refuses an env whose
    observation layout differs from the training one (hash of the named layout)."""

    def __init__(self, folder: Any, deterministic: bool = True):
        import json
        import pathlib

        import stable_baselines3 as sb3

        self.folder = pathlib.Path(folder)
        self.metadata = json.loads((self.folder / "metadata.json").read_text())
        missing = [k for k in ("algo", "env_id", "env_kwargs", "layout_hash") if k not in self.metadata]
        if missing:
            raise ConfigError(f"{self.folder / 'metadata.json'} lacks {missing} "
                              "(not written by python -m agents.train?)")
        model = getattr(sb3, self.metadata["algo"].upper()).load(self.folder / "model.zip", device="cpu")
        super().__init__(model, deterministic)
        self.system = f"learned-{self.folder.name}"
        norm = self.folder / "normalize.npz"
        # the metadata says whether the policy was trained on normalised observations (a stray file
        # of another run in the folder is not applied)
        self._norm = dict(np.load(norm)) if (norm.is_file() and self.metadata.get("normalize", True)) else None

    def env_kwargs(self) -> dict[str, Any]:
        """The env keys the policy was trained with (the training distribution), re-evaluated."""
        import ast

        from friction_env.road import RandomSurfaceRoad  # noqa: F401  (names used in the stored reprs)

        out: dict[str, Any] = {}
        for k, v in self.metadata["env_kwargs"].items():
            try:
                out[k] = ast.literal_eval(v)
            except (ValueError, SyntaxError):
                # a road object's repr (the only non-literal the training CLI's defaults store)
                try:
                    out[k] = eval(v, {"__builtins__": {}, "RandomSurfaceRoad": RandomSurfaceRoad})
                except Exception as e:
                    raise ConfigError(f"env key {k!r} of {self.folder.name!r} cannot be rebuilt from {v!r} ({e}); "
                                      "pass it to make_env(...) explicitly") from None
        return out

    def make_env(self, **overrides: Any) -> Any:
        """``gym.make`` of the env the policy was trained for, with ``overrides`` on its keys."""
        import gymnasium as gym

        import friction_env  # noqa: F401  (registers the ids)

        return gym.make(self.metadata["env_id"], **{**self.env_kwargs(), **overrides})

    def bind(self, env: Any) -> None:
        super().bind(env)
        cfg = getattr(env.unwrapped, "config", None)
        for k, v in self.metadata.get("action_config", {}).items():
            have = getattr(cfg, k, None)
            if have != v:
                raise ConfigError(f"policy {self.folder.name!r} was trained with {k} = {v!r}; this env has {have!r} "
                                  "(its actions would mean something else)")
        lay = getattr(env.unwrapped, "obs_layout", None)
        h = lay.hash() if lay is not None else None
        if h != self.metadata["layout_hash"]:
            raise ConfigError(f"policy {self.folder.name!r} was trained on observation layout "
                              f"{self.metadata['layout_hash']}; this env's is {h} (another obs_mode, hypothesis "
                              "grid or friction_env version?)")

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float64)
        if self._norm is not None:
            n = self._norm
            o = np.clip((o - n["mean"]) / np.sqrt(n["var"] + n["epsilon"]), -n["clip"], n["clip"])
        action, _ = self.model.predict(o.astype(np.float32), deterministic=self.deterministic)
        return np.asarray(action, dtype=np.float32)
