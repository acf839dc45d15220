"""The report's matched-model tracking cases (``python -m benchmarks mu_tracking``) over many
sensor-noise seeds: ``mu_tracking`` runs each case on seed 0 only, and its final error is one draw.
Per case and identification (the report's fixed P; ``robust``, the envs' default): the final
|mu_hat - mu| over the seeds (mean, median, max), and the number of seeds on which the robust
identification ends no worse than the fixed P by more than ``--tolerance`` (issue #9's
"matched-model cases no worse than today by more than 0.01 in final error", seed by seed). Quoted
in docs/estimation.md.

    python -m benchmarks.diagnostics.tracking_seeds --seeds 20 --json out/tracking_seeds.json
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.diagnostics.tracking_seeds")
    ap.add_argument("--seeds", type=int, default=20, help="sensor-noise seeds 0 .. N-1 (default 20)")
    ap.add_argument("--tolerance", type=float, default=0.01, help="allowed excess final error (default 0.01)")
    ap.add_argument("--cases", nargs="*", default=None, help="case names of mu_tracking (default: all)")
    ap.add_argument("--json", default=None, help="write the result here")
    a = ap.parse_args(argv)
    if a.seeds < 1:
        ap.error(f"--seeds = {a.seeds}: at least 1")
    if not a.tolerance >= 0.0:
        ap.error(f"--tolerance = {a.tolerance}: must be >= 0")
    import friction_env as fe
    from benchmarks.experiments.mu_tracking import cases
    from benchmarks.harness._est import metrics, run_case
    from friction_env.estimation import ENV_MU_DEFAULTS, MuIdConfig

    all_cases = cases()
    names = [c["case"] for c in all_cases]
    for n in a.cases or []:
        if n not in names:
            ap.error(f"--cases: {n!r} is not a mu_tracking case; allowed: {names}")
    out: dict[str, Any] = {"seeds": a.seeds, "tolerance": a.tolerance, "cases": {}}
    for c in all_cases:
        if a.cases and c["case"] not in a.cases:
            continue
        truth = fe.simulate(road=c["road"], brake_torque_Nm=c["tb"], steer_rad=c["steer"], duration_s=c["T"], seed=0)
        err: dict[str, list[float]] = {"fixed": [], "robust": []}
        for seed in range(a.seeds):
            for mode in err:
                cfg = (MuIdConfig(weights=c["weights"], **ENV_MU_DEFAULTS) if mode == "robust"
                       else MuIdConfig.report(weights=c["weights"], mode="fixed"))
                df, tr = run_case(truth, {"mu": cfg}, seed=seed)
                err[mode].append(float(metrics(c["case"], df, tr)["abs_error_final"]))
        f, r = np.array(err["fixed"]), np.array(err["robust"])
        rec: dict[str, Any] = {f"{m}_{k}": float(fn(v)) for m, v in (("fixed", f), ("robust", r))
               for k, fn in (("mean", np.mean), ("median", np.median), ("max", np.max))}
        rec["robust_within_tolerance_seeds"] = int((r <= f + a.tolerance).sum())
        rec["errors"] = err
        out["cases"][c["case"]] = rec
        print(f"{c['case']:30s} final |error| fixed P mean {rec['fixed_mean']:.4f} (max {rec['fixed_max']:.4f}); "
              f"robust mean {rec['robust_mean']:.4f}, median {rec['robust_median']:.4f}, max {rec['robust_max']:.4f}; "
              f"robust <= fixed + {a.tolerance:g} on {rec['robust_within_tolerance_seeds']}/{a.seeds} seeds")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    main()
