"""Sensors (Table 4), vehicle files and bad-input errors."""

import json

import numpy as np
import pytest

import friction_env as fe
from friction_env.physics.sensors import MEASURED, SIMULATION, SensorConfig, SensorModel, WheelSpeedFault, sensor_log


@pytest.mark.parametrize("cfg", [SIMULATION, MEASURED])
def test_noise_variance_matches_table4(cfg):
    model = SensorModel(cfg, seed=3)
    z_true = np.array([0.1, 0.0, 70.0, 70.0, 70.0, 70.0, -3.0, 1.0])
    z = np.array([model.measure(z_true, np.zeros(5))[0] for _ in range(10_000)])
    var = z.var(axis=0)
    np.testing.assert_allclose(var, cfg.z_variances, rtol=0.10)
    assert np.all(np.abs(z.mean(axis=0) - z_true) < 4 * np.sqrt(cfg.z_variances / 10_000))


def test_sensor_log_same_seed_and_sample_time():
    truth = fe.simulate(brake_torque_Nm=2000.0, duration_s=1.0)
    a = sensor_log(truth, "simulation", seed=1)
    b = sensor_log(truth, "simulation", seed=1)
    c = sensor_log(truth, "simulation", seed=2)
    assert a.equals(b) and not a.equals(c)
    np.testing.assert_allclose(np.diff(a.t_s), 0.025)
    slow = sensor_log(truth, SIMULATION.replace(sample_dt_s=0.05), seed=1)
    assert len(slow) == 21


def test_bad_wheel_sensor_fault_bias_and_dropout():
    cfg = SensorConfig(faults=(WheelSpeedFault("rr", bias_radps=5.0, dropout_probability=0.3),))
    truth = fe.simulate(brake_torque_Nm=2000.0, duration_s=2.0)
    log = sensor_log(truth, cfg, seed=0)
    ok = log.valid_omega_rr.to_numpy()
    assert 0.5 < ok.mean() < 0.9 and log.valid_omega_fl.all()
    t_idx = np.searchsorted(truth.t_s, log.t_s)
    err = log.omega_rr_radps.to_numpy() - truth.omega_rr_radps.to_numpy()[t_idx]
    assert err[ok].mean() == pytest.approx(5.0, abs=0.1)
    assert cfg.bad_wheels == (3,)


def test_static_load_sensor():
    cfg = SensorConfig(static_load_sensor=True)
    log = sensor_log(fe.simulate(duration_s=0.2), cfg, seed=0)
    assert log.static_load_N.iloc[0] == pytest.approx(1702 * 9.80665, abs=500)


def test_vehicle_from_toml_and_json(tmp_path):
    p = tmp_path / "car.toml"
    p.write_text('base = "taurus-1994-field"\nname = "my-car"\nmass_sprung_kg = 1400.0\n')
    v = fe.load_vehicle(p)
    assert v.mass_sprung_kg == 1400.0 and v.L_f_m == 0.92 and v.name == "my-car"
    j = tmp_path / "car.json"
    import dataclasses
    j.write_text(json.dumps(dataclasses.asdict(fe.TAURUS_1990_SIM)))
    assert fe.load_vehicle(j) == fe.TAURUS_1990_SIM
    df = fe.simulate(vehicle=str(p), duration_s=0.1)
    assert len(df) == 101


@pytest.mark.parametrize("text, field", [
    ('base = "taurus-1990-sim"\nmass_sprung_kgs = 1.0\n', "mass_sprung_kgs"),
    ('base = "taurus-1990-sim"\nmass_sprung_kg = -5.0\n', "mass_sprung_kg"),
    ('base = "taurus-1990-sim"\nI_zz_kgm2 = 0.0\n', "I_zz_kgm2"),
    ('name = "x"\n', "missing"),
])
def test_bad_vehicle_files(tmp_path, text, field):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(fe.ConfigError, match=field):
        fe.load_vehicle(p)


@pytest.mark.parametrize("kwargs, field", [
    (dict(road=0.0), "mu"),
    (dict(road=1.6), "mu"),
    (dict(brake_torque_Nm=np.nan), "brake_torque_Nm"),
    (dict(brake_torque_Nm=np.inf), "brake_torque_Nm"),
    (dict(steer_rad=np.nan), "steer_rad"),
    (dict(brake_torque_Nm=-10.0), "brake_torque_Nm"),
    (dict(vehicle="taurus-2030"), "vehicle"),
    (dict(tire="bogus"), "tire"),
    (dict(steer_rad=np.array([[0.0, 0.0], [1.0, 0.1], [1.0, 0.1]])), "strictly increasing"),
    (dict(v0_mps=-1.0), "v0_mps"),
    (dict(duration_s=0.0), "duration_s"),
    (dict(vehicle=fe.TAURUS_1990_SIM), None),
])
def test_bad_simulate_inputs_name_the_field(kwargs, field):
    if field is None:
        fe.simulate(duration_s=0.05, **kwargs)
        return
    with pytest.raises(fe.ConfigError, match=field):
        fe.simulate(duration_s=kwargs.pop("duration_s", 0.05), **kwargs)


@pytest.mark.parametrize("changes, field", [
    (dict(mass_sprung_kg=0.0), "mass_sprung_kg"),
    (dict(I_xxs_kgm2=-1.0), "I_xxs_kgm2"),
    (dict(I_w_kgm2=0.0), "I_w_kgm2"),
    (dict(brake_front_fraction=1.2), "brake_front_fraction"),
    (dict(roll_stiffness_front_Nm_per_rad=100.0, roll_stiffness_rear_Nm_per_rad=100.0), "roll_stiffness"),
])
def test_bad_vehicle_params(changes, field):
    with pytest.raises(fe.ConfigError, match=field):
        fe.TAURUS_1990_SIM.replace(**changes)


def test_bad_sensor_config():
    with pytest.raises(fe.ConfigError, match="sample_dt_s"):
        SensorConfig(sample_dt_s=0.5)
    with pytest.raises(fe.ConfigError, match="wheel"):
        WheelSpeedFault("xx")
    from friction_env.physics.sensors import get_sensor_config
    with pytest.raises(fe.ConfigError, match=r"unknown key.*'accel_varianc'"):
        get_sensor_config({"accel_varianc": 0.1})


def test_bad_road_breakpoints():
    with pytest.raises(fe.ConfigError, match="breaks_s must be strictly increasing"):
        fe.PiecewiseTimeRoad((1.0, 0.5), (0.3, 0.5, 0.8))
    with pytest.raises(fe.ConfigError, match="road.mu"):
        fe.PiecewiseTimeRoad((0.5,), (0.3, 2.0))
    with pytest.raises(fe.ConfigError, match="road.mu_left"):
        fe.SplitMuRoad(0.0, 0.5)


def test_step_profile_and_road_helpers():
    p = fe.Profile((0.0, 1.0, 2.0), (0.0, 10.0, 20.0), interp="step")
    np.testing.assert_array_equal(p(np.array([-1.0, 0.5, 1.0, 1.99, 5.0])), [0.0, 0.0, 10.0, 10.0, 20.0])
    lin = fe.Profile((0.0, 1.0), (0.0, 10.0))
    np.testing.assert_allclose(lin(np.array([0.25, 2.0])), [2.5, 10.0])
    with pytest.raises(fe.ConfigError, match="interp"):
        fe.Profile((0.0,), (1.0,), interp="cubic")
    from friction_env.physics.road import mu_profile

    np.testing.assert_array_equal(mu_profile(fe.FIG2_ROAD, [0.0, 0.5, 1.6, 2.9], 0.0), [0.3, 0.85, 0.3, 0.5])
    np.testing.assert_array_equal(mu_profile(fe.SplitMuRoad(0.2, 0.8, y_split_m=1.0), 0.0, 0.0, [2.0, 0.0]),
                                  [0.2, 0.8])
    draws = [fe.RandomConstantRoad(1.45, 0.2).draw(np.random.default_rng(s)).mu for s in range(200)]
    assert max(draws) <= 1.5 and min(draws) > 0.0  # truncated to (0, 1.5] by redrawing
    with pytest.raises(fe.ConfigError, match="draw"):
        mu_profile(fe.RandomConstantRoad(0.5), 0.0, 0.0)


def test_reaction_torque_signal_on_a_locked_wheel():
    truth = fe.simulate(road=0.3, brake_torque_Nm=6000.0, duration_s=1.5)
    late = truth.iloc[-1]
    assert late.slip_fl > 0.99
    # the brake reacts only the tyre torque of a stopped wheel, less than the actuator torque
    assert late.Treact_fl_Nm < 0.5 * late.T_fl_Nm
    assert late.Treact_fl_Nm == pytest.approx(late.Fx_fl_N * fe.TAURUS_1990_SIM.R_w_m, rel=1e-9)
    cfg = SensorConfig(torque_signal="reaction", steer_variance=0.0)
    log = sensor_log(truth, cfg, seed=0)
    assert log.T_fl_Nm.iloc[-1] == pytest.approx(truth.Treact_fl_Nm.iloc[-1 - (len(truth) - 1) % 25], rel=1e-9)
    with pytest.raises(fe.ConfigError, match="torque_signal"):
        SensorConfig(torque_signal="pedal")
