"""A string or a bool where a number is expected is refused, naming the key (``float("20")`` and
``float(True)`` would otherwise pass it silently and store a str / bool in a frozen config)."""

import gymnasium as gym
import numpy as np
import pytest

import friction_env  # noqa: F401  (registers the ids)
from friction_env import ConfigError
from friction_env._validate import check_int, check_number, check_range

CASES = [
    ("friction_env/Braking-v0", "v0_mps", "20"),
    ("friction_env/Braking-v0", "v0_mps", True),
    ("friction_env/Braking-v0", "road", "0.3x"),
    ("friction_env/Braking-v0", "control_dt_s", b"0.025"),
    ("friction_env/Following-v0", "v0_mps", "20"),
    ("friction_env/Following-v0", "v0_mps", True),
    ("friction_env/Following-v0", "gap0_m", "40"),
    ("friction_env/Highway-v0", "assumed_mu", "0.85"),
    ("friction_env/Highway-v0", "lead_brake_mps2", False),
]


@pytest.mark.parametrize("env_id, key, value", CASES)
def test_a_string_or_bool_number_is_refused_naming_the_key(env_id, key, value):
    kw = {key: value}
    if env_id.endswith("Following-v0") and key == "gap0_m":
        kw["start_ttc_s"] = None
    with pytest.raises(ConfigError, match=key):
        gym.make(env_id, **kw)


def test_the_checks_accept_numpy_numbers_and_refuse_the_rest():
    assert check_number("x", np.float32(1.5)) == 1.5 and check_number("x", np.array(2.0)) == 2.0
    assert check_int("n", np.int64(3), 0, 5) == 3
    for bad in ("1", True, np.bool_(True), None, [1.0], np.array([1.0, 2.0]), np.array("1")):
        with pytest.raises(ConfigError, match="x must be a real number"):
            check_number("x", bad)
    for bad in (2.5, "3", True, 3.0):
        with pytest.raises(ConfigError, match=r"n must be an integer in \[0, 5\]"):
            check_int("n", bad, 0, 5)
    with pytest.raises(ConfigError, match=r"n = 7 is outside the allowed range \[0, 5\]"):
        check_int("n", 7, 0, 5)
    with pytest.raises(ConfigError, match=r"v must be a real number in \[0, 10\] m/s, got str '5'"):
        check_range("v", "5", 0.0, 10.0, unit="m/s")
