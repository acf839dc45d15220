"""friction_env._jit.borrow: a view without reference counting, the same data and numbers."""

import numba as nb
import numpy as np
import pytest

import friction_env as fe
from friction_env._jit import borrow
from friction_env.physics import dynamics as D


@nb.njit
def _write_through(a, k, v):
    b = borrow(a)
    b[k] = v
    return b.shape[0], b[k], b.strides[0]


@nb.njit
def _row_view(a, i):
    b = borrow(a[i])
    s = 0.0
    for j in range(b.shape[0]):
        s += b[j]
    return s


def test_borrowed_view_shares_data_shape_and_strides():
    a = np.arange(6.0)
    n, v, st = _write_through(a, 2, 7.5)
    assert (n, v, st) == (6, 7.5, 8)
    assert a[2] == 7.5  # written through the view
    m = np.arange(12.0).reshape(3, 4)
    assert _row_view(m, 1) == 4 + 5 + 6 + 7


def test_borrow_refuses_a_non_array():
    @nb.njit
    def bad(x):
        return borrow(x)

    with pytest.raises(nb.core.errors.TypingError):
        bad(1.0)


def test_borrowed_truth_integration_equals_the_plain_rk4_loop():
    """Two routes: integrate (borrowed scratch, rk4_step_stable) against a Python loop over the
    compiled rk4_step_stable with ordinary arrays: the same trajectory bit for bit."""
    veh = fe.physics.params.get_vehicle("taurus-1990-sim")
    p = veh.to_array()
    tp = fe.physics.tires.get_tire("sti").to_array()
    x0 = np.zeros(D.N_X)
    x0[D.X_VX] = 20.0
    x0[D.X_W:D.X_W + 4] = 20.0 / veh.R_w_m
    n = 300
    U = np.zeros((n, D.N_U))
    U[:, D.U_T:D.U_T + 4] = 1500.0
    U[:, D.U_DELTA] = 0.03
    rb, rl, rr = np.zeros(0), np.array([0.5]), np.array([0.5])
    X_out = np.zeros((n + 1, D.N_X))
    D_out = np.zeros((n + 1, D.N_DIAG))
    car = D.CarModel(p, 0, tp, D.RoadModel(0, rb, rl, rr, 0.0))
    D.integrate(x0, U, 0.0, 1e-3, car, 0.0, X_out, D_out)
    x = x0.copy()
    k = [np.empty(D.N_X) for _ in range(5)]
    diag, dtmp = np.zeros(D.N_DIAG), np.zeros(D.N_DIAG)
    for i in range(n):
        np.testing.assert_array_equal(X_out[i], x)
        D.rk4_step_stable(x, U[i], i * 1e-3, 1e-3, car, D.RK4Scratch(*k, dtmp), diag)
    np.testing.assert_array_equal(X_out[n], x)
