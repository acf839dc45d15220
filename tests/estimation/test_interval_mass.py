"""The 90 % interval (``mu_lo90``, ``mu_hi90``) holds 90 % of the posterior, and no more than the
smallest such set needs: checked against the posterior it was computed from, on every path that
states it (the credible-set function at any mass, the estimator's step and whole-log outputs from
the first row on, the envs' info after reset and each step). The data are chosen so that a 75 %
set would differ on many rows (asserted), so a wrong mass cannot pass."""

import gymnasium as gym
import numpy as np
import pytest

import friction_env as fe
from friction_env.estimation import ENV_MU_DEFAULTS, Estimator, MuIdConfig
from friction_env.estimation.estimator import prob_column
from friction_env.estimation.mu_core import credible_set
from friction_env.physics import dynamics as D
from friction_env.physics.sensors import sensor_log

MASS = 0.9
VEH = fe.get_vehicle("taurus-1994-field")


def _half_steps(h):
    """Half the local grid step below and above each hypothesis (the padding of the interval)."""
    d = np.diff(h)
    below = 0.5 * np.concatenate([[d[0]], d])
    above = 0.5 * np.concatenate([d, [d[-1]]])
    return below, above


def smallest_set_violation(prob, h, lo, hi, mass=MASS):
    """None when [lo, hi] is the padded hull of a smallest set of hypotheses holding >= mass of
    ``prob`` (ties in either order), else what is wrong."""
    prob = np.asarray(prob, dtype=float)
    below, above = _half_steps(h)
    j_lo = int(np.argmin(np.abs(h - below - lo)))
    j_hi = int(np.argmin(np.abs(h + above - hi)))
    if abs(h[j_lo] - below[j_lo] - lo) > 1e-9 or abs(h[j_hi] + above[j_hi] - hi) > 1e-9:
        return f"[{lo}, {hi}] is not a hull of hypotheses padded by half a step"
    inside = prob[j_lo:j_hi + 1].sum()
    if inside < mass - 1e-12 * max(1.0, prob.sum()):
        return f"mass inside {inside:.6f} < {mass}"
    srt = np.sort(prob)[::-1]
    k = int(np.searchsorted(np.cumsum(srt), mass - 1e-12)) + 1  # the smallest set's size
    pk = srt[min(k, len(srt)) - 1]
    outside = np.r_[prob[:j_lo], prob[j_hi + 1:]]
    if outside.size and outside.max() > pk * (1 + 1e-12):
        return f"a hypothesis of the smallest set (p {outside.max():.6f} > {pk:.6f}) lies outside"
    if min(prob[j_lo], prob[j_hi]) < pk * (1 - 1e-12):
        return "an end of the interval is no member of the smallest set"
    return None


@pytest.mark.parametrize("mass", [0.5, 0.75, 0.9, 0.99])
def test_credible_set_is_the_smallest_set_holding_the_mass(mass):
    rng = np.random.default_rng(7)
    h = np.array(fe.estimation.estimator.FINE_HYPOTHESES)
    for _ in range(200):
        p = rng.dirichlet(np.full(len(h), rng.choice([0.1, 1.0, 10.0])))
        lo, hi = credible_set(p, h, mass)
        assert smallest_set_violation(p, h, lo, hi, mass) is None, (p, lo, hi)


def test_the_check_tells_a_75_percent_set_from_a_90_percent_one():
    h = np.array([0.1, 0.2, 0.3, 0.5, 0.7])
    p = np.array([0.02, 0.05, 0.78, 0.13, 0.02])
    assert smallest_set_violation(p, h, *credible_set(p, h, 0.9)) is None
    assert smallest_set_violation(p, h, *credible_set(p, h, 0.75)) is not None  # {0.3}: 0.78 only


def _log():
    df = fe.simulate(vehicle=VEH, road=0.5, v0_mps=20.0, brake_torque_Nm=3000.0, duration_s=2.5)
    return sensor_log(df, "simulation", seed=3)


def _x0():
    x0 = np.zeros(D.N_X)
    x0[D.X_VX] = 20.0
    x0[D.X_W:D.X_W + 4] = 20.0 / VEH.R_w_m
    return x0


MU_CONFIGS = {"env": dict(ENV_MU_DEFAULTS), "report": dict(robust=False, mode="fixed", hypotheses="report",
                                                          shapes="tyre")}


def _count_where_75_differs(P, h):
    return sum(smallest_set_violation(p, h, *credible_set(p, h, 0.75)) is not None for p in P)


@pytest.mark.parametrize("mu", list(MU_CONFIGS))
def test_whole_log_interval_holds_90_percent_on_every_row(mu):
    est = Estimator(VEH, mu=MuIdConfig(weights="braking", **MU_CONFIGS[mu]))
    h = np.asarray(est.hypotheses)
    r = est.run_log(_log(), x0_truth=_x0())
    P = r[[prob_column(x) for x in h]].to_numpy()
    assert len(r) > 50
    bad = [(i, v) for i, (p, lo, hi) in enumerate(zip(P, r.mu_lo90, r.mu_hi90))
           if (v := smallest_set_violation(p, h, lo, hi)) is not None]
    assert not bad, bad[:5]
    assert _count_where_75_differs(P, h) >= 10  # the data tell the masses apart


def test_step_interval_holds_90_percent_on_every_sample():
    from friction_env.physics.sensors import INPUT_NAMES, Z_NAMES

    log = _log()
    est = Estimator(VEH, mu=MuIdConfig(weights="braking", **MU_CONFIGS["env"]))
    h = np.asarray(est.hypotheses)
    Z = log[list(Z_NAMES)].to_numpy()
    U = log[list(INPUT_NAMES)].to_numpy()
    est.reset(x0_truth=_x0())
    P = []
    for k in range(1, len(log)):
        o = est.step(Z[k], U[k])
        v = smallest_set_violation(o.probabilities, h, o.mu_lo90, o.mu_hi90)
        assert v is None, (k, v)
        P.append(o.probabilities)
    assert len(P) > 50 and _count_where_75_differs(P, h) >= 10


@pytest.mark.parametrize("env_id, kw, action", [
    ("friction_env/Braking-v0", {"road": "wet_asphalt", "v0_mps": 20.0}, 0.3),
    ("friction_env/Following-v0", {"scenario": "ccrs", "road": "wet_asphalt"}, -0.3),
])
def test_env_info_interval_holds_90_percent_of_the_stack_posterior(env_id, kw, action):
    env = gym.make(env_id, **kw)
    _, info = env.reset(seed=0)
    st = env.unwrapped.stack
    h = np.asarray(st.hyps)
    P = []
    for k in range(60):
        if k:
            _, _, te, tr, info = env.step(np.array([action], np.float32))
            assert not (te or tr)
        p = st.PROB[0].copy()
        v = smallest_set_violation(p, h, info["mu_lo90"], info["mu_hi90"])
        assert v is None, (k, v)
        P.append(p)
    assert _count_where_75_differs(P, h) >= 5
