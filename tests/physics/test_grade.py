"""Road grade and headwind in the truth: gravity along the road, the accelerometer measuring specific
force, a braked car held on a 10 % grade. (Rolling backwards is out of the model's scope: its
wheels cannot turn backwards, so a car that gravity would roll back is held as if braked.)"""

import gymnasium as gym
import numpy as np
import pytest

import friction_env as fe
from friction_env.physics import dynamics as D
from friction_env.physics import maneuver as M


def _held(grade, veh=fe.TAURUS_1990_SIM, tb=12000.0):
    x0 = M.initial_state(0.0, veh.R_w_m)
    x0[D.X_TB:D.X_TB + 4] = tb * veh.valve_shares  # brakes already applied
    return fe.simulate(vehicle=veh, v0_mps=0.0, brake_torque_Nm=tb, duration_s=10.0, stop_when_stopped=False,
                       grade=grade, x0=x0)


@pytest.mark.parametrize("grade", [0.10, -0.10])
def test_braked_car_on_a_10_percent_grade_moves_less_than_5_cm_in_10_s(grade):
    df = _held(grade)
    assert abs(df.x_m.iloc[-1]) < 0.05
    assert np.sign(df.x_m.iloc[-1]) == -np.sign(grade)  # it creeps downhill, by millimetres
    assert (df[[f"omega_{w}_radps" for w in D.WHEELS]].to_numpy() == 0.0).all()


@pytest.mark.parametrize("grade", [0.10, -0.04, 0.0])
def test_accelerometer_reads_g_sin_grade_at_rest(grade):
    df = _held(grade)
    g_sin = fe.physics.params.G_MPS2 * np.sin(np.arctan(grade))
    assert df.ax_mps2.iloc[-1] == pytest.approx(g_sin, abs=2e-3)
    # and the normal loads carry m g cos(theta), shifted downhill by the grade's load transfer
    fz = df[[f"Fz_{w}_N" for w in D.WHEELS]].iloc[-1].to_numpy()
    veh = fe.TAURUS_1990_SIM
    assert fz.sum() == pytest.approx(veh.mass_total_kg * fe.physics.params.G_MPS2 * np.cos(np.arctan(grade)), rel=1e-9)
    if grade > 0:
        assert fz[2:].sum() > fz[:2].sum() * veh.L_f_m / veh.L_r_m * 1.0  # rear axle gains load uphill


def test_grade_and_headwind_change_a_stop_as_physics_says():
    base = fe.simulate(v0_mps=20.0, brake_torque_Nm=3000.0, duration_s=8.0)
    up = fe.simulate(v0_mps=20.0, brake_torque_Nm=3000.0, duration_s=8.0, grade=0.04)
    down = fe.simulate(v0_mps=20.0, brake_torque_Nm=3000.0, duration_s=8.0, grade=-0.04)
    wind = fe.simulate(v0_mps=20.0, brake_torque_Nm=3000.0, duration_s=8.0, headwind_mps=15.0)
    d = {k: v.x_m.iloc[-1] for k, v in dict(base=base, up=up, down=down, wind=wind).items()}
    assert d["up"] < d["wind"] < d["base"] < d["down"]
    # a point-mass check of the uphill share: the extra deceleration is g sin(theta)
    a_base = -np.mean(np.diff(base.vx_mps.to_numpy()[200:1200])) / 1e-3
    a_up = -np.mean(np.diff(up.vx_mps.to_numpy()[200:1200])) / 1e-3
    assert a_up - a_base == pytest.approx(fe.physics.params.G_MPS2 * np.sin(np.arctan(0.04)), rel=0.03)


def test_grade_reaches_the_env_truth_but_not_the_estimator():
    env = gym.make("friction_env/Braking-v0", grade=0.04, road=0.8, v0_mps=20.0).unwrapped
    env.reset(seed=0)
    assert env.stack.grade[0] == 0.04
    env2 = gym.make("friction_env/Braking-v0", grade=(-0.04, 0.04), road=0.8).unwrapped
    gs = set()
    for s in range(5):
        env2.reset(seed=s)
        gs.add(round(float(env2.stack.grade[0]), 6))
    assert len(gs) == 5 and all(-0.04 <= g <= 0.04 for g in gs)
    assert env.stack.est.p_model[fe.physics.params.P_GRADE_SIN] == 0.0


@pytest.mark.parametrize("kw, key", [(dict(grade=0.5), "grade"), (dict(grade=(0.1, -0.1)), "grade"),
                                     (dict(headwind_mps=80.0), "headwind_mps")])
def test_bad_grade_or_wind_names_the_key(kw, key):
    with pytest.raises(fe.ConfigError, match=key):
        gym.make("friction_env/Braking-v0", **kw)
    with pytest.raises(fe.ConfigError, match=key):
        fe.simulate(duration_s=0.1, **{k: (v if not isinstance(v, tuple) else 0.5) for k, v in kw.items()})
