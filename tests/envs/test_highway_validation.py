"""Highway-v0's bad input: actions (NaN, shape, range, a discrete action that is not an integer in
range) and highway-env's ``config`` keys and values are a ConfigError naming what is wrong, as on
the other envs; and a copied or pickled env mid-episode continues bit for bit."""

import copy
import pickle

import gymnasium as gym
import highway_env  # noqa: F401  (declared by the dev extra: a missing highway-env fails here, it does not skip)
import numpy as np
import pytest

import friction_env  # noqa: F401  (registers the ids)
from friction_env import ConfigError

ID = "friction_env/Highway-v0"
SHORT = {"duration": 8, "vehicles_count": 10}


def make(action_type: str = "LaneAccelAction", **cfg):
    return gym.make(ID, config={"action": {"type": action_type}, **SHORT, **cfg})


@pytest.mark.parametrize("action, match", [
    (np.array([np.nan, 0.0], np.float32), r"LaneAccelAction action \[acceleration, lane\] must be finite"),
    (np.array([0.2], np.float32), r"must have shape \(2,\)"),
    (np.array([1.5, 0.0], np.float32), r"must lie in \[-1, 1\]"),
    ("fast", r"must be numbers in \[-1, 1\]"),
])
def test_continuous_actions_are_checked_like_the_other_envs(action, match):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=match):
        env.step(action)


@pytest.mark.parametrize("action, match", [
    (2.5, r"DiscreteMetaAction action must be an integer in \[0, 4\]"),
    (True, r"must be an integer"),
    (np.array([1, 2]), r"must be an integer"),
    (5, r"DiscreteMetaAction action = 5 is outside \[0, 4\]"),
    (-1, r"is outside \[0, 4\] \(0 LANE_LEFT"),
])
def test_a_discrete_action_must_be_an_integer_in_range(action, match):
    env = make("DiscreteMetaAction")
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=match):
        env.step(action)
    env.step(np.int64(1))  # a numpy integer is an integer
    env.step(np.array(3))  # and a 0-d integer array


@pytest.mark.parametrize("cfg, match", [
    ({"lane_count": 3}, r"unknown key\(s\) \['lane_count'\] in config .*allowed: .*'lanes_count'"),
    ({"obs_mode": "oracle"}, r"\['obs_mode'\] are Highway-v0 keys: pass them to gym.make"),
    ({"lanes_count": 0}, r"config\['lanes_count'\] = 0 is outside the allowed range \[1, 20\]"),
    ({"lanes_count": 2.5}, r"config\['lanes_count'\] must be an integer"),
    ({"vehicles_count": "12"}, r"config\['vehicles_count'\] must be an integer.*str"),
    ({"simulation_frequency": 0.001}, r"config\['simulation_frequency'\] = 0.001 Hz: allowed \[1, 40\] Hz"),
    ({"simulation_frequency": 7}, r"whole number of control periods"),
    ({"simulation_frequency": 10, "policy_frequency": 3}, r"config\['policy_frequency'\] = 3: must divide"),
    ({"duration": -1}, r"config\['duration'\]"),
    ({"duration": 1e9}, r"config\['duration'\]"),
    ({"duration": "40"}, r"config\['duration'\] must be a real number"),
    ({"controlled_vehicles": 2}, r"config\['controlled_vehicles'\] = 2: Highway-v0 has one ego"),
    ({"initial_lane_id": 4}, r"config\['initial_lane_id'\] = 4 is outside the allowed range \[0, 2\]"),
    ({"reward_speed_range": [30, 20]}, r"config\['reward_speed_range'\].*first value must be below"),
    ({"normalize_reward": 1}, r"config\['normalize_reward'\] = 1 must be True or False"),
    ({"other_vehicles_type": "os.system"}, r"config\['other_vehicles_type'\] = 'os.system'"),
    ({"observation": {"type": "Kinematics", "vehicle_count": 5}},
     r"unknown key\(s\) \['vehicle_count'\] in config\['observation'\] \(Kinematics\)"),
    ({"action": {"type": "ContinuousAction", "clip": False}}, r"config\['action'\]\['clip'\] = False"),
    ({"action": {"type": "MultiAgentAction"}}, r"config\['action'\]\['type'\] = 'MultiAgentAction'"),
])
def test_highway_env_config_keys_and_values_name_the_key(cfg, match):
    with pytest.raises(ConfigError, match=match):
        gym.make(ID, config={**SHORT, **cfg})


def test_an_unknown_highway_v0_key_is_a_config_error_naming_it():
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['lanes_count'\] of Highway-v0 \(\['lanes_count'\]: "
                                          r"highway-env's, pass them in config"):
        gym.make(ID, lanes_count=3)
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['obs_mod'\] of Highway-v0"):
        gym.make(ID, obs_mod="oracle")


def test_a_config_changed_in_place_is_checked_at_reset_and_configure_keeps_the_old_one():
    env = make()
    u = env.unwrapped
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"config\['lanes_count'\]"):
        u.configure({"lanes_count": 0})
    assert u.config["lanes_count"] == 3  # refused as a whole: the config is as it was
    u.config["duration"] = float("nan")
    with pytest.raises(ConfigError, match=r"config\['duration'\] must be finite"):
        env.reset(seed=0)
    u.config["duration"] = 8.0
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"config\['lanes_count'\]"):
        env.reset(seed=0, options={"config": {"lanes_count": -1}})


def _roll(env, actions):
    out = []
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        out.append((obs.copy(), r, te, tr, info["mu_hat"], info["speed"], info["ttc_s"], info["ego_x_m"],
                    info["lane_index"]))
        if te or tr:
            break
    return out


@pytest.mark.parametrize("obs_mode", ["estimated", "oracle"])
@pytest.mark.parametrize("clone", ["pickle", "deepcopy"])
def test_a_copied_or_pickled_env_continues_bit_for_bit(obs_mode, clone):
    env = gym.make(ID, obs_mode=obs_mode, config={"action": {"type": "LaneAccelAction"}, "duration": 20,
                                                  "policy_frequency": 5, "vehicles_count": 15}).unwrapped
    rng = np.random.default_rng(3)
    env.reset(seed=5)

    def actions(n):  # mostly cruising, now and then a lane command
        lane = rng.choice([-1.0, 0.0, 0.0, 0.0, 1.0], n)
        return np.column_stack([rng.uniform(-0.2, 0.6, n), lane]).astype(np.float32)

    for a in actions(15):
        env.step(a)
    twin = pickle.loads(pickle.dumps(env)) if clone == "pickle" else copy.deepcopy(env)
    todo = actions(25)
    a, b = _roll(env, todo), _roll(twin, todo)
    assert len(a) == len(b) > 5
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[0], y[0])  # bitwise: the observation
        assert x[1:] == y[1:]
