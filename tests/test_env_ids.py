"""Every id is made by name in a fresh interpreter that has not imported the package, by the
documented ``"friction_env:<id>"`` form (Gymnasium imports the module before the colon): what a
multi-process trainer's worker does. The native vector envs the same way through ``make_vec``."""

import subprocess
import sys

import pytest

from friction_env.envs import ENV_IDS, HIGHWAY_ID

PROBE = """
import sys
import gymnasium as gym
import numpy as np
assert "friction_env" not in sys.modules, "the package is already imported"
env = gym.make({name!r})
obs, info = env.reset(seed=0)
assert env.observation_space.contains(obs), "reset obs outside the space"
obs, r, te, tr, info = env.step(env.action_space.sample())
assert np.all(np.isfinite(obs)) and np.isfinite(r)
if {vector!r}:
    venv = gym.make_vec({name!r}, num_envs=2, vectorization_mode="vector_entry_point")
    assert type(venv).__name__.endswith("VectorEnv") and type(venv).__module__.startswith("friction_env."), venv
    o, _ = venv.reset(seed=0)
    o, r, te, tr, _ = venv.step(venv.action_space.sample())
    assert o.shape[0] == 2 and np.all(np.isfinite(r))
print("made", env.spec.id, type(env.unwrapped).__name__)
"""


@pytest.mark.parametrize("env_id", [*ENV_IDS, HIGHWAY_ID])
def test_the_colon_form_makes_the_id_in_a_fresh_interpreter(env_id, tmp_path):
    name = f"friction_env:{env_id}"
    code = PROBE.format(name=name, vector=env_id in ENV_IDS)
    # -I: no user site, no PYTHON* variables, not the tests' directory on sys.path; run from elsewhere
    rc = subprocess.run([sys.executable, "-I", "-c", code], capture_output=True, text=True, cwd=tmp_path,
                        timeout=900)
    assert rc.returncode == 0, rc.stderr[-3000:]
    assert f"made {env_id}" in rc.stdout, rc.stdout
