"""How long the identification's evidence stays correlated: the measurement behind the robust
identification's evidence correlation time (``MuIdConfig.evidence_corr_time_s``, quoted in
docs/estimation.md and docs/parameter-provenance.md).

The robust identification weights each sample's log-likelihood by min(dt / tau, 1): tau is the time
per independent sample of the evidence. Measured on the matched-model runs of ``python -m benchmarks
mu_calibration`` (the truth's tyre and vehicle are the estimator's; the envs' default
identification), over the calibration's scored samples (from 1 s after brake onset while both speeds
exceed 2 m/s; for the evidence, those on which the mismatch flag is down):

* **the evidence** (the value tau is set from): the identification's own untempered per-sample
  log-likelihood difference between the two grid hypotheses around the true mu (the configured
  tyre's curve family, the truth's), every component with its weight, pooled and interval terms as
  the identification computes them. Its integrated autocorrelation time, dt (1 + 2 sum_k rho_k)
  over the lags up to the first non-positive autocorrelation (the initial positive sequence; the
  series demeaned: the mean is the signal), is taken per run; the runs are combined weighted by
  their evidence variance (n_r var_r), which makes the summed evidence's variance right:
  Var(sum d) = sum_r n_r var_r tau_r / dt. A 90 % bootstrap interval over the runs is printed.
* **the force-estimate errors** (descriptive): each normalised force component's error against the
  truth — a wheel's Fx / Fz while neither wheel of its axle is locked, an axle's pooled Fx / Fz
  while one of its wheels is locked and the other axle's are not, the car's pooled Fx / Fz while
  both axles have a locked wheel, each axle's Fy / Fz while no wheel is locked (locked: the truth's
  slip above 0.9) — with the same autocorrelation time per series.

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


def simulate_matched(k: int, seed: int) -> tuple[dict[str, Any], Any, Any] | None:
    """Run k of the calibration grid (seed) simulated — (run, truth frame, sensor log) — or None
    unless it is a matched-model run."""
    from benchmarks.experiments import mu_calibration as M

    run = M.draw_run(k, seed)
    if run["mismatch"] != "none":
        return None
    df, log = M.simulate_run(run)
    return run, df, log


def run_series(run: dict[str, Any], df: Any, log: Any) -> list[dict[str, Any]]:
    """One row per force-error component series of a simulated matched run (module docstring)."""
    from benchmarks.experiments import mu_calibration as M
    from friction_env.physics import dynamics as D

    est, x0 = M.run_estimator(run, M.estimator_kw("after"))
    r = est.run_log(log, x0_truth=x0)
    rows = np.minimum(np.searchsorted(df.t_s.to_numpy(), r.t_s.to_numpy() - 1e-9), len(df) - 1)
    tr = df.iloc[rows]
    t = r.t_s.to_numpy()
    scored = M.scored_samples(run, t, r.vx_hat_mps.to_numpy(), tr.vx_mps.to_numpy())
    dt = float(np.median(np.diff(t)))
    W = D.WHEELS
    locked = [tr[f"slip_{w}"].to_numpy() > LOCK_SLIP for w in W]
    lf, lr = locked[0] | locked[1], locked[2] | locked[3]
    fz = [tr[f"Fz_{w}_N"].to_numpy() for w in W]
    err = [r[f"Fx_{w}_hat_N"].to_numpy() - tr[f"Fx_{w}_N"].to_numpy() for w in W]

    def pooled(ids: tuple[int, ...]) -> np.ndarray:
        return np.asarray(sum(err[i] for i in ids) / sum(fz[i] for i in ids))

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
            out.append({"run": run["run"], "maneuver": run["maneuver"], "component": comp, "iat_s": tau,
                        "error_std": float(np.std(e)), "n_samples": int(len(e))})
    return out


def run_evidence(run: dict[str, Any], df: Any, log: Any) -> dict[str, Any] | None:
    """The evidence series' length, variance and integrated autocorrelation time of a simulated
    matched run (module docstring); None when too short to say."""
    from benchmarks.experiments import mu_calibration as M
    from friction_env.estimation.estimator import log_arrays

    t, Z, valid, Uin = log_arrays(log)
    dt = float(np.median(np.diff(t)))
    # tempering off (tau = dt): the log-likelihood rows do not depend on the posterior, so this
    # records the default's untempered evidence sample by sample
    est, x0 = M.run_estimator(run, {**M.estimator_kw("after"), "evidence_corr_time_s": dt})
    est.reset(z0=Z[0], u0=Uin[0], x0_truth=x0)
    hyps = np.asarray(est.hypotheses)
    j = int(np.clip(np.searchsorted(hyps, float(run["road"]), side="right") - 1, 0, len(hyps) - 2))
    loglik = est._ws[9]  # the update's log-likelihood rows (shape-major; the tyre's family first)
    n = len(t) - 1
    d, vx_hat, ok = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
    for i in range(1, len(t)):
        o = est.step(Z[i], Uin[i], valid[i], dt_s=float(t[i] - t[i - 1]))
        d[i - 1] = loglik[j + 1] - loglik[j]
        vx_hat[i - 1] = o.state[0]
        # below min_speed_mps no update writes the log-likelihood rows; a flagged sample is not used
        ok[i - 1] = o.state[0] >= est.mu.min_speed_mps and not o.mismatch
    rows = np.minimum(np.searchsorted(df.t_s.to_numpy(), t[1:] - 1e-9), len(df) - 1)
    x = d[ok & M.scored_samples(run, t[1:], vx_hat, df.vx_mps.to_numpy()[rows])]
    tau = integrated_autocorrelation_time(x, dt, max_lag=400)
    if tau is None:
        return None
    return {"run": run["run"], "maneuver": run["maneuver"], "n_samples": int(len(x)), "variance": float(np.var(x)),
            "iat_s": tau, "hypotheses": [float(hyps[j]), float(hyps[j + 1])], "mu": float(run["road"])}


def measure_run(k: int, seed: int) -> tuple[list[dict[str, Any]], dict[str, Any] | None]:
    """Run k of the calibration grid (seed), simulated once: (its force-error series rows, its
    evidence row); ([], None) unless matched."""
    sim = simulate_matched(k, seed)
    if sim is None:
        return [], None
    return run_series(*sim), run_evidence(*sim)


def evidence_tau(rows: list[dict[str, Any]], n_boot: int = 2000) -> dict[str, float]:
    """The runs' autocorrelation times weighted by their evidence variance (n var), with a 90 %
    bootstrap interval over the runs (n_boot resamples; none when 0)."""
    w = np.array([r["n_samples"] * r["variance"] for r in rows])
    tau = np.array([r["iat_s"] for r in rows])
    point = float((w * tau).sum() / w.sum())
    out = {"tau_s": point, "n_runs": len(rows), "iat_p50_s": float(np.median(tau))}
    if n_boot <= 0:
        return out
    rng = np.random.default_rng(0)
    boot = []
    for _ in range(n_boot):
        k = rng.integers(0, len(rows), len(rows))
        boot.append(float((w[k] * tau[k]).sum() / w[k].sum()))
    lo, hi = np.percentile(boot, [5, 95])
    return {**out, "tau_lo90_s": float(lo), "tau_hi90_s": float(hi)}


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    from benchmarks.experiments import mu_calibration as M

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
    from benchmarks.experiments.mu_calibration import MANEUVERS
    from benchmarks.harness.runner import positive_int_arg

    ap = argparse.ArgumentParser(prog="python -m benchmarks.diagnostics.force_error_correlation")
    ap.add_argument("--seed", type=int, default=0, help="the calibration grid's seed (default 0)")
    ap.add_argument("--runs", type=positive_int_arg("--runs"), default=320)
    ap.add_argument("--workers", type=positive_int_arg("--workers"), default=1)
    ap.add_argument("--json", default=None, help="write the result (with every series) here")
    a = ap.parse_args(argv)
    if a.workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(a.workers) as pool:
            measured = list(pool.map(measure_run, range(a.runs), [a.seed] * a.runs))
    else:
        measured = [measure_run(k, a.seed) for k in range(a.runs)]
    parts = [m[0] for m in measured]
    ev = [m[1] for m in measured]
    rows = [r for p in parts for r in p]
    ev_rows = [r for r in ev if r is not None]
    res = summarise(rows)
    res.update(seed=a.seed, runs=a.runs)
    for key, s in res.get("by_component", {}).items():
        print(f"force error {key:24s} series {s['n_series']:4d}  IAT median {s['iat_p50_s']:.3f} s, "
              f"p90 {s['iat_p90_s']:.3f} s; error std median {s['error_std_p50']:.3f}")
    if rows:
        print(f"force errors, every series ({res['n_series']}): IAT median {res['iat_p50_s']:.3f} s, "
              f"p90 {res['iat_p90_s']:.3f} s")
    if ev_rows:
        e = evidence_tau(ev_rows)
        res["evidence"] = e
        by = {}
        for man in MANEUVERS:
            sel = [r for r in ev_rows if r["maneuver"] == man]
            if sel:
                w_all = sum(r["n_samples"] * r["variance"] for r in ev_rows)
                by[man] = {**evidence_tau(sel, n_boot=0),
                           "evidence_share": sum(r["n_samples"] * r["variance"] for r in sel) / w_all}
        res["evidence_by_maneuver"] = by
        for man, b in by.items():
            print(f"evidence {man:9s} runs {b['n_runs']:3d}: weighted IAT {b['tau_s']:.3f} s "
                  f"(median {b['iat_p50_s']:.3f} s), share of the evidence variance {b['evidence_share']:.2f}")
        print(f"evidence correlation time (matched runs, weighted by evidence variance): {e['tau_s']:.3f} s, "
              f"90 % bootstrap {e['tau_lo90_s']:.3f}-{e['tau_hi90_s']:.3f} s over {e['n_runs']} runs")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({**res, "series": rows, "evidence_runs": ev_rows}, fh, indent=1)
    return res


if __name__ == "__main__":
    main()
