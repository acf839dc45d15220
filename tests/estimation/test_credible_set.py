"""The credible interval (``mu_core.credible_set``: the smallest set of hypotheses holding >= mass of the
posterior, padded by half the local grid step) and the posterior moments, on hand-made posteriors and
unequal grids, against a brute-force search written here. Fast: the mutation tier runs it per mutant of
friction_env/estimation/mu_core.py (with the JIT off)."""

import itertools
import math

import numpy as np
import pytest

from friction_env.estimation.mu_core import credible_set, posterior_moments

H = np.array([0.1, 0.2, 0.4, 0.7, 1.1, 1.2])  # unequal steps: 0.1, 0.2, 0.3, 0.4, 0.1


def _pad(lo_j, hi_j, h=H):
    J = h.size
    step_lo = h[1] - h[0] if lo_j == 0 else h[lo_j] - h[lo_j - 1]
    step_hi = h[J - 1] - h[J - 2] if hi_j == J - 1 else h[hi_j + 1] - h[hi_j]
    return h[lo_j] - 0.5 * step_lo, h[hi_j] + 0.5 * step_hi


def test_hand_computed_sets():
    # the three largest (0.4, 0.3, 0.2 at indices 2, 3, 1) hold 0.89: hypotheses 1..3, padded
    prob = np.array([0.05, 0.2, 0.4, 0.3, 0.04, 0.01])
    lo, hi = credible_set(prob, H, 0.89)
    assert (lo, hi) == pytest.approx((0.2 - 0.05, 0.7 + 0.2))
    # 0.85: 0.4 + 0.3 = 0.7 falls short, + 0.2: the same set
    assert credible_set(prob, H, 0.85) == pytest.approx((0.15, 0.9))
    # 0.75 exactly: the two largest suffice (>=, binary-exact masses)
    p2 = np.array([0.0, 0.0, 0.5, 0.25, 0.125, 0.125])
    assert credible_set(p2, H, 0.75) == pytest.approx((0.4 - 0.1, 0.7 + 0.2))
    assert credible_set(p2, H, 0.5) == pytest.approx((0.3, 0.55))
    # the first and last cells pad by their inner step
    p3 = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.5])
    assert credible_set(p3, H, 0.9) == pytest.approx((0.1 - 0.05, 1.2 + 0.05))
    assert credible_set(p3, H, 0.5) == pytest.approx((0.05, 0.15)) or \
        credible_set(p3, H, 0.5) == pytest.approx((1.15, 1.25))
    p4 = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0])
    assert credible_set(p4, H, 0.9) == pytest.approx((1.1 - 0.2, 1.1 + 0.05))
    p5 = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    assert credible_set(p5, H, 0.9) == pytest.approx((0.2 - 0.05, 0.2 + 0.1))
    # all of it: the whole grid
    assert credible_set(np.full(6, 1 / 6), H, 1.0 + 1e-9) == pytest.approx((0.05, 1.25))


def test_against_a_brute_force_search():
    rng = np.random.default_rng(0)
    for _ in range(200):
        prob = rng.dirichlet(np.full(H.size, 0.7))
        mass = float(rng.choice([0.5, 0.8, 0.9, 0.95]))
        # the smallest number of hypotheses holding >= mass; among those the one with the most mass
        best = None
        for n in range(1, H.size + 1):
            sets = [c for c in itertools.combinations(range(H.size), n) if prob[list(c)].sum() >= mass]
            if sets:
                best = max(sets, key=lambda c: prob[list(c)].sum())
                break
        assert best is not None
        exp = _pad(min(best), max(best))
        assert credible_set(prob, H, mass) == pytest.approx(exp, abs=1e-12)


def test_posterior_moments():
    prob = np.array([0.25, 0.5, 0.25, 0.0, 0.0, 0.0])
    m, s = posterior_moments(prob, H)
    assert m == pytest.approx(0.25 * 0.1 + 0.5 * 0.2 + 0.25 * 0.4)
    assert s == pytest.approx(math.sqrt(0.25 * (0.1 - m) ** 2 + 0.5 * (0.2 - m) ** 2 + 0.25 * (0.4 - m) ** 2))
    m, s = posterior_moments(np.eye(6)[3], H)
    assert (m, s) == (0.7, 0.0)
    rng = np.random.default_rng(1)
    for _ in range(20):
        p = rng.dirichlet(np.ones(6))
        m, s = posterior_moments(p, H)
        assert m == pytest.approx(float(p @ H)) and s == pytest.approx(float(np.sqrt(p @ (H - p @ H) ** 2)))
