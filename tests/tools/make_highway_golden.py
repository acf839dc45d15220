"""Record the Highway-v0 golden: each obs mode x action type on fixed seeds (a per-lane friction
road, a braking lead so that episodes end), seeded random actions, through resets.

    python tests/tools/make_highway_golden.py tests/data/highway_golden.npz
"""

from __future__ import annotations

import pathlib
import sys

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import golden_common as C  # noqa: E402

import friction_env  # noqa: E402,F401

OBS = ("estimated", "oracle", "assumed")
ACT = ("DiscreteMetaAction", "ContinuousAction", "LaneAccelAction")
N_STEPS = 40


def record() -> dict[str, np.ndarray]:
    from friction_env.envs.highway import lane_road

    out: dict[str, np.ndarray] = {}
    for om in OBS:
        for at in ACT:
            cfg = {"action": {"type": at}, "duration": 6, "vehicles_count": 12}
            env = gym.make("friction_env/Highway-v0", config=cfg, obs_mode=om,
                           road=lane_road(["wet_asphalt", "snow", 0.85, "dry_asphalt"]), lead_brake_s=2.0).unwrapped
            C.roll(env, N_STEPS, 3, 11, False, out, f"single/{om}-{at}")
    return out


if __name__ == "__main__":
    np.savez_compressed(sys.argv[1], **record())
