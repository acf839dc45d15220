"""Env throughput: Braking-v0 single env, the native vector env, highway-env's highway-fast-v0."""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def _single(steps: int) -> float:
    import gymnasium as gym

    import friction_env  # noqa: F401  (registers the env ids)

    env = gym.make("friction_env/Braking-v0", road_mu_range=(0.2, 1.0), v0_mps=(15.0, 35.0)).unwrapped
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps, 1)).astype(np.float32)
    env.reset(seed=0)
    for k in range(200):  # warm up / compile
        _, _, te, tr, _ = env.step(acts[k])
        if te or tr:
            env.reset()
    t0 = time.perf_counter()
    for k in range(steps):
        _, _, te, tr, _ = env.step(acts[k])
        if te or tr:
            env.reset()
    return steps / (time.perf_counter() - t0)


def _vector(n: int, steps: int) -> float:
    from friction_env.envs.braking import BrakingVectorEnv

    v = BrakingVectorEnv(num_envs=n, road_mu_range=(0.2, 1.0), v0_mps=(15.0, 35.0))
    rng = np.random.default_rng(0)
    v.reset(seed=0)
    for _ in range(20):
        v.step(rng.uniform(-1, 1, (n, 1)))
    k = max(steps // n, 20)
    acts = rng.uniform(-1, 1, (k, n, 1))
    t0 = time.perf_counter()
    for j in range(k):
        v.step(acts[j])
    return k * n / (time.perf_counter() - t0)


def _highway(steps: int) -> dict[str, Any]:
    try:
        import gymnasium as gym
        import highway_env  # noqa: F401
    except ImportError as e:  # pragma: no cover
        return {"error": str(e)}
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    env.action_space.seed(0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, te, tr, _ = env.step(env.action_space.sample())
        if te or tr:
            env.reset()
    return {"steps_per_s": steps / (time.perf_counter() - t0)}


def measure(single_steps: int = 20000, vector_steps: int = 40000, highway_steps: int = 300) -> dict[str, Any]:
    single = _single(single_steps)
    vec = {str(n): _vector(n, vector_steps) for n in (1, 64, 256)}
    hw = _highway(highway_steps)
    return {
        "braking_env_steps_per_s": single,
        "vector_env_steps_per_s": vec,
        "vector_256_over_single": vec["256"] / single,
        "highway_fast_steps_per_s": hw.get("steps_per_s"),
        "braking_over_highway_fast": (single / hw["steps_per_s"]) if hw.get("steps_per_s") else None,
        "floor_braking_env_steps_per_s": 10000.0,
        "goal_braking_env_steps_per_s": 20000.0,
        "floor_vector_256_over_single": 1.5,
    }
