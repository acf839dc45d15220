"""EKF, mu identification, decision parameters and the offline CLI."""

import numpy as np
import pandas as pd
import pytest
from scipy.linalg import expm
from scipy.stats import chi2

import friction_env as fe
from friction_env.estimate import LogError, main, process_log, validate_log
from friction_env.estimation import ENV_MU_DEFAULTS, REPORT_MU, EKFConfig, Estimator, MuIdConfig
from friction_env.estimation import decision as dec
from friction_env.estimation import ekf_core as K
from friction_env.estimation import mu_core as MC
from friction_env.physics.sensors import SensorConfig, WheelSpeedFault, sensor_log
from friction_env.physics.tires import STI_TAURUS, peak_slip

X0 = np.zeros(22)
X0[0] = 24.6
X0[5:9] = 24.6 / 0.32
REPORT = MuIdConfig.report()  # the report's eqs. 4-7: what the EKF and Fig. 2 checks below reproduce


def _dense(rows, cols, vals, n, shape):
    A = np.zeros(shape)
    for k in range(n):
        A[rows[k], cols[k]] += vals[k]
    return A


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_analytic_jacobian_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    p = fe.TAURUS_1990_SIM.to_array()
    xa = np.zeros(K.N_E)
    xa[0] = rng.uniform(8, 30)
    xa[1:5] = rng.normal(0, [0.5, 0.2, 0.1, 0.03])
    xa[5:9] = rng.uniform(20, 90, 4)
    xa[9:13] = rng.uniform(-500, 4000, 4)
    xa[13:15] = rng.uniform(-6000, 6000, 2)
    xa[15:21] = rng.normal(0, 5000, 6)
    u = np.array([rng.uniform(-0.2, 0.2), *rng.uniform(0, 1200, 4), 0.0])
    fr, fc, hr, hc = (np.zeros(K.MAX_NNZ_F, np.int64) for _ in range(4))
    fv, hv = np.zeros(K.MAX_NNZ_F), np.zeros(K.MAX_NNZ_F)
    dx = np.zeros(K.N_E)
    nf, nh, _, _ = K.model_and_jacobian(xa, u, p, 1.0, dx, True, fr, fc, fv, hr, hc, hv)
    F = _dense(fr, fc, fv, nf, (K.N_E, K.N_E))
    H = _dense(hr, hc, hv, nh, (K.N_Z, K.N_E))
    Ffd = np.zeros_like(F)
    Hfd = np.zeros_like(H)
    z1, z2, d1, d2 = np.zeros(8), np.zeros(8), np.zeros(K.N_E), np.zeros(K.N_E)
    for j in range(K.N_E):
        h = 1e-6 * max(1.0, abs(xa[j]))
        xp, xm = xa.copy(), xa.copy()
        xp[j] += h
        xm[j] -= h
        K.model_and_jacobian(xp, u, p, 1.0, d1, False, fr, fc, fv, hr, hc, hv)
        K.model_and_jacobian(xm, u, p, 1.0, d2, False, fr, fc, fv, hr, hc, hv)
        Ffd[:, j] = (d1 - d2) / (2 * h)
        K.measurement(xp, u, p, 1.0, z1, d1)
        K.measurement(xm, u, p, 1.0, z2, d2)
        Hfd[:, j] = (z1 - z2) / (2 * h)
    np.testing.assert_allclose(F, Ffd, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(H, Hfd, rtol=1e-5, atol=1e-7)


def test_hybrid_machinery_equals_textbook_linear_kalman_filter():
    """On a linear model dx/dt = A x + w, z = C x + v, the RK4 Riccati propagation and the
    Joseph update reproduce the discrete KF with Phi = expm(A dt), Qd by Van Loan."""
    rng = np.random.default_rng(4)
    n, dt = 6, 0.025
    A = rng.normal(0, 1.0, (n, n)) - 2 * np.eye(n)
    q = rng.uniform(0.1, 1.0, n)
    Cm = np.zeros((8, n))
    Cm[:, :] = rng.normal(0, 1, (8, n))
    r = rng.uniform(0.05, 0.2, 8)
    # Van Loan
    M = np.block([[-A, np.diag(q)], [np.zeros((n, n)), A.T]]) * dt
    EM = expm(M)
    Phi = EM[n:, n:].T
    Qd = Phi @ EM[:n, n:]
    P_ref = np.eye(n)
    x_ref = np.zeros(n)
    P = np.eye(n)
    x = np.zeros(n)
    rows, cols = np.nonzero(A)
    fr, fc, fv = rows.astype(np.int64), cols.astype(np.int64), A[rows, cols].copy()
    hr_, hc_ = np.nonzero(Cm)
    hr, hc, hv = hr_.astype(np.int64), hc_.astype(np.int64), Cm[hr_, hc_].copy()
    scratch = np.zeros((6, n, n))
    U, S = np.zeros((n, 8)), np.zeros((8, 8))
    use = np.ones(8, dtype=bool)
    truth = rng.normal(0, 1, n)
    for _ in range(30):
        truth = Phi @ truth
        z = Cm @ truth + rng.normal(0, np.sqrt(r))
        # textbook
        x_ref = Phi @ x_ref
        P_ref = Phi @ P_ref @ Phi.T + Qd
        Sr = Cm @ P_ref @ Cm.T + np.diag(r)
        Kg = P_ref @ Cm.T @ np.linalg.inv(Sr)
        x_ref = x_ref + Kg @ (z - Cm @ x_ref)
        IKH = np.eye(n) - Kg @ Cm
        P_ref = IKH @ P_ref @ IKH.T + Kg @ np.diag(r) @ Kg.T
        # ours (state propagated exactly too; the Riccati by RK4 substeps)
        x = Phi @ x
        K.propagate_covariance(P, fr, fc, fv, len(fv), q, dt, 20, scratch)
        nu = z - Cm @ x
        K.joseph_update(x, P, nu, hr, hc, hv, len(hv), r, use, U, S)
    np.testing.assert_allclose(P, P_ref, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(x, x_ref, rtol=1e-7, atol=1e-9)
    assert np.allclose(P, P.T) and np.all(np.linalg.eigvalsh(P) > 0)


def test_bayes_update_matches_hand_computation_and_floor():
    prob = np.array([0.2, 0.3, 0.5])
    ll = np.array([-1.0, -2.0, -0.5])
    ok = MC.bayes_update(prob, ll.copy(), 1e-5)
    hand = np.array([0.2, 0.3, 0.5]) * np.exp(ll)
    hand /= hand.sum()
    assert ok
    np.testing.assert_allclose(prob, hand, rtol=1e-12)
    prob = np.array([0.25, 0.25, 0.25, 0.25])
    MC.bayes_update(prob, np.array([0.0, -50.0, -80.0, -1.0]), 1e-5)
    assert prob.min() == pytest.approx(1e-5, rel=1e-12)
    assert prob.sum() == pytest.approx(1.0, abs=1e-12)
    assert prob[0] / prob[3] == pytest.approx(np.e, rel=1e-9)


def test_mu_update_converges_to_the_generating_hypothesis():
    hyps = np.array(fe.estimation.DEFAULT_HYPOTHESES) if hasattr(fe, "estimation") else None
    from friction_env.estimation import DEFAULT_HYPOTHESES

    hyps = np.array(DEFAULT_HYPOTHESES)
    TYRE = np.array([MC.SHAPE_TYRE])
    tp = STI_TAURUS.to_array()
    s = np.array([0.15, 0.15, 0.1, 0.1])
    ta = np.tan(np.array([0.05, 0.05, 0.03, 0.03]))
    fz = np.array([5000.0, 5000.0, 4000.0, 4000.0])
    v = np.full(4, 20.0)
    out = np.zeros(6)
    MC.model_vector(0, tp, 0.55, s, ta, fz, v, out)
    fhat = np.array([out[0] * fz[0], out[1] * fz[1], out[2] * fz[2], out[3] * fz[3],
                     out[4] * (fz[0] + fz[1]), out[5] * (fz[2] + fz[3])])
    prob = np.full(13, 1 / 13)
    T = np.zeros((13, 6))
    ll = np.zeros(13)
    pinv = 1 / np.array([0.01] * 4 + [1.25] * 2)
    use = np.ones(6, dtype=bool)
    fixed, excitation = (MC.mu_model(hyps, 0, tp, pinv, 1e-5, mode, TYRE) for mode in (0, 1))
    sure = MC.MuEvidence(fhat, s, ta, fz, v, use, np.zeros(4), np.zeros(4), np.zeros(4, bool))
    for _ in range(20):
        mu_hat, mu_std, ok, fit, _best = MC.mu_update(prob, prob, fixed, sure, True, 1.0, T, ll)
    assert ok and mu_hat == pytest.approx(0.55, abs=1e-3) and mu_std < 0.01
    assert fit < 1e-6  # the generating hypothesis fits exactly
    assert prob.min() >= 1e-5 * (1 - 1e-12)
    # excitation-aware mode with zero slip uncertainty is the fixed-P update plus a common
    # log|P| term: the same posterior
    prob2 = np.full(13, 1 / 13)
    for _ in range(20):
        MC.mu_update(prob2, prob2, excitation, sure, True, 1.0, T, ll)
    np.testing.assert_allclose(prob2, prob, rtol=1e-9)
    # with slip uncertainty the linear-region evidence is discounted: one step moves less
    p_fix = np.full(13, 1 / 13)
    p_exc = np.full(13, 1 / 13)
    s_lin = np.array([0.01, 0.01, 0.01, 0.01])
    MC.model_vector(0, tp, 0.85, s_lin, ta, fz, v, out)
    fh = np.r_[out[:4] * fz, out[4] * (fz[0] + fz[1]), out[5] * (fz[2] + fz[3])] * 0.97
    MC.mu_update(p_fix, p_fix, fixed, MC.MuEvidence(fh, s_lin, ta, fz, v, use, np.zeros(4), np.zeros(4),
                                                    np.zeros(4, bool)), True, 1.0, T, ll)
    MC.mu_update(p_exc, p_exc, excitation, MC.MuEvidence(fh, s_lin, ta, fz, v, use, np.full(4, 0.01), np.full(4, 0.01),
                                                         np.zeros(4, bool)), True, 1.0, T, ll)
    assert np.abs(p_exc - 1 / 13).max() < np.abs(p_fix - 1 / 13).max()


def test_nis_consistent_on_simulated_data():
    truth = fe.simulate(road=0.85, brake_torque_Nm=1500, steer_rad=fe.ramp(0, 3, 0, 0.05), duration_s=3.0)
    cfg = EKFConfig(q_omega=0.01, q_force=1e2, q_force_rate=1e5, q_r=1e-6, q_p=5e-6)
    nis = []
    for seed in range(4):
        df = Estimator(ekf=cfg, mu=REPORT).run_log(sensor_log(truth, "simulation", seed=seed), x0_truth=X0)
        nis += list(df.nis[40:])
    nis = np.asarray(nis)
    lo, hi = chi2.ppf([0.025, 0.975], 8)
    inside = np.mean((nis >= lo) & (nis <= hi))
    assert inside >= 0.93, inside  # expected 0.95; measured 0.94
    assert 0.8 * 8 < nis.mean() < 1.2 * 8


def test_fig2_ekf_tracks_and_mu_follows_steps():
    truth = fe.simulate(road=fe.FIG2_ROAD, brake_torque_Nm=3000.0, steer_rad=0.15, duration_s=3.0)
    df = Estimator(mu=REPORT).run_log(sensor_log(truth, "simulation", seed=0), x0_truth=X0)
    idx = np.searchsorted(truth.t_s, df.t_s)
    tr = truth.iloc[idx].reset_index(drop=True)
    assert np.corrcoef(df.Fy_f_hat_N, tr.Fy_fl_N + tr.Fy_fr_N)[0, 1] > 0.9
    for t_end, mu in [(0.5, 0.3), (1.5, 0.85), (2.25, 0.3), (3.0, 0.5)]:
        k = np.searchsorted(df.t_s, t_end - 1e-9) - 1
        assert abs(df.mu_hat[k] - mu) <= 0.05, (t_end, df.mu_hat[k])
    assert not df.diverged.any()
    assert np.all(np.isfinite(df.drop(columns=["nis"]).to_numpy(dtype=float)))


def test_bad_wheel_is_left_out():
    cfg = SensorConfig(faults=(WheelSpeedFault("rr", bias_radps=8.0),))
    est = Estimator(sensors=cfg)
    assert list(est.use6) == [True, True, True, False, True, True]
    est2 = Estimator(mu=MuIdConfig(bad_wheels=("fl",)))
    assert list(est2.use6) == [False, True, True, True, True, True]


# ----------------------------------------------------------------- decision parameters
def test_decision_parameters_closed_forms():
    a = dec.max_deceleration(0.5)
    eta = dec.peak_force_ratio(0.5)
    assert 0.9 < eta < 1.0 and a == pytest.approx(eta * 0.5 * 9.80665)
    v0, tau = 24.6, 0.1
    assert dec.stopping_distance_from_decel(v0, a, 0.0) == pytest.approx(v0**2 / (2 * a))
    assert dec.stopping_distance_from_decel(v0, a, tau) == pytest.approx(v0**2 / (2 * a) + v0 * tau - a * tau**2 / 2)
    sd = dec.stopping_distance(v0, 0.5)
    assert sd.lo < sd.value < sd.hi
    a_mid = dec.max_deceleration(0.5, v_mps=v0 / 2)
    c = 0.5 * 1.225 * fe.TAURUS_1990_SIM.drag_area_m2 / fe.TAURUS_1990_SIM.mass_total_kg
    assert sd.value == pytest.approx(np.log1p(c * v0**2 / a_mid) / (2 * c) + v0 * tau - a_mid * tau**2 / 2)
    # the drag term is the integral of v dv / (A + c v^2): compare with quadrature
    from scipy.integrate import quad

    assert dec.stopping_distance_from_decel(v0, a, 0.0, c) == pytest.approx(
        quad(lambda v: v / (a + c * v * v), 0, v0)[0], rel=1e-9)
    v, dx = 13.41, 75.0
    br = dec.brake_ratio(v0, v, dx, 0.3)
    a3 = dec.max_deceleration(0.3, v_mps=(v0 + v) / 2)
    assert br.value == pytest.approx((v0**2 - v**2) / (2 * a3 * dx))
    assert br.lo < br.value < br.hi
    ss = dec.safe_speed(40.0, 0.6)
    a6 = dec.max_deceleration(0.6)
    assert dec.stopping_distance_from_decel(ss.value, a6, tau, c) == pytest.approx(40.0)
    ps = dec.peak_slip_setpoint(0.5, 4500.0)
    assert ps.value == pytest.approx(peak_slip("sti", 0.5, 4500.0, 0.0, 20.0))
    with pytest.raises(fe.ConfigError, match="mu"):
        dec.stopping_distance(20.0, 0.0)
    with pytest.raises(fe.ConfigError, match="gap_m"):
        dec.brake_ratio(20.0, 10.0, -1.0, 0.5)


# ----------------------------------------------------------------- offline processing
@pytest.fixture(scope="module")
def log_and_truth():
    truth = fe.simulate(road=fe.FIG2_ROAD, brake_torque_Nm=3000.0, steer_rad=0.15, duration_s=3.0)
    return sensor_log(truth, "simulation", seed=3), truth


def test_offline_cli_equals_in_process(tmp_path, log_and_truth):
    log, _ = log_and_truth
    p = tmp_path / "log.csv"
    out = tmp_path / "est.csv"
    log.to_csv(p, index=False)
    assert main([str(p), "--vehicle", "taurus-1990-sim", "--out", str(out), "--no-progress"]) == 0
    cli = pd.read_csv(out)
    ref = Estimator("taurus-1990-sim").run_log(pd.read_csv(p))  # both the envs' identification
    assert list(cli.columns) == list(ref.columns)
    np.testing.assert_allclose(cli.drop(columns=["diverged"]).to_numpy(dtype=float),
                               ref.drop(columns=["diverged"]).to_numpy(dtype=float), rtol=1e-9, atol=1e-9,
                               equal_nan=True)
    for c in ["t_s", "vx_hat_mps", "Fx_fl_hat_N", "Fy_f_hat_N", "slip_fl_hat", "alpha_fl_hat_rad", "mu_hat",
              "mu_std", "prob_mu_0.25", "prob_mu_0.85"]:
        assert c in cli.columns


def test_step_api_equals_log_api(log_and_truth):
    log, _ = log_and_truth
    ref = Estimator().run_log(log)
    est = Estimator()
    from friction_env.physics.sensors import INPUT_NAMES, Z_NAMES

    Z = log[list(Z_NAMES)].to_numpy()
    U = log[list(INPUT_NAMES)].to_numpy()
    est.reset(z0=Z[0], u0=U[0])
    mus = [est.step(Z[k], U[k]).mu_hat for k in range(1, len(log))]
    np.testing.assert_allclose(mus, ref.mu_hat[1:], rtol=1e-12)


@pytest.mark.parametrize("mutate, match", [
    (lambda d: d.drop(columns=["ax_mps2"]), "ax_mps2"),
    (lambda d: d.assign(t_s=d.t_s.where(d.index != 5, d.t_s[3])), "row 5"),
    (lambda d: d.assign(T_fl_Nm=d.T_fl_Nm.where(d.index != 7, np.nan)), "T_fl_Nm"),
    (lambda d: d.assign(omega_rl_radps=d.omega_rl_radps * 9.549), "rpm"),
    (lambda d: d.assign(r_radps=d.r_radps * 57.3), "deg/s"),
])
def test_bad_logs_name_column_and_row(log_and_truth, mutate, match):
    log, _ = log_and_truth
    with pytest.raises(LogError, match=match):
        validate_log(mutate(log.copy()))


def test_gap_and_nan_samples_are_handled(log_and_truth):
    log, _ = log_and_truth
    gapped = log.drop(index=range(40, 52)).reset_index(drop=True)
    gapped.loc[10, "ay_mps2"] = np.nan
    out = process_log(gapped, Estimator())
    assert len(out) == len(gapped)
    assert out.attrs["notes"]["gaps"] and out.attrs["notes"]["nan_samples_per_channel"] == {"ay_mps2": 1}
    assert np.isfinite(out.mu_hat).all() and np.isfinite(out.vx_hat_mps).all()
    assert out.nis_dof[10] == 7


def test_unknown_config_keys_rejected():
    with pytest.raises(fe.ConfigError, match=r"unknown key.*'q_vxx'"):
        Estimator(ekf={"q_vxx": 1.0})
    with pytest.raises(fe.ConfigError, match="weights"):
        MuIdConfig(weights="bogus")
    with pytest.raises(fe.ConfigError, match="hypotheses"):
        MuIdConfig(hypotheses=(0.5, 0.4))


def test_sample_time_up_to_0p1s_and_divergence_is_flagged_not_nan():
    from friction_env.physics.sensors import SIMULATION

    truth = fe.simulate(road=fe.FIG2_ROAD, brake_torque_Nm=3000.0, steer_rad=0.15, duration_s=3.0)
    sens = SIMULATION.replace(sample_dt_s=0.1)
    cfg = EKFConfig(sample_dt_s=0.1)
    assert cfg.n_substeps == 4
    df = Estimator(sensors=sens, ekf=cfg, mu=REPORT).run_log(sensor_log(truth, sens, seed=0), x0_truth=X0)
    for t_end, mu in [(0.5, 0.3), (1.5, 0.85), (2.25, 0.3), (3.0, 0.5)]:
        k = np.searchsorted(df.t_s, t_end - 1e-9) - 1
        assert abs(df.mu_hat[k] - mu) <= 0.05
    assert not df.diverged.any()
    # one RK4 step per 0.1 s sample is not enough: the filter diverges, is re-initialised from
    # the measurement and flags it, and nothing non-finite comes out
    bad = Estimator(sensors=sens, ekf=EKFConfig(sample_dt_s=0.1, n_substeps=1), mu=REPORT).run_log(
        sensor_log(truth, sens, seed=0), x0_truth=X0)
    assert bad.diverged.any()
    assert np.isfinite(bad.drop(columns=["nis"]).to_numpy(dtype=float)).all()


def test_stopping_distance_prediction_matches_controlled_stop():
    from agents.slip_control import controlled_stop

    v0 = 55 * 0.44704
    sim = controlled_stop(0.5, v0_mps=v0)
    assert sim["stopped"] and sim["stable"]
    pred = dec.stopping_distance(v0, 0.5).value
    assert abs(pred - sim["distance_x_m"]) <= 0.93  # the report's maximum prediction error


# ----------------------------------------------------------------- defaults, initialisation, gaps
def test_the_default_identification_is_the_envs_and_the_report_is_one_call_away():
    from friction_env.stack.vehicle import StackConfig

    assert MuIdConfig() == MuIdConfig(**ENV_MU_DEFAULTS)
    sc = StackConfig()
    assert MuIdConfig(weights=sc.mu_weights, mode=sc.mu_mode, hypotheses=sc.mu_hypotheses, robust=sc.mu_robust,
                      min_speed_mps=sc.mu_min_speed_mps, shapes=sc.mu_shapes) == MuIdConfig()
    est = Estimator()
    assert est.mu == MuIdConfig() and len(est.hypotheses) == 24 and est.n_shapes == 8 and est.mu.robust
    rep = MuIdConfig.report()
    assert (rep.robust, rep.mode, rep.hypotheses, rep.shapes) == (False, "fixed", None, "tyre")
    assert MuIdConfig.report(mode="excitation").mode == "excitation" and not MuIdConfig.report(mode="excitation").robust
    assert len(Estimator(mu=rep).hypotheses) == 13 and len(Estimator("taurus-1994-field", mu=rep).hypotheses) == 14
    assert MuIdConfig(**REPORT_MU) == rep


def test_step_before_initialisation_raises_naming_reset():
    est = Estimator()
    with pytest.raises(fe.ConfigError, match=r"not initialised; call reset\(z0="):
        est.step(np.zeros(8), np.zeros(5))
    est.reset(x0_truth=X0)
    est.step(np.r_[0.0, 0.0, X0[5:9], 0.0, 0.0], np.zeros(5))
    est.reset()
    with pytest.raises(fe.ConfigError, match="x0_truth"):
        est.step(np.zeros(8), np.zeros(5))


def test_static_load_out_of_range_names_static_load_n():
    with pytest.raises(fe.ConfigError, match=r"static_load_N = 1e\+308 N is outside the allowed range"):
        Estimator(static_load_N=1e308)
    with pytest.raises(fe.ConfigError, match="static_load_N"):
        Estimator(static_load_N=float("nan"))
    with pytest.raises(fe.ConfigError, match="static_load_N"):
        Estimator(static_load_N=-1.0)
    Estimator(static_load_N=fe.TAURUS_1990_SIM.mass_sprung_kg * 9.80665)


def test_a_bridged_gap_is_propagation_without_update_step_by_step(log_and_truth):
    """run_arrays across gaps equals the step API walking the same propagation-only steps."""
    log, _ = log_and_truth
    from friction_env.physics.sensors import INPUT_NAMES, Z_NAMES

    keep = np.r_[0:40, 52:70, 72:len(log)]  # two gaps: 13 and 3 sample times
    g = log.iloc[keep].reset_index(drop=True)
    ref = Estimator().run_log(g)
    est = Estimator()
    Z = g[list(Z_NAMES)].to_numpy()
    U = g[list(INPUT_NAMES)].to_numpy()
    t = g.t_s.to_numpy()
    ts = est.ekf.sample_dt_s
    est.reset(z0=Z[0], u0=U[0])
    mus = []
    for k in range(1, len(g)):
        prev = t[k - 1]
        gap = t[k] - t[k - 1]
        if gap > 1.5 * ts:
            for j in range(1, int(np.floor(gap / ts - 1e-9))):
                tj = t[k - 1] + j * ts
                est.step(Z[k - 1], U[k - 1], dt_s=tj - prev, update=False)
                prev = tj
        mus.append(est.step(Z[k], U[k], dt_s=t[k] - prev).mu_hat)
    np.testing.assert_allclose(mus, ref.mu_hat[1:], rtol=1e-12)


def test_a_gap_longer_than_max_gap_s_restarts_the_estimator(log_and_truth):
    log, _ = log_and_truth
    g = log.copy()
    g.loc[80:, "t_s"] += 10.0
    r = Estimator().run_arrays(*_arrays(g))
    assert list(r["segment_starts"]) == [0, 80]
    tail = Estimator().run_log(g.iloc[80:].reset_index(drop=True))
    np.testing.assert_allclose(r["out"][80:, 0], tail.mu_hat, rtol=1e-12)
    # without the limit the same gap is bridged (400 propagation steps) and the state carries over
    r2 = Estimator().run_arrays(*_arrays(g), max_gap_s=None)
    assert list(r2["segment_starts"]) == [0] and not np.allclose(r2["out"][80:, 0], tail.mu_hat)
    with pytest.raises(fe.ConfigError, match="max_gap_s"):
        Estimator().run_arrays(*_arrays(g), max_gap_s=0.01)


def _arrays(log):
    from friction_env.estimation.estimator import log_arrays

    t, Z, valid, U = log_arrays(log)
    return t, Z, U, valid
