"""``python -m benchmarks mu_tracking``: Figs. 2/3/8, Fig. 7 and a Fig. 10-style set, with the
report's fixed-P identification, our excitation-aware mode and the robust identification the envs
use (``ENV_MU_DEFAULTS``: interval mode, fine grid, library shapes) side by side."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.harness._common import machine, plots_dir, pyplot, write_json
from benchmarks.harness._est import metrics, plot_case, run_case
from benchmarks.harness.config import check_path, from_args, option


@dataclass(frozen=True)
class Config:
    """The EKF and friction identification against the truth (Figs. 2/3/8, 7, 10).

    ``json``: the result file, ``plots``: the figures' folder (None: neither is written)."""

    json: str | None = option(None, "--json")
    plots: str | None = option(None, "--plots")

    def __post_init__(self) -> None:
        check_path(self, "json", "plots")


REPORT = {
    "fig2": "each mu step followed 'nearly instantly'; converges to the two hypotheses around mu",
    "fig7": "slow convergence to within one hypothesis (0.05) of mu = 0.825",
    "fig10": "a-d: converge to the true mu except one case with slip < 0.04; worst 5 % settling 0.73 s; "
             "e-f: within 0.05 (one hypothesis)",
}


def cases() -> list[dict[str, Any]]:
    import friction_env as fe

    return [
        dict(case="fig2", figure="fig2", road=fe.FIG2_ROAD, tb=3000.0, steer=0.15, T=3.0, weights="braking"),
        dict(case="fig7", figure="fig7", road=fe.RandomConstantRoad(0.825, 0.025), tb=1500.0,
             steer=fe.ramp(0.0, 4.0, 0.0, 0.1), T=5.0, weights="combined"),
        dict(case="fig10a_brake_mu0.5", figure="fig10", road=0.5, tb=3500.0, steer=0.0, T=3.0, weights="braking"),
        dict(case="fig10b_brake_steer_mu0.3", figure="fig10", road=0.3, tb=2000.0, steer=0.05, T=3.0,
             weights="braking"),
        dict(case="fig10c_brake_mu0.85", figure="fig10", road=0.85, tb=5000.0, steer=0.0, T=3.0, weights="braking"),
        dict(case="fig10d_light_brake_mu0.7", figure="fig10", road=0.7, tb=1200.0, steer=0.0, T=3.0,
             weights="braking"),
        dict(case="fig10e_between_mu0.62", figure="fig10", road=0.62, tb=4500.0, steer=0.0, T=3.0, weights="braking"),
        dict(case="fig10f_between_mu0.43_steer", figure="fig10", road=0.43, tb=2500.0, steer=0.08, T=3.0,
             weights="combined"),
    ]


def run_experiment(cfg: Config) -> dict[str, Any]:
    import friction_env as fe
    from friction_env.estimation import ENV_MU_DEFAULTS, MuIdConfig

    plots = plots_dir(cfg)
    plt = pyplot() if plots is not None else None
    records = []
    for c in cases():
        truth = fe.simulate(road=c["road"], brake_torque_Nm=c["tb"], steer_rad=c["steer"], duration_s=c["T"], seed=0)
        for mode in ("fixed", "excitation", "robust", "robust_tyre"):
            if mode == "robust":  # the envs' default
                mu_cfg = MuIdConfig(weights=c["weights"], **ENV_MU_DEFAULTS)
            elif mode == "robust_tyre":  # the same, told that the tyre model is right (no curve-shape hypotheses)
                mu_cfg = MuIdConfig(weights=c["weights"], **{**ENV_MU_DEFAULTS, "shapes": "tyre"})
            else:  # the report's eqs. 4-7 (fixed P) and its excitation-aware variant
                mu_cfg = MuIdConfig.report(weights=c["weights"], mode=mode)
            df, tr = run_case(truth, {"mu": mu_cfg})
            rec = metrics(c["case"], df, tr, {"figure": c["figure"], "mode": mode, "weights": c["weights"]})
            records.append(rec)
            if plt is not None and mode == "fixed" and plots is not None:
                plot_case(plt, df, tr, f"{c['case']} (fixed P '{c['weights']}')", str(plots / f"mu_{c['case']}.png"))
    print(f"{'case':32s} {'mode':11s} {'mu':>5s} {'mu-hat':>6s} {'|err|':>6s} {'settle':>7s} {'corr_min':>8s} "
          f"{'max slip':>8s}")
    for r in records:
        print(f"{r['case']:32s} {r['mode']:11s} {r['mu_true_final']:5.3f} {r['mu_hat_final']:6.3f} "
              f"{r['abs_error_final']:6.3f} {r['settling_time_s']:7.2f} {r['force_corr_min']:8.3f} "
              f"{r['max_slip_true']:8.3f}")
    f10 = [r for r in records if r["figure"] == "fig10" and r["mode"] == "fixed"]
    st = [r["settling_time_s"] for r in f10 if np.isfinite(r["settling_time_s"])]
    summary = {
        "report": REPORT,
        "fig10_fixed_worst_settling_s": max(st) if st else None,
        "fig10_fixed_within_0.05": sum(r["abs_error_final"] <= 0.05 for r in f10),
        "fig10_cases": len(f10),
    }
    print("report:", REPORT)
    print(f"ours (fixed P): Fig. 10-style within 0.05 in {summary['fig10_fixed_within_0.05']}/{len(f10)} cases; "
          f"worst 5 % settling {summary['fig10_fixed_worst_settling_s']}")
    res = {"machine": machine(), "records": records, "summary": summary}
    write_json(cfg.json, res)
    return res


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("mu_tracking", help="Figs. 2/3/8, 7, 10: EKF and mu identification vs truth")
    p.add_argument("--json")
    p.add_argument("--plots")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """The command line's entry: :func:`run_experiment` with the config of ``args``."""
    return run_experiment(from_args(Config, args))
