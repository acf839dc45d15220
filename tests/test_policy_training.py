"""Training honours ``--timesteps`` (issue 21, item 7): it stops at N, or the rounding to a rollout
multiple is stated before training starts and recorded; ``agents.learned.train_braking`` is a thin
wrapper of ``agents.train`` (its progress bar, its torch thread setting)."""

from __future__ import annotations

import json

import pytest

from agents import train as T
from friction_env._validate import ConfigError


def test_the_rounding_is_stated_before_training_and_the_plan_is_kept(capsys):
    # PPO with 2 cars and n_steps 64 updates every 128 steps: 300 -> 384, said before learn() runs
    run = T.fit("braking", "ppo", {"v0_mps": 15.0}, 300, num_envs=2, normalize=False,
                algo_kwargs={"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    err = capsys.readouterr().err
    assert "--timesteps 300" in err and "384" in err and "64 x 2 = 128" in err
    assert run.plan == {"requested": 300, "planned": 384, "per_rollout": 128, "note": err.strip()}
    assert run.model.num_timesteps == 0  # stated before any step
    run.learn(progress=False)
    assert run.model.num_timesteps == 384
    # a multiple trains exactly that and states nothing
    run = T.fit("braking", "ppo", {"v0_mps": 15.0}, 256, num_envs=2, normalize=False,
                algo_kwargs={"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    run.learn(progress=False)
    assert run.model.num_timesteps == 256 and capsys.readouterr().err == ""


def test_the_cli_records_what_was_asked_and_what_ran(tmp_path, capsys):
    out = tmp_path / "p"
    rc = T.main(["braking", "--timesteps", "300", "--num-envs", "2", "--eval-every", "1000000", "--out", str(out),
                 "--set", "action_mode=slip_setpoint", "--algo-kw", "n_steps=64", "--algo-kw", "batch_size=64",
                 "--algo-kw", "n_epochs=1", "--no-progress"])
    assert rc == 0
    err = capsys.readouterr().err
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["timesteps_requested"] == 300 and meta["timesteps"] == 384 and meta["timesteps_per_rollout"] == 128
    assert meta["timesteps_note"] in err and "384" in meta["timesteps_note"]
    assert meta["curve"][-1]["timesteps"] == 384


def test_the_progress_bar_counts_to_the_planned_steps(monkeypatch):
    # SB3's bar counts to the total given to learn(): the planned steps, so it reads 384/384 and
    # never 384/300 (the bar itself needs a terminal; what it is given is checked here)
    from stable_baselines3 import PPO

    seen = {}

    def fake_learn(self, total_timesteps, callback=None, progress_bar=False, **kw):
        seen.update(total=total_timesteps, bar=progress_bar)
        return self

    monkeypatch.setattr(PPO, "learn", fake_learn)
    from agents.learned import train_braking

    train_braking("PPO", total_timesteps=300, num_envs=2, algo_kwargs={"n_steps": 64, "batch_size": 64})
    assert seen == {"total": 384, "bar": True}
    train_braking("PPO", total_timesteps=300, num_envs=2, algo_kwargs={"n_steps": 64, "batch_size": 64},
                  progress=False)
    assert seen == {"total": 384, "bar": False}


def test_train_braking_is_the_cli_path_with_one_torch_thread(capsys, monkeypatch):
    import torch
    from stable_baselines3 import PPO

    monkeypatch.setattr(PPO, "learn", lambda self, **kw: self)
    from agents.learned import train_braking

    torch.set_num_threads(2)
    model = train_braking("PPO", total_timesteps=5000, num_envs=16, progress=False)
    assert torch.get_num_threads() == 1
    # the issue's example: SB3's default n_steps 2048 x 16 cars = 32 768 steps per update, said up front
    err = capsys.readouterr().err
    assert "timesteps 5000" in err and "32768" in err
    assert model.n_steps == 2048 and model.n_envs == 16
    train_braking("PPO", total_timesteps=64, num_envs=2, algo_kwargs={"n_steps": 32}, torch_threads=None,
                  progress=False)
    with pytest.raises(ConfigError, match="torch_threads"):
        train_braking("PPO", total_timesteps=64, torch_threads=0)
    with pytest.raises(ConfigError, match="timesteps"):
        train_braking("PPO", total_timesteps=0)


def test_an_off_policy_algorithm_rounds_to_its_train_freq():
    run = T.fit("braking", "sac", {"v0_mps": 15.0}, 101, num_envs=4, normalize=False,
                algo_kwargs={"learning_starts": 1000, "buffer_size": 2000})
    assert run.plan["per_rollout"] == 4 and run.plan["planned"] == 104
    run.learn(progress=False)
    assert run.model.num_timesteps == 104


def test_a_cli_error_is_one_line_on_stderr(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert T.main(["braking", "--timesteps", "64", "--out", str(f), "--no-progress"]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.count("\n") == 1 and "--out" in cap.err
