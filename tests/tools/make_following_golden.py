"""Record the Following-v0 golden: every obs x action mode pair, a scalar env (with resets) and
the native vector env (4 cars, next-step autoreset), seeded random actions, per-episode random
road and speeds, episodes short enough to end.

    python tests/tools/make_following_golden.py tests/data/following_golden.npz
"""

from __future__ import annotations

import pathlib
import sys

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import golden_common as C  # noqa: E402

import friction_env  # noqa: E402,F401

OBS = ("estimated", "oracle", "assumed", "prior")
ACT = ("accel", "torque")
KW = dict(scenario="stop_and_go", road_mu_range=(0.2, 0.9), max_time_s=3.0)
KW_VECTOR = dict(scenario="stop_and_go", road_mu_range=(0.2, 0.9), max_time_s=1.5)
N_SINGLE = 200
N_VECTOR = 100
N_CARS = 4


def record() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for om in OBS:
        for am in ACT:
            key = f"{om}-{am}"
            env = gym.make("friction_env/Following-v0", obs_mode=om, action_mode=am, **KW).unwrapped
            C.roll(env, N_SINGLE, 5, 7, False, out, f"single/{key}")
            venv = gym.make_vec("friction_env/Following-v0", num_envs=N_CARS,
                                vectorization_mode="vector_entry_point", obs_mode=om, action_mode=am, **KW_VECTOR)
            C.roll(venv, N_VECTOR, 21, 8, True, out, f"vector/{key}")
    return out


if __name__ == "__main__":
    np.savez_compressed(sys.argv[1], **record())
