"""Agents bind to the env they drive: layout, limits and time step come from its public interface."""

import gymnasium as gym
import numpy as np
import pytest

import friction_env as fe
from agents.base import run_episode
from agents.braking import IdealABS, NoABS, PIDSlip, WheelDecelABS


def test_pid_reads_the_peak_slip_by_name_whatever_the_hypothesis_count():
    from friction_env.estimation.estimator import FIELD_HYPOTHESES

    env = gym.make("friction_env/Braking-v0", vehicle="taurus-1994-field", action_mode="slip_setpoint",
                   obs_mode="oracle", road=0.5, mu_hypotheses="field").unwrapped
    assert env.stack.J == len(FIELD_HYPOTHESES) == 14
    agent = PIDSlip()
    agent.bind(env)
    obs, info = env.reset(seed=0)
    a = agent.act(obs, info)
    ps = env.obs_layout.get(obs, "peak_slip")
    np.testing.assert_allclose((a[[0, 2]] + 1) / 2 * env.config.max_slip_setpoint, ps, rtol=1e-6)
    # and the slice it reads is the true peak slip (oracle mode), not some neighbouring feature
    np.testing.assert_allclose(ps, info["peak_slip_true"], rtol=1e-6)
    assert 0.03 < ps[0] < 0.2


def test_agents_refuse_the_wrong_action_mode_and_unbound_use():
    env = gym.make("friction_env/Braking-v0", action_mode="total_torque")
    with pytest.raises(fe.ConfigError, match="action_mode='slip_setpoint'"):
        PIDSlip().bind(env)
    with pytest.raises(fe.ConfigError, match="not bound"):
        NoABS().act(np.zeros(41), {})


def test_agents_take_limits_and_dt_from_the_env():
    env = gym.make("friction_env/Braking-v0", action_mode="wheel_torque", max_wheel_torque_Nm=2000.0,
                   control_dt_s=0.01, obs_mode="sensors")
    ag = WheelDecelABS(brake_torque_Nm=12000.0)
    r = run_episode(env, ag, seed=0)
    assert ag.control_dt_s == 0.01 and ag.max_wheel_torque_Nm == 2000.0 and ag.wheel_feature == "z_wheel_speed"
    assert r["stopped"] and r["stable"]
    env2 = gym.make("friction_env/Braking-v0", max_total_torque_Nm=6000.0)
    no = NoABS(brake_torque_Nm=6000.0)
    no.bind(env2)
    assert no.act(np.zeros(41), {})[0] == pytest.approx(1.0)


def test_run_episode_accelerations_agree_with_the_speed_trace():
    env = gym.make("friction_env/Braking-v0", action_mode="wheel_torque", obs_mode="oracle", road=0.85, v0_mps=20.0)
    r = run_episode(env, IdealABS(), seed=0)
    assert r["stopped"]
    # mean deceleration while braking is close to the friction limit of an ABS stop
    assert -9.0 < float(np.mean(r["ax_mps2"][10:-10])) < -5.0
    # a second route: the speed's finite difference (straight line, so ax ~ dvx/dt)
    v = np.array([i["speed_mps"] for i in r["infos"]])
    dv = np.diff(v) / np.diff(r["t_s"])
    a_mid = 0.5 * (r["ax_mps2"][1:] + r["ax_mps2"][:-1])
    assert np.abs(np.mean(dv[5:-5] - a_mid[5:-5])) < 0.1  # ABS cycling: trapezoids of a jagged trace


class _Constant:
    """An agent that holds one action (no bind: run_episode skips it)."""

    def __init__(self, action):
        self.action = action

    def reset(self):
        pass

    def act(self, obs, info):
        return self.action.copy()  # highway-env puts the action in the info: a fresh one per step


def test_run_episode_on_following_returns_the_collision_summary_not_braking_keys():
    env = gym.make("friction_env/Following-v0", obs_mode="oracle")  # ccrm: a moving lead, the ego coasting into it
    r = run_episode(env, _Constant(np.zeros(1, np.float32)), seed=1)
    assert not {"stopping_distance_m", "stopped", "distance_x_m"} & set(r)
    infos = r["infos"]
    gap = np.array([i["gap_m"] for i in infos])
    closing = -np.array([i["range_rate_mps"] for i in infos]) if "range_rate_mps" in infos[0] else None
    # a second route, from the step infos by the stated definitions
    assert r["collided"] and gap[-1] <= 0.0 and (gap[:-1] > 0.0).all() and r["terminated"]
    ego = np.array([i["ego_speed_mps"] for i in infos])
    lead = np.array([i["lead_speed_mps"] for i in infos])
    assert r["impact_speed_mps"] == pytest.approx(ego[-1] - lead[-1], rel=1e-9)
    assert 0.0 < r["impact_speed_mps"] < ego[-1] - 1.0  # the closing speed, not the ego's speed
    if closing is not None:
        assert r["impact_speed_mps"] == pytest.approx(closing[-1], rel=1e-9)
    ttc = np.array([i["ttc_s"] for i in infos])
    assert r["min_ttc_s"] == pytest.approx(ttc.min())
    dt = env.unwrapped.control_dt_s
    assert r["ttc_exposure_s"] == pytest.approx(dt * np.sum(ttc < 1.5))
    assert r["mean_speed_mps"] == pytest.approx(ego.mean())
    assert r["min_gap_m"] == pytest.approx(gap.min())
    assert r["steps"] == len(infos) and len(r["t_s"]) == len(infos)


def test_run_episode_on_highway_returns_the_highway_summary():
    env = gym.make("friction_env/Highway-v0", obs_mode="oracle", lead_brake_s=2.0,
                   config={"action": {"type": "LaneAccelAction"}, "duration": 8, "vehicles_count": 10})
    r = run_episode(env, _Constant(np.array([0.3, 0.0], np.float32)), seed=4)
    assert not {"stopping_distance_m", "stopped", "collided_steps"} & set(r)
    infos = r["infos"]
    assert r["crashed"] == bool(infos[-1]["crashed"])
    assert r["steps"] == len(infos)
    assert r["time_s"] == pytest.approx(len(infos) / env.unwrapped.config["policy_frequency"])
    assert r["mean_speed_mps"] == pytest.approx(np.mean([i["speed"] for i in infos]))
    assert r["distance_m"] > 0.5 * r["mean_speed_mps"] * r["time_s"]
    assert r["lane_changes"] == 0  # the lane command held at 0: the ego keeps its lane
