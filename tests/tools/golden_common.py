"""Shared recording loop of the env goldens: seeded random actions through the public Gymnasium
interface (scalar env with resets, or a vector env with its own autoreset), every numeric info
value recorded under its key (sorted; non-numeric values are left out), so that a recording
replays against any implementation of the same env."""

from __future__ import annotations

from typing import Any

import numpy as np


def numeric_info(info: dict[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for k in sorted(info):
        if k.startswith("_") or k == "final_info" or k == "final_obs":
            continue
        try:
            v = np.asarray(info[k], dtype=float)
        except (TypeError, ValueError):
            continue
        out[k] = v
    return out


def sample(space: Any, rng: np.random.Generator) -> Any:
    """A seeded action of ``space`` that does not depend on the space's own RNG."""
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return int(rng.integers(space.n))
    if isinstance(space, spaces.MultiDiscrete):
        return rng.integers(space.nvec).astype(space.dtype)
    return rng.uniform(-1, 1, space.shape).astype(np.float32)


def roll(env: Any, steps: int, seed: int, action_seed: int, vector: bool, out: dict[str, np.ndarray],
         prefix: str) -> None:
    """Record ``steps`` steps of ``env`` into ``out[prefix + ...]``: obs, rew, flags, info/<key>."""
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    O, R, F = [np.asarray(obs)], [], []
    infos = [numeric_info(info)]
    for _ in range(steps):
        a = sample(env.action_space, rng)
        obs, r, te, tr, info = env.step(a)
        if not vector and (te or tr):
            obs, info = env.reset(seed=int(rng.integers(1000)))
        O.append(np.asarray(obs))
        R.append(r)
        F.append(np.stack([te, tr], axis=-1) if vector else (te, tr))
        infos.append(numeric_info(info))
    out[f"{prefix}/obs"] = np.array(O)
    out[f"{prefix}/rew"] = np.array(R, dtype=float)
    out[f"{prefix}/flags"] = np.array(F)
    keys = sorted(set.intersection(*(set(i) for i in infos)))
    for k in keys:
        try:
            out[f"{prefix}/info/{k}"] = np.array([i[k] for i in infos])
        except ValueError:  # a ragged value (e.g. a list whose length varies): not recorded
            continue
