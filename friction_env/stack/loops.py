"""Compiled multi-period loops over the stack's kernels (one call for several control periods).

``accel_periods`` holds an acceleration request and a steering angle for ``n`` control periods:
each period runs the accel controller (its slip cap from the mu the caller's observation mode
trusts) and the stack's step, exactly as ``VehicleStack.accel_request`` + ``VehicleStack.advance``
would — a highway-env simulation frame (0.2 s at 5 Hz) is 8 periods of 25 ms in one call.
"""

from __future__ import annotations

from .._jit import jit
from ..estimation.core import O_MU_HI90
from ..estimation.decision import MU_MIN
from ..physics import dynamics as D
from .actuators import accel_control_from_state
from .kernels import stack_step

#: where the slip cap's mu comes from: the estimator's 90 % upper bound, the true mean peak mu under
#: the wheels, or a fixed value
CAP_ESTIMATED, CAP_TRUE, CAP_FIXED = 0, 1, 2


@jit(fastmath=False)
def accel_periods(n, idx, a_req, steer, cap_mode, cap_value, ACC, MUCAP, ctrl_args, step_args):
    """n control periods for cars idx with the request a_req (N,) [m/s^2] and front steer (N,) [rad].
    ctrl_args: the stack's :class:`~friction_env.stack.actuators.AccelArgs`; step_args: its
    :class:`~friction_env.stack.kernels.StepArgs`."""
    true_fb, active, io, ap, cs = ctrl_args.true_fb, ctrl_args.active, ctrl_args.io, ctrl_args.ap, ctrl_args.cs
    sa = step_args
    OUT, DG, U = io.OUT, io.DG, io.U
    for _k in range(n):
        for ii in range(idx.shape[0]):
            c = idx[ii]
            ACC[c] = a_req[c]
            U[c, D.U_DELTA] = steer[c]
            if cap_mode == CAP_ESTIMATED:
                m = OUT[c, O_MU_HI90]
            elif cap_mode == CAP_TRUE:
                m = D.mean_mu(DG, c)
            else:
                m = cap_value
            MUCAP[c] = max(m, MU_MIN)
        accel_control_from_state(true_fb, active, ACC, MUCAP, io, ap, cs)
        stack_step(idx, sa.tr, sa.cars, sa.roads, sa.sn, sa.noise, sa.reaction, sa.fl, sa.timing, sa.model, sa.ws)
