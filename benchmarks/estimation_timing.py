"""Time one estimator sample (EKF + 13 hypotheses) and one hour of 40 Hz log offline."""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def _peak_gflops() -> float:
    """This machine's measured peak: a 512x512 float64 matmul on one BLAS thread."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        threadpool_limits = None
    a = np.random.default_rng(0).normal(size=(512, 512))
    b = a.copy()

    def run() -> float:
        best = float("inf")
        for _ in range(5):
            t0 = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - t0)
        return 2 * 512**3 / best / 1e9

    if threadpool_limits is not None:
        with threadpool_limits(1):
            return run()
    return run()


def measure() -> dict[str, Any]:
    import friction_env as fe
    from friction_env.estimation import Estimator
    from friction_env.sensors import INPUT_NAMES, Z_NAMES, sensor_log

    truth = fe.simulate(road=fe.FIG2_ROAD, brake_torque_Nm=3000.0, steer_rad=0.15, duration_s=3.0)
    log = sensor_log(truth, "simulation", seed=0)
    est = Estimator()
    Z = log[list(Z_NAMES)].to_numpy()
    U = np.column_stack([log[list(INPUT_NAMES)].to_numpy(), np.zeros(len(log))])
    t = log.t_s.to_numpy()
    est.run_arrays(t, Z, U)  # compile
    best = float("inf")
    for _ in range(20):
        t0 = time.perf_counter()
        est.run_arrays(t, Z, U)
        best = min(best, time.perf_counter() - t0)
    us = best / (len(t) - 1) * 1e6
    # one hour at 40 Hz: the 3 s log tiled with continuous time
    reps = int(3600 / 3.0)
    n = len(t) - 1
    Zh = np.vstack([Z[0:1]] + [Z[1:]] * reps)
    Uh = np.vstack([U[0:1]] + [U[1:]] * reps)
    th = np.arange(len(Zh)) * 0.025
    t0 = time.perf_counter()
    est.run_arrays(th, Zh, Uh, chunk=20_000)
    hour_s = time.perf_counter() - t0
    peak = _peak_gflops()
    return {
        "estimator_us_per_sample": us,
        "estimator_samples": n,
        "report_flop_per_sample": 139_000,
        "report_flop_breakdown": "131 K EKF + 13 x 600 hypotheses",
        "machine_peak_gflops_1thread": peak,
        "report_flop_at_machine_peak_us": 139_000 / (peak * 1e9) * 1e6,
        "offline_one_hour_40hz_s": hour_s,
        "floor_estimator_us_per_sample": 40.0,
        "goal_estimator_us_per_sample": 12.0,
        "floor_offline_one_hour_s": 10.0,
    }
