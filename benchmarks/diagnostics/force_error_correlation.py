"""How long the EKF's force-estimate errors stay correlated: the measurement behind the robust
identification's evidence correlation time (``MuIdConfig.evidence_corr_time_s``, quoted in
docs/estimation.md and docs/parameter-provenance.md).

On the matched-model runs of ``python -m benchmarks mu_calibration`` (the truth's tyre and vehicle
are the estimator's; the envs' default identification), every normalised force component the
identification compares with its hypotheses is taken as the identification sees it: a wheel's
Fx / Fz while neither wheel of its axle is locked, an axle's pooled Fx / Fz while one of its wheels
is locked and the other axle's are not, the car's pooled Fx / Fz while both axles have a locked
wheel, and each axle's Fy / Fz while no wheel is locked (locked: the truth's slip above 0.9). Its
error against the truth over the calibration's scored samples (from 1 s after brake onset while both
speeds exceed 2 m/s; at least 40 samples) gives one series; its integrated autocorrelation time is
dt (1 + 2 sum_k rho_k), the sum over the lags up to the first non-positive autocorrelation
(the initial positive sequence) — the time per independent sample. Printed per component and
maneuver class, with the 90th percentile over every series (the value the default is set from).

    python -m benchmarks.diagnostics.force_error_correlation [--seed 0] [--runs 320] [--workers 2] [--json F]
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

COMPONENTS = ("wheel_fx", "axle_fx_pooled", "car_fx_pooled", "axle_fy")
MIN_SAMPLES = 40
LOCK_SLIP = 0.9


def integrated_autocorrelation_time(x: np.ndarray, dt: float, max_lag: int = 120) -> float | None:
    """dt (1 + 2 sum rho_k) over the initial positive sequence of the (demeaned) series' sample
    autocorrelation; None for a series shorter than MIN_SAMPLES or without variation."""
    n = len(x)
    if n < MIN_SAMPLES:
        return None
    x = np.asarray(x, dtype=float) - float(np.mean(x))
    if not float(np.std(x)) > 1e-9:
        return None
    c0 = float(np.dot(x, x)) / n
    acc = 0.0
    for k in range(1, min(max_lag, n // 3)):
        rk = float(np.dot(x[:n - k], x[k:])) / n / c0
        if rk <= 0.0:
            break
        acc += rk
    return dt * (1.0 + 2.0 * acc)


def run_series(k: int, seed: int) -> list[dict[str, Any]]:
    """Run k of the calibration grid (seed): [] unless matched; else one row per component series."""
    from friction_env import dynamics as D
    from friction_env.estimation import Estimator, MuIdConfig

    from .. import mu_calibration as M

    run = M.draw_run(k, seed)
    if run["mismatch"] != "none":
        return []
    df, log = M.simulate_run(run)
    est = Estimator(M.VEHICLE, "sti", "simulation", mu=MuIdConfig(weights="braking", **M.estimator_kw("after")))
    x0 = np.zeros(D.N_X)
    x0[D.X_VX] = run["v0_mps"]
    x0[D.X_W:D.X_W + 4] = run["v0_mps"] / est.vehicle.R_w_m
    r = est.run_log(log, x0_truth=x0)
    rows = np.minimum(np.searchsorted(df.t_s.to_numpy(), r.t_s.to_numpy() - 1e-9), len(df) - 1)
    tr = df.iloc[rows]
    t = r.t_s.to_numpy()
    scored = (t >= run["onset_s"] + 1.0) & (r.vx_hat_mps.to_numpy() >= 2.0) & (tr.vx_mps.to_numpy() >= 2.0)
    dt = float(np.median(np.diff(t)))
    W = D.WHEELS
    locked = [tr[f"slip_{w}"].to_numpy() > LOCK_SLIP for w in W]
    lf, lr = locked[0] | locked[1], locked[2] | locked[3]
    fz = [tr[f"Fz_{w}_N"].to_numpy() for w in W]
    err = [r[f"Fx_{w}_hat_N"].to_numpy() - tr[f"Fx_{w}_N"].to_numpy() for w in W]

    def pooled(ids: tuple[int, ...]) -> np.ndarray:
        return sum(err[i] for i in ids) / sum(fz[i] for i in ids)

    series: list[tuple[str, np.ndarray]] = []
    series.append(("car_fx_pooled", pooled((0, 1, 2, 3))[scored & lf & lr]))
    for ids, lk, other in (((0, 1), lf, lr), ((2, 3), lr, lf)):
        series.append(("axle_fx_pooled", pooled(ids)[scored & lk & ~other]))
        for i in ids:
            series.append(("wheel_fx", (err[i] / fz[i])[scored & ~lk]))
    for ax, (a, b) in (("f", (0, 1)), ("r", (2, 3))):
        e = (r[f"Fy_{ax}_hat_N"].to_numpy() - (tr[f"Fy_{W[a]}_N"] + tr[f"Fy_{W[b]}_N"]).to_numpy()) / (fz[a] + fz[b])
        series.append(("axle_fy", e[scored & ~(lf | lr)]))
    out = []
    for comp, e in series:
        tau = integrated_autocorrelation_time(e, dt)
        if tau is not None:
            out.append({"run": k, "maneuver": run["maneuver"], "component": comp, "iat_s": tau,
                        "error_std": float(np.std(e)), "n_samples": int(len(e))})
    return out


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    from .. import mu_calibration as M

    res: dict[str, Any] = {"n_series": len(rows)}
    if not rows:
        return res
    iat = np.array([r["iat_s"] for r in rows])
    res["iat_p50_s"] = float(np.median(iat))
    res["iat_p90_s"] = float(np.percentile(iat, 90))
    res["by_component"] = {}
    for comp in COMPONENTS:
        for man in ("all", *M.MANEUVERS):
            sel = [r for r in rows if r["component"] == comp and (man == "all" or r["maneuver"] == man)]
            if sel:
                v = np.array([r["iat_s"] for r in sel])
                res["by_component"][f"{comp}/{man}"] = {
                    "n_series": len(sel), "iat_p50_s": float(np.median(v)), "iat_p90_s": float(np.percentile(v, 90)),
                    "error_std_p50": float(np.median([r["error_std"] for r in sel]))}
    return res


def main(argv: list[str] | None = None) -> dict[str, Any]:
    from ..runner import positive_int_arg

    ap = argparse.ArgumentParser(prog="python -m benchmarks.diagnostics.force_error_correlation")
    ap.add_argument("--seed", type=int, default=0, help="the calibration grid's seed (default 0)")
    ap.add_argument("--runs", type=positive_int_arg("--runs"), default=320)
    ap.add_argument("--workers", type=positive_int_arg("--workers"), default=1)
    ap.add_argument("--json", default=None, help="write the result (with every series) here")
    a = ap.parse_args(argv)
    if a.workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(a.workers) as pool:
            parts = list(pool.map(run_series, range(a.runs), [a.seed] * a.runs))
    else:
        parts = [run_series(k, a.seed) for k in range(a.runs)]
    rows = [r for p in parts for r in p]
    res = summarise(rows)
    res.update(seed=a.seed, runs=a.runs)
    for key, s in res.get("by_component", {}).items():
        print(f"{key:24s} series {s['n_series']:4d}  IAT median {s['iat_p50_s']:.3f} s, p90 {s['iat_p90_s']:.3f} s; "
              f"error std median {s['error_std_p50']:.3f}")
    if rows:
        print(f"every series ({res['n_series']}): IAT median {res['iat_p50_s']:.3f} s, p90 {res['iat_p90_s']:.3f} s")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({**res, "series": rows}, fh, indent=1)
    return res


if __name__ == "__main__":
    main()
