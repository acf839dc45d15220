"""``python -m benchmarks soak``: random-action steps over random roads, speeds and every obs and
action mode; counts non-finite values in observations, rewards and info."""

from __future__ import annotations

import argparse
import itertools
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.harness._common import machine, write_json
from benchmarks.harness.config import check_int, check_path, from_args, option


@dataclass(frozen=True)
class Config:
    """``steps`` random-action steps (spread over the road x mode combinations), drawn from ``seed``;
    ``json`` the result file (None: not written)."""

    json: str | None = option(None, "--json")
    steps: int = option(1_000_000, "--steps")
    seed: int = option(0, "--seed")

    def __post_init__(self) -> None:
        check_path(self, "json")
        check_int(self, "steps", 1, todo="pass --steps N with N >= 1")
        check_int(self, "seed", 0, todo="pass --seed N with N >= 0")


def run_experiment(cfg: Config) -> dict[str, Any]:
    import friction_env as fe
    from friction_env.envs.braking import BrakingVectorEnv

    total = cfg.steps
    roads: list[dict[str, Any]] = [
        {"road_mu_range": (0.1, 1.2)},
        {"road": fe.FIG2_ROAD},
        {"road": fe.SplitMuRoad(0.2, 0.9)},
        {"road": fe.DistancePatchRoad((20.0, 40.0, 70.0), (0.9, 0.25, 0.6, 0.15))},
    ]
    modes = list(itertools.product(("estimated", "oracle", "sensors"), ("total_torque", "wheel_torque",
                                                                        "slip_setpoint")))
    combos = [(r, m) for r in roads for m in modes]
    per = total // len(combos) + 1
    n_envs = 32
    rng = np.random.default_rng(cfg.seed)
    bad_obs = bad_rew = bad_info = 0
    steps = episodes = diverged = 0
    t0 = time.perf_counter()
    for k, (road, (om, am)) in enumerate(combos):
        steer = float(rng.uniform(-0.2, 0.2))
        v = BrakingVectorEnv(num_envs=n_envs, obs_mode=om, action_mode=am, v0_mps=(3.0, 45.0), steer=steer,
                             max_time_s=20.0, **road)
        obs, _ = v.reset(seed=cfg.seed + 1000 * k)
        done_here = 0
        while done_here < per:
            a = rng.uniform(-1, 1, v.action_space.shape)
            obs, rew, te, tr, info = v.step(a)
            bad_obs += int(np.sum(~np.isfinite(obs)))
            bad_rew += int(np.sum(~np.isfinite(rew)))
            for val in info.values():
                arr = np.asarray(val)
                if arr.dtype.kind == "f":
                    bad_info += int(np.sum(~np.isfinite(arr)))
            episodes += int(np.sum(te | tr))
            diverged += int(np.sum(info["ekf_diverged"])) if om != "sensors" else 0
            done_here += n_envs
        steps += done_here
    wall = time.perf_counter() - t0
    res = {"machine": machine(), "steps": steps, "episodes_ended": episodes, "non_finite_obs": bad_obs,
           "non_finite_reward": bad_rew, "non_finite_info": bad_info, "ekf_diverged_steps": diverged,
           "wall_s": wall, "combos": len(combos)}
    print(f"soak: {steps} random-action steps ({episodes} episodes ended) over {len(combos)} road x mode combinations "
          f"in {wall:.0f} s: non-finite obs {bad_obs}, reward {bad_rew}, info {bad_info}; EKF-diverged flags "
          f"{diverged}")
    write_json(cfg.json, res)
    return res


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("soak", help="10^6 random-action steps: zero NaN/inf in obs, reward, info")
    p.add_argument("--json")
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """The command line's entry: :func:`run_experiment` with the config of ``args``."""
    return run_experiment(from_args(Config, args))
