"""rl-zoo3 trains friction_env's ids with the shipped hyperparameter files (agents/rl_zoo/*.yml,
tracker issue 10 item 4): the fast tier builds the experiment (hyperparameters, envs, model) from
each file; the slow tier trains a few thousand steps through rl-zoo3's own CLI."""

import argparse
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import rl_zoo3  # noqa: F401  (declared by the dev extra: a missing rl_zoo3 fails here, it does not skip)
import yaml

import friction_env  # noqa: F401  (registers the ids)

ZOO = pathlib.Path(__file__).resolve().parents[1] / "agents" / "rl_zoo"
IDS = ("friction_env/Braking-v0", "friction_env/Following-v0")
CASES = [(algo, env_id) for algo in ("ppo", "sac") for env_id in IDS]


@pytest.mark.parametrize("algo, env_id", CASES)
def test_the_shipped_file_builds_the_rl_zoo_experiment(algo, env_id, tmp_path):
    from rl_zoo3.exp_manager import ExperimentManager

    conf = ZOO / f"{algo}.yml"
    hp = yaml.safe_load(conf.read_text())
    assert env_id in hp
    exp = ExperimentManager(argparse.Namespace(), algo, env_id, str(tmp_path), n_timesteps=64, eval_freq=-1,
                            config=str(conf), verbose=0, device="cpu")
    model, saved = exp.setup_experiment()
    env = model.get_env()
    assert env.num_envs == hp[env_id].get("n_envs", 1)
    # the env keys reached the env (the rl-zoo3 env wraps ours)
    inner = env.venv.envs[0].unwrapped if hasattr(env, "venv") else env.envs[0].unwrapped
    def norm(x):
        return tuple(x) if isinstance(x, (list, tuple)) else x

    for k, v in hp[env_id]["env_kwargs"].items():
        assert norm(getattr(inner.config, k)) == norm(v), k
    obs = env.reset()
    assert np.all(np.isfinite(obs))


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_rl_zoo_trains_both_ids_with_the_shipped_ppo_file(env_id, tmp_path):
    rc = subprocess.run([sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id, "--gym-packages",
                         "friction_env", "--conf-file", str(ZOO / "ppo.yml"), "-n", "4096", "--log-folder",
                         str(tmp_path), "--eval-freq", "-1"], capture_output=True, text=True, timeout=600)
    assert rc.returncode == 0, rc.stderr[-2000:]
    assert list(tmp_path.glob("ppo/*/*.zip")), rc.stdout[-2000:]
