"""Writes ``shipped_policy_actions.npz``: for each shipped policy, a batch of raw observations and
the actions SB3's own loader gave for them, the reference of tests/test_policy_format.py.

The models are the SB3 ``model.zip`` files of commit 2e0a059 (read from git and unpickled by
``stable_baselines3.PPO.load`` — our own files, trusted), run as the loader of that commit ran them:
observations normalised in float64 with the folder's ``normalize.npz``, cast to float32,
``model.predict(deterministic=True)``. The observations: 48 from episodes of each policy in its own
env (three seeds, every 5th step) and 16 drawn around the normalisation mean (2 standard
deviations, some clipped by the normalisation). Run from the repository root:

    python tests/agents/data/make_shipped_policy_actions.py
"""

from __future__ import annotations

import io
import pathlib
import subprocess

import numpy as np

COMMIT = "2e0a059"
NAMES = ("braking-ppo-estimated", "braking-ppo-oracle", "following-ppo-estimated", "following-ppo-oracle")
OUT = pathlib.Path(__file__).with_name("shipped_policy_actions.npz")


def _git_bytes(path: str) -> bytes:
    return subprocess.run(["git", "show", f"{COMMIT}:{path}"], check=True, capture_output=True).stdout


def _observations(name: str, model, norm) -> np.ndarray:
    import gymnasium as gym

    import friction_env  # noqa: F401
    from agents.train import training_defaults

    task = name.split("-", 1)[0]
    env_id = {"braking": "friction_env/Braking-v0", "following": "friction_env/Following-v0"}[task]
    kw = {**training_defaults(task), "obs_mode": name.rsplit("-", 1)[1]}
    env = gym.make(env_id, **kw)
    rows = []
    for seed in (1, 2, 3):
        obs, _ = env.reset(seed=seed)
        for k in range(400):
            if k % 5 == 0:
                rows.append(np.asarray(obs, np.float64))
            a = _act(model, norm, obs)
            obs, _r, te, tr, _i = env.step(a[0])
            if te or tr or len(rows) >= 16 * seed:
                break
    rows = rows[:48]
    rng = np.random.default_rng(0)
    sd = np.sqrt(norm["var"])
    extra = norm["mean"] + 2.0 * sd * rng.standard_normal((64 - len(rows), norm["mean"].size))
    return np.vstack([np.array(rows), extra])


def _act(model, norm, obs: np.ndarray) -> np.ndarray:
    o = np.atleast_2d(np.asarray(obs, dtype=np.float64))
    o = np.clip((o - norm["mean"]) / np.sqrt(norm["var"] + norm["epsilon"]), -norm["clip"], norm["clip"])
    a, _ = model.predict(o.astype(np.float32), deterministic=True)
    return np.asarray(a, dtype=np.float32)


def main() -> None:
    from stable_baselines3 import PPO

    out: dict[str, np.ndarray] = {}
    for name in NAMES:
        base = f"agents/policies/{name}"
        model = PPO.load(io.BytesIO(_git_bytes(f"{base}/model.zip")), device="cpu")
        norm = dict(np.load(io.BytesIO(_git_bytes(f"{base}/normalize.npz"))))
        obs = _observations(name, model, norm)
        out[f"{name}/obs"] = obs
        out[f"{name}/actions"] = _act(model, norm, obs)  # the batch in one call
        out[f"{name}/actions_one_by_one"] = np.vstack([_act(model, norm, o) for o in obs])
        print(name, obs.shape, out[f"{name}/actions"].shape)
    np.savez_compressed(OUT, **out)
    print("wrote", OUT)


if __name__ == "__main__":
    main()
