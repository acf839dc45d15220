"""The compiled sensor noise generator against a pure-Python SplitMix64, and its moments."""

import math

import numpy as np
import pytest

from friction_env.physics import sensor_core as SC

M64 = (1 << 64) - 1


def _mix(z):
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M64
    return z ^ (z >> 31)


def test_uniforms_equal_a_pure_python_splitmix64():
    st = np.array([SC.stream_state(42, SC.STREAM_MEASURE)], dtype=np.uint64)
    s = int(st[0])
    ref = []
    for _ in range(50):
        s = (s + 0x9E3779B97F4A7C15) & M64
        ref.append(((_mix(s) >> 11) + 0.5) / 2**53)
    got = [SC.next_uniform(st, 0) for _ in range(50)]
    assert got == ref  # bit for bit


def test_normal_pairs_are_box_muller_of_consecutive_uniforms():
    st = np.array([SC.stream_state(3, 1)], dtype=np.uint64)
    st2 = st.copy()
    u1, u2 = SC.next_uniform(st2, 0), SC.next_uniform(st2, 0)
    n0, n1 = SC.next_normal_pair(st, 0)
    r = math.sqrt(-2 * math.log(u1))
    assert n0 == pytest.approx(r * math.cos(2 * math.pi * u2), rel=1e-12)
    assert n1 == pytest.approx(r * math.sin(2 * math.pi * u2), rel=1e-12)


def test_normal_moments_and_stream_independence():
    st = np.array([SC.stream_state(7, SC.STREAM_MEASURE), SC.stream_state(8, SC.STREAM_MEASURE)], dtype=np.uint64)
    x = np.array([SC.next_normal_pair(st, 0) for _ in range(100_000)]).ravel()
    y = np.array([SC.next_normal_pair(st, 1) for _ in range(100_000)]).ravel()
    for v in (x, y):
        assert abs(v.mean()) < 0.01 and abs(v.std() - 1.0) < 0.01
        assert abs(np.mean(np.abs(v) < 1.959964) - 0.95) < 0.003
    assert abs(np.corrcoef(x, y)[0, 1]) < 0.01
    assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 0.01


def test_seeds_and_tags_give_distinct_streams_and_bad_seeds_are_refused():
    a = SC.stream_state(1, SC.STREAM_MEASURE)
    assert a != SC.stream_state(2, SC.STREAM_MEASURE) and a != SC.stream_state(1, SC.STREAM_STATIC_LOAD)
    with pytest.raises(ValueError, match="seed"):
        SC.stream_state(-1, 0)
