"""Following-v0 and Highway-v0 against goldens recorded through their public interface at the
commit before the stack's redesign (tests/tools/make_following_golden.py,
make_highway_golden.py): every obs x action mode, Following-v0 scalar and vector through
autoresets, Highway-v0 on fixed seeds through resets.

Tolerances as tests/envs/test_braking_golden.py (fastmath kernels may differ in the last bits
across compile contexts): float64 to rtol 1e-9 of each value plus 1e-9 of the record's largest
magnitude; float32 observations to rtol 1e-9 plus two float32 ulps."""

import pathlib
import sys

import numpy as np
import pytest

HERE = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE / "tools"))

import make_following_golden as GF  # noqa: E402
import make_highway_golden as GH  # noqa: E402


def step_rows(golden: dict, prefix: str) -> np.ndarray:
    """The rows of a scalar recording that hold a step's info: row 0 and every row after an
    episode end hold the reset's instead."""
    flags = golden[f"{prefix}flags"]
    return np.concatenate([[False], ~flags.any(axis=-1)])


def assert_matches(replay: dict, golden: dict, prefix: str) -> None:
    keys = [k for k in golden if k.startswith(prefix)]
    if f"{prefix}info/action" in golden:
        # highway-env's reset info carries an action drawn from the action space's own, unseeded RNG
        # (AbstractEnv.reset: action=self.action_space.sample()): compare the steps' actions only
        rows = step_rows(golden, prefix)
        k = f"{prefix}info/action"
        replay, golden = {**replay, k: replay[k][rows]}, {**golden, k: golden[k][rows]}
    assert keys, prefix
    missing = [k for k in keys if k not in replay]
    assert not missing, f"the env no longer reports {missing[:5]}"
    for k in keys:
        a, g = replay[k], golden[k]
        assert a.shape == g.shape, f"{k}: shape {a.shape} != golden {g.shape}"
        if g.dtype == np.float32:
            tol = 1e-9 * np.abs(g) + 2.0 * np.spacing(np.abs(g)) + 1e-12
            bad = np.abs(a.astype(np.float64) - g.astype(np.float64)) > tol
            assert not bad.any(), f"{k}: {int(bad.sum())} entries off, first at {np.argwhere(bad)[0]}"
        elif g.dtype.kind in "fc":
            finite = np.isfinite(g)
            np.testing.assert_array_equal(np.isfinite(a), finite, err_msg=k)
            np.testing.assert_array_equal(a[~finite], g[~finite], err_msg=k)
            scale = float(np.max(np.abs(g[finite]))) if finite.any() else 0.0
            np.testing.assert_allclose(a[finite], g[finite], rtol=1e-9, atol=1e-9 * scale + 1e-12, err_msg=k)
        else:
            np.testing.assert_array_equal(a, g, err_msg=k)


@pytest.fixture(scope="module")
def following():
    return GF.record(), dict(np.load(HERE / "data" / "following_golden.npz"))


@pytest.fixture(scope="module")
def highway():
    return GH.record(), dict(np.load(HERE / "data" / "highway_golden.npz"))


def test_following_golden_covers_episode_ends(following):
    _, golden = following
    for om in GF.OBS:
        for am in GF.ACT:
            for route in ("single", "vector"):
                assert golden[f"{route}/{om}-{am}/flags"].any(), "the golden must cover an episode end"


@pytest.mark.parametrize("route", ["single", "vector"])
@pytest.mark.parametrize("om", GF.OBS)
def test_following_env_matches_golden(following, route, om):
    replay, golden = following
    for am in GF.ACT:
        assert_matches(replay, golden, f"{route}/{om}-{am}/")


@pytest.mark.parametrize("om", GH.OBS)
def test_highway_env_matches_golden(highway, om):
    replay, golden = highway
    for at in GH.ACT:
        assert_matches(replay, golden, f"single/{om}-{at}/")
