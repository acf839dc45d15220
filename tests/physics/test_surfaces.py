"""The road-surface library: each surface's peak and locked-wheel friction equal the published
curve's, roads accept surface names, the truth uses the curve and reports its peak as mu."""

import numpy as np
import pytest

import friction_env as fe
from friction_env.physics import surfaces as S
from friction_env.physics.surfaces import SURFACES


def burckhardt(c1, c2, c3, s):
    return c1 * (1 - np.exp(-c2 * s)) - c3 * s


@pytest.mark.parametrize("name", list(SURFACES))
def test_peak_and_locked_friction_equal_the_published_curve(name):
    sf = SURFACES[name]
    c1, c2, c3 = sf.c1, sf.c2, sf.c3
    if c3 > 0:  # closed form of the static curve's peak: s* = ln(c1 c2 / c3) / c2
        s_star = np.log(c1 * c2 / c3) / c2
        mu_star = burckhardt(c1, c2, c3, s_star)
    else:  # ice: monotonic and flat-topped: the smallest slip within 1e-6 of c1 (1 - exp(-c2))
        mu_star = burckhardt(c1, c2, c3, 1.0)
        s_star = np.log(c1 / 1e-6) / c2
    s, mu = sf.peak(0.0)
    assert s == pytest.approx(s_star, abs=1e-4)
    assert mu == pytest.approx(mu_star, rel=1e-6)
    assert sf.locked(0.0) == pytest.approx(c1 * (1 - np.exp(-c2)) - c3, rel=1e-12)
    # the compiled force at v = 0, pure braking, equals mu(s) Fz
    for sl in (0.02, s_star, 0.5, 1.0):
        fx, fy, _ = S.surface_force_tan(list(SURFACES).index(name), sl, 0.0, 4000.0, 0.0)
        assert fx == pytest.approx(burckhardt(c1, c2, c3, sl) * 4000.0, rel=1e-9)
        assert fy == 0.0


def test_published_peak_values():
    # the library's headline numbers (peak mu at rest): dry asphalt ~1.17, wet ~0.80, snow ~0.19, ice 0.05
    peaks = {n: SURFACES[n].peak(0.0)[1] for n in SURFACES}
    assert peaks["dry_asphalt"] == pytest.approx(1.17, abs=0.01)
    assert peaks["wet_asphalt"] == pytest.approx(0.80, abs=0.01)
    assert peaks["snow"] == pytest.approx(0.19, abs=0.01)
    assert peaks["ice"] == pytest.approx(0.05, abs=0.001)
    # sliding-speed dependence: the locked wheel loses more with speed than the peak does
    d = SURFACES["dry_asphalt"]
    assert d.locked(25.0) / d.locked(0.0) < d.peak(25.0)[1] / d.peak(0.0)[1] < 1.0


def test_combined_slip_splits_the_resultant_force():
    k = list(SURFACES).index("wet_asphalt")
    fx, fy, _ = S.surface_force_tan(k, 0.1, np.tan(0.1), 4000.0, 10.0)
    sf = SURFACES["wet_asphalt"]
    ss = np.sin(0.1)
    sr = np.hypot(0.1, ss)
    mu = float(sf.mu(sr, 10.0))
    assert np.hypot(fx, fy) == pytest.approx(mu * 4000.0, rel=1e-9)
    assert fy / fx == pytest.approx(ss / 0.1, rel=1e-9)


def test_roads_take_surface_names_and_the_truth_uses_the_curve():
    df = fe.simulate(road="wet_asphalt", v0_mps=20.0, brake_torque_Nm=12000.0, duration_s=1.0)
    mu = df["mu_fl"].to_numpy()
    assert (df["surface_fl"] == list(SURFACES).index("wet_asphalt")).all()
    v = df["v_fl_mps"].to_numpy()
    np.testing.assert_allclose(mu, [SURFACES["wet_asphalt"].peak(x)[1] for x in v], rtol=2e-3)
    # the locked fronts slide on the curve's locked friction at their speed
    late = df.iloc[-1]
    assert late.slip_fl > 0.99
    assert late.Fx_fl_N / late.Fz_fl_N == pytest.approx(SURFACES["wet_asphalt"].locked(late.v_fl_mps), rel=0.02)
    # patches: dry then ice along X
    r = fe.DistancePatchRoad((20.0,), ("dry_asphalt", "ice"))
    df2 = fe.simulate(road=r, v0_mps=20.0, duration_s=2.0, stop_when_stopped=False)
    k = df2["surface_fl"].to_numpy()
    assert k[0] == list(SURFACES).index("dry_asphalt") and k[-1] == list(SURFACES).index("ice")
    # a plain friction value still uses the configured tyre
    df3 = fe.simulate(road=0.5, duration_s=0.1)
    assert (df3["surface_fl"] == -1).all() and (df3["mu_fl"] == 0.5).all()


def test_random_surface_road_and_bad_names():
    rng = np.random.default_rng(0)
    r = fe.RandomSurfaceRoad(("snow", "ice", 0.4))
    got = {r.draw(rng).mu for _ in range(50)}
    assert got == {"snow", "ice", 0.4}
    with pytest.raises(fe.ConfigError, match="not a surface in the library; allowed"):
        fe.ConstantRoad("gravel")
    with pytest.raises(fe.ConfigError, match=r"road.mu\[1\]"):
        fe.DistancePatchRoad((10.0,), ("snow", "tarmac"))


def test_the_compiled_peak_tables_are_the_curves_own_peaks():
    """PEAK_MU / PEAK_SLIP (built at import with the speed-independent factor shared) equal
    Surface.peak at every surface and table speed, bit for bit, and peak is the curve's maximum."""
    import numpy as np

    from friction_env.physics import surfaces as S

    for i, srf in enumerate(S.SURFACES.values()):
        for j, v in enumerate(S.PEAK_V[::7]):
            slip, mu = srf.peak(float(v))
            assert (S.PEAK_SLIP[i, 7 * j], S.PEAK_MU[i, 7 * j]) == (slip, mu)
            fine = srf.mu(np.linspace(0.0, 1.0, 200001), float(v))
            assert mu <= float(fine.max()) + 1e-12 and mu >= float(fine.max()) - 1e-6
