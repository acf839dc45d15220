"""Tyre models: golden values, invariants, two routes to the peak slip."""

import numpy as np
import pytest

from friction_env import ConfigError, peak_slip, tire_forces
from friction_env.physics.tires import STI_TAURUS, TIRES

MODELS = ["sti", "dugoff", "magic"]


@pytest.mark.parametrize("model", MODELS)
def test_small_slip_slope_equals_longitudinal_stiffness(model):
    fz = 4500.0
    ds = 1e-6
    fx, _, _ = tire_forces(model, ds, 0.0, fz, 20.0, 0.85)
    cs = TIRES[model].cs_per_fz * fz
    assert fx / ds == pytest.approx(cs, rel=1e-4)


@pytest.mark.parametrize("model", MODELS)
def test_small_angle_slope_equals_cornering_stiffness(model):
    fz = 4500.0
    da = 1e-6
    _, fy, _ = tire_forces(model, 0.0, da, fz, 20.0, 0.85)
    t = TIRES[model]
    ca = (t.A0_N_per_rad + t.A1_per_rad * fz - t.A1_per_rad / t.A2_N * fz**2) if model == "sti" \
        else t.ca_per_fz_per_rad * fz
    assert fy / da == pytest.approx(ca, rel=1e-4)


def test_sti_golden_peak_slip():
    # documented in docs/tire-models.md: Fz = 4500 N, v = 20 m/s, alpha = 0
    assert peak_slip("sti", 0.85, 4500.0) == pytest.approx(0.1083, abs=5e-4)
    assert peak_slip("sti", 0.30, 4500.0) == pytest.approx(0.0426, abs=5e-4)
    # locked wheel: f(sigma) -> 1, mu falls with the sliding speed v
    fx, _, _ = tire_forces("sti", 1.0, 0.0, 4500.0, 20.0, 0.85)
    assert fx / 4500.0 == pytest.approx(0.85 * (1 - STI_TAURUS.k_mu_s_per_m * 20.0), rel=1e-3)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("mu", [0.3, 0.5, 0.85])
def test_peak_slip_matches_brute_force_grid(model, mu):
    s = np.linspace(0.0, 0.999, 20001)
    fx, _, _ = tire_forces(model, s, 0.02, 4000.0, 15.0, mu)
    brute = s[np.argmax(fx)]
    assert peak_slip(model, mu, 4000.0, alpha_rad=0.02, v_mps=15.0) == pytest.approx(brute, abs=2e-4)


@pytest.mark.parametrize("model", MODELS)
def test_combined_force_never_exceeds_mu_fz(model, rng):
    n = 20000
    s = rng.uniform(-1, 1, n)
    a = rng.uniform(-1.2, 1.2, n)
    fz = rng.uniform(0, 9000, n)
    v = rng.uniform(0, 40, n)
    mu = rng.uniform(0.05, 1.5, n)
    fx, fy, mz = tire_forces(model, s, a, fz, v, mu)
    assert np.all(np.isfinite(fx)) and np.all(np.isfinite(fy)) and np.all(np.isfinite(mz))
    assert np.all(np.hypot(fx, fy) <= mu * fz * (1 + 1e-9))
    # forces oppose the slip (dissipative)
    assert np.all(fx * s >= 0) and np.all(fy * a >= 0)


def test_sti_friction_falls_with_speed():
    f_slow = tire_forces("sti", 1.0, 0.0, 4000.0, 5.0, 0.85)[0]
    f_fast = tire_forces("sti", 1.0, 0.0, 4000.0, 30.0, 0.85)[0]
    assert f_fast < f_slow


def test_magic_formula_has_aligning_moment_opposing_slip_angle():
    _, fy, mz = tire_forces("magic", 0.0, 0.05, 4000.0, 20.0, 0.85)
    assert fy > 0 and mz < 0
    assert tire_forces("sti", 0.0, 0.05, 4000.0, 20.0, 0.85)[2] == 0.0


@pytest.mark.parametrize("kw, field", [
    (dict(mu=0.0), "mu"), (dict(mu=1.6), "mu"), (dict(slip=1.5), "slip"), (dict(Fz_N=-1.0), "Fz_N"),
    (dict(alpha_rad=np.nan), "alpha_rad"),
])
def test_bad_tire_inputs_name_the_field(kw, field):
    args = dict(slip=0.1, alpha_rad=0.0, Fz_N=4000.0, v_mps=10.0, mu=0.5)
    args.update(kw)
    with pytest.raises(ConfigError, match=field):
        tire_forces("sti", **args)


def test_unknown_tire_name():
    with pytest.raises(ConfigError, match="tire"):
        tire_forces("bogus", 0.1, 0.0, 4000.0, 10.0, 0.5)
