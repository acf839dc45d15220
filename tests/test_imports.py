"""Importing the package (what every env worker and the offline CLI do) does not import pandas:
the frames are built where a function returns one (``simulate``, ``sensor_log``, ``run_log``)."""

import subprocess
import sys


def test_import_friction_env_does_not_import_pandas():
    code = ("import sys, gymnasium as gym, friction_env, friction_env.estimate; "
            "env = gym.make('friction_env/Braking-v0'); env.reset(seed=0); "
            "assert 'pandas' not in sys.modules, [m for m in sys.modules if m.startswith('pandas')][:3]; "
            "df = friction_env.simulate(duration_s=0.05); assert 'pandas' in sys.modules and len(df) > 0")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
