"""friction_env/Highway-v0 (first slice of tracker issue 11): highway-env's traffic around the
stack's ego; the API checkers, determinism, the ego's pose from the truth, friction-limited traffic."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("highway_env")

import highway_env  # noqa: E402,F401

import friction_env  # noqa: E402,F401
from friction_env import dynamics as D  # noqa: E402
from friction_env._validate import ConfigError  # noqa: E402
from friction_env.envs.highway import FrictionIDMVehicle, FrictionMap  # noqa: E402
from friction_env.road import DistancePatchRoad  # noqa: E402

ID = "friction_env/Highway-v0"


@pytest.mark.parametrize("action", ["DiscreteMetaAction", "ContinuousAction"])
def test_checkers_pass(action):
    from checkers import assert_checkers_clean

    assert_checkers_clean(gym.make(ID, config={"action": {"type": action}}, road="wet_asphalt"))


def _roll(seed, n=15, **kw):
    env = gym.make(ID, **kw)
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, r, te, tr, info = env.step(env.action_space.sample())
        out.append(np.append(obs, [r, info["mu_hat"]]))
        if te or tr:
            break
    return np.concatenate(out)


def test_same_seed_same_episode_other_seed_differs():
    a, b, c = _roll(3, road="snow"), _roll(3, road="snow"), _roll(4, road="snow")
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)
    # a seeded reset of the same env replays the episode too
    env = gym.make(ID, road="snow")
    o1, _ = env.reset(seed=7)
    r1 = env.step(1)[0]
    o2, _ = env.reset(seed=7)
    r2 = env.step(1)[0]
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)


def test_the_traffic_is_highway_envs_own_draw_for_the_seed():
    """The ego's noise does not consume highway-env's generator: the same traffic as highway-fast-v0."""
    ours = gym.make(ID, road="dry_asphalt")
    ours.reset(seed=11)
    ref = gym.make("highway-fast-v0")
    ref.reset(seed=11)
    pos = [v.position for v in ours.unwrapped.road.vehicles]
    ref_pos = [v.position for v in ref.unwrapped.road.vehicles]
    np.testing.assert_array_equal(np.array(pos), np.array(ref_pos))


def test_the_ego_pose_is_the_truth_and_the_estimator_runs():
    env = gym.make(ID, road="wet_asphalt", config={"action": {"type": "ContinuousAction"}})
    env.reset(seed=0)
    for _ in range(3):
        _, _, te, _, info = env.step(np.array([0.0, 0.0], np.float32))
        assert not te
    u = env.unwrapped
    x = u.stack.X[0]
    assert u.vehicle.position[0] == x[D.X_X] and u.vehicle.position[1] == -x[D.X_Y]
    assert u.vehicle.heading == -x[D.X_PSI] and abs(u.vehicle.speed - x[D.X_VX]) < 0.05
    assert u.stack.t[0] == pytest.approx(3.0)  # 3 policy steps of 1 s: 120 control periods of 25 ms
    # the true mu is the surface curve's peak at the wheels' speed (the same map the traffic uses)
    assert abs(info["mu_true"] - FrictionMap("wet_asphalt").peak_mu(x[D.X_X], x[D.X_VX])) < 0.01
    assert np.isfinite(info["mu_hat"]) and info["mu_std"] >= 0.0
    assert set(info) >= {"speed", "crashed", "action", "rewards", "mu_true", "mu_hat", "mu_std", "mu_obs", "cost"}


def test_traffic_brakes_no_harder_than_the_friction_under_it():
    """An ice stretch ahead: every traffic vehicle's commanded acceleration stays within
    +- efficiency x peak mu x g of where it is, at every simulation frame."""
    road = DistancePatchRoad((150.0,), ("dry_asphalt", "ice"))
    env = gym.make(ID, road=road, config={"vehicles_count": 15})
    env.reset(seed=1)
    fm = FrictionMap(road)
    u = env.unwrapped
    worst = 0.0
    n_ice = 0
    orig = FrictionIDMVehicle.act

    def spy(self, action=None):
        orig(self, action)
        lim = u.friction.traffic_efficiency * fm.peak_mu(float(self.position[0]), float(self.speed)) * 9.80665
        nonlocal worst, n_ice
        worst = max(worst, abs(self.action["acceleration"]) - lim)
        n_ice += self.position[0] >= 150.0

    FrictionIDMVehicle.act = spy
    try:
        for _ in range(10):
            _, _, te, tr, _ = env.step(1)
            if te or tr:
                break
    finally:
        FrictionIDMVehicle.act = orig
    assert n_ice > 0 and worst <= 1e-9


def test_bad_input_names_the_key():
    with pytest.raises(ConfigError, match="obs_mode"):
        gym.make(ID, obs_mode="psychic")
    with pytest.raises(ConfigError, match="simulation_frequency"):
        gym.make(ID, config={"simulation_frequency": 15}).reset(seed=0)
    with pytest.raises(ConfigError, match="road"):
        gym.make(ID, road=friction_env.FIG2_ROAD)


def test_rgb_frames_are_not_blank_headless():
    env = gym.make(ID, road="snow", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(1)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 5.0  # the road, the lanes and the vehicles drawn (a black frame has 0)
    env.close()


def test_two_envs_in_one_process_keep_their_own_road():
    dry = gym.make(ID, road="dry_asphalt")
    ice = gym.make(ID, road="ice")
    dry.reset(seed=0)
    ice.reset(seed=0)
    dry.step(1)
    peaks = {round(v.friction.peak_mu(0.0, 20.0), 3) for v in dry.unwrapped.road.vehicles
             if isinstance(v, FrictionIDMVehicle)}
    assert len(peaks) == 1 and peaks.pop() > 1.0  # dry asphalt's peak, not the ice of the other env


def test_friction_stretches_are_tinted_in_the_frame():
    """The same scene (same seed) on dry asphalt and with ice everywhere: the ice frame is bluer on the
    road, the dry one untinted; the mu gauge is drawn top left."""
    frames = {}
    for name, road in (("dry", "dry_asphalt"), ("ice", "ice")):
        env = gym.make(ID, road=road, render_mode="rgb_array")
        env.reset(seed=0)
        frames[name] = env.render().astype(float)
        env.close()
    h = frames["dry"].shape[0]
    band = slice(h // 4, 3 * h // 4)  # the lanes

    def blue_excess(f):
        return float((f[band, :, 2] - f[band, :, 0]).mean())

    assert blue_excess(frames["ice"]) > blue_excess(frames["dry"]) + 20.0
    gauge = frames["dry"][4:16, 6:126]
    assert (gauge[0] == 40.0).all(axis=1).mean() > 0.9 and (gauge == 255.0).all(axis=2).any()  # frame, white bar


def test_decision_parameters_two_routes_and_a_wide_band_when_the_posterior_is_flat():
    """Oracle mode on a plain mu: the env's brake ratio is eq. (8) of the decision module at the same
    speeds, gap and mu; estimated mode with no excitation yet: the band is wide."""
    from friction_env.estimation import decision as dec

    env = gym.make(ID, road=0.5, obs_mode="oracle")
    env.reset(seed=2)
    obs, _, _, _, info = env.step(1)
    lay = env.unwrapped.obs_layout

    def f(name):
        return float(lay.physical(obs, name)[0])

    v, gap, closing, mu = f("ego_speed"), f("gap"), -f("range_rate"), f("mu_hat")
    assert 0.0 < gap < 200.0 and closing > 1.0  # a vehicle ahead, closing, in this seed
    ref = dec.brake_ratio(v, v - closing, gap, mu)
    assert ref.value > 0.2
    assert info["brake_ratio"] == pytest.approx(ref.value, rel=0.02, abs=1e-6)
    assert info["brake_ratio_band"][0] == pytest.approx(info["brake_ratio_band"][1])
    assert info["stopping_distance_m"] > v * v / (2 * 9.81)  # at mu 0.5 longer than a 1 g stop
    env = gym.make(ID, road=0.5, obs_mode="estimated")
    env.reset(seed=2)
    _, _, _, _, info = env.step(1)
    lo, hi = info["brake_ratio_band"]
    assert hi > 3.0 * max(lo, 1e-6)
    s_lo, s_hi = info["stopping_distance_band_m"]
    assert s_lo < info["stopping_distance_m"] < s_hi and s_hi > 1.5 * s_lo
