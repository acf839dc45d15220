"""The robust identification (observability-aware, mismatch detection, stated interval) on the
cases that made the report's estimator confidently wrong (issue: locked wheels, drag and grade
unknown to the estimator); its outputs in the offline CLI and the env info."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

import friction_env as fe
from friction_env.estimation import ENV_MU_DEFAULTS, REPORT_MU, Estimator, MuIdConfig
from friction_env.physics import dynamics as D
from friction_env.physics.sensors import sensor_log

VEH = fe.get_vehicle("taurus-1994-field")


def _run(mu, tb, mu_kw, est_vehicle=VEH, grade=0.0):
    """Every estimator sample from 1 s into the stop while the estimated speed is >= 2 m/s."""
    df = fe.simulate(vehicle=VEH, road=mu, v0_mps=25.0, brake_torque_Nm=tb, duration_s=4.0, grade=grade)
    log = sensor_log(df, "simulation", seed=0)
    x0 = np.zeros(D.N_X)
    x0[D.X_VX] = 25.0
    x0[D.X_W:D.X_W + 4] = 25.0 / VEH.R_w_m
    r = Estimator(est_vehicle, mu=MuIdConfig(weights="braking", **mu_kw)).run_log(log, x0_truth=x0)
    return r[(r.vx_hat_mps >= 2.0) & (r.t_s >= 1.0)]


def _final(mu, tb, mu_kw, est_vehicle=VEH, grade=0.0):
    return _run(mu, tb, mu_kw, est_vehicle, grade).iloc[-1]


ROBUST = dict(ENV_MU_DEFAULTS)  # the envs' default robust identification
CASES = [(0.5, 6000.0, VEH, 0.0), (0.8, 6000.0, VEH, 0.0), (0.5, 3000.0, VEH, 0.0),
         (0.8, 3000.0, VEH.replace(drag_area_m2=2 * VEH.drag_area_m2), 0.0), (0.8, 3000.0, VEH, 0.015),
         (0.8, 3000.0, VEH, -0.015), (0.8, 6000.0, VEH, 0.015)]


@pytest.mark.parametrize("mu, tb, est_vehicle, grade", CASES,
                         ids=["all-locked-0.5", "all-locked-0.8", "fronts-locked-0.5", "drag-x2", "grade-1.5%",
                              "grade-minus-1.5%", "all-locked-grade-1.5%"])
def test_never_confidently_wrong_on_the_issue_cases(mu, tb, est_vehicle, grade):
    # the rule on every sample from 1 s into the stop, not only at its end
    r = _run(mu, tb, ROBUST, est_vehicle, grade)
    assert len(r) > 50
    covered = (r.mu_lo90 <= mu) & (mu <= r.mu_hi90)
    ok = ((r.mu_hat - mu).abs() <= 0.15) | covered
    assert ok.all(), r.loc[~ok, ["t_s", "mu_hat", "mu_lo90", "mu_hi90"]].head()
    assert not (r.mu_lo90 > mu + 0.05).any()  # never sure of more grip than there is


def test_the_report_estimator_is_confidently_wrong_there_and_the_flag_says_so():
    # the report's eqs. 4-7: locked wheels on mu 0.5 read ~0.8-0.9, narrowly
    last = _final(0.5, 6000.0, REPORT_MU)
    assert last.mu_hat > 0.7 and last.mu_hi90 - last.mu_lo90 < 0.1
    assert bool(last.mismatch)  # but the fit figure and the flag are output either way
    drag = _final(0.8, 3000.0, ROBUST, VEH.replace(drag_area_m2=2 * VEH.drag_area_m2))
    assert bool(drag.mismatch) and drag.mu_hi90 - drag.mu_lo90 > 0.5  # "cannot tell"


def test_interval_is_the_smallest_90_percent_set_padded_by_half_a_step():
    from friction_env.estimation.mu_core import credible_set

    h = np.array([0.1, 0.2, 0.3, 0.5, 0.7])
    lo, hi = credible_set(np.array([0.02, 0.04, 0.62, 0.3, 0.02]), h, 0.9)
    assert (lo, hi) == pytest.approx((0.25, 0.6))  # {0.3, 0.5}: 0.92; padded by 0.05 below and 0.1 above
    lo, hi = credible_set(np.full(5, 0.2), h, 0.9)
    assert (lo, hi) == pytest.approx((0.05, 0.8))  # flat posterior: the whole grid


def test_offline_cli_writes_interval_and_mismatch_columns(tmp_path):
    df = fe.simulate(vehicle=VEH, road=0.5, v0_mps=20.0, brake_torque_Nm=6000.0, duration_s=2.0)
    log = sensor_log(df, "simulation", seed=1)
    src = tmp_path / "log.csv"
    log.to_csv(src, index=False)
    out = tmp_path / "est.csv"
    rc = subprocess.run([sys.executable, "-m", "friction_env.estimate", str(src), "--vehicle", "taurus-1994-field",
                         "--out", str(out), "--hypotheses", "wide", "--no-progress"],
                        capture_output=True, text=True)
    assert rc.returncode == 0, rc.stderr
    r = pd.read_csv(out)
    for c in ("mu_lo90", "mu_hi90", "mismatch", "fit_quality"):
        assert c in r.columns
    assert (r.mu_lo90 <= r.mu_hat + 1e-9).all() and (r.mu_hat <= r.mu_hi90 + 1e-9).all()


def test_env_info_carries_interval_and_mismatch():
    env = gym.make("friction_env/Braking-v0", road="wet_asphalt", v0_mps=20.0)
    _, info = env.reset(seed=0)
    for _ in range(40):
        _, _, te, tr, info = env.step(np.array([0.5], np.float32))
    for k in ("mu_lo90", "mu_hi90", "mu_mismatch", "mu_fit"):
        assert k in info
    assert info["mu_lo90"] <= info["mu_hat"] <= info["mu_hi90"]
    assert isinstance(info["mu_mismatch"], bool)
    venv = fe.envs.braking.BrakingVectorEnv(num_envs=2, road="snow")
    venv.reset(seed=0)
    _, _, _, _, vi = venv.step(np.zeros((2, 1)))
    assert vi["mu_mismatch"].dtype == bool and vi["mu_lo90"].shape == (2,)


@pytest.mark.parametrize("env_id, kw, action", [
    ("friction_env/Braking-v0", {"road": 0.8, "v0_mps": 25.0}, -0.6),
    ("friction_env/Following-v0", {"scenario": "ccrs"}, -0.5),
])
def test_env_mismatch_flag_rises_on_an_unknown_steep_grade_and_not_on_the_level(env_id, kw, action):
    # braking down a 20 % grade the estimator is not told of: its dead-reckoned vx falls faster than
    # the car's, the slips read driving while the forces brake -> flagged on most steps
    def flagged(grade):
        env = gym.make(env_id, grade=grade, **kw)
        env.reset(seed=0)
        flags = []
        for _ in range(200):
            _, _, te, tr, info = env.step(np.array([action], np.float32))
            flags.append(info["mu_mismatch"])
            if te or tr:
                break
        return float(np.mean(flags))

    assert flagged(0.0) == 0.0
    assert flagged(-0.2) > 0.5
