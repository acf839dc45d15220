"""``python -m benchmarks robustness``: Figs. 11-12. Truth: the driver-only simulation car
with the Taurus STI tyre; estimation: the fully loaded car model and the P185/70R13 STI set
for identification, without and with a static load sensor."""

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
    """Tyre-model and load mismatch, the static load sensor (Figs. 11-12).

    ``json``: the result file, ``plots``: the figures' folder (None: neither is written)."""

    json: str | None = option(None, "--json")
    plots: str | None = option(None, "--plots")

    def __post_init__(self) -> None:
        check_path(self, "json", "plots")


REPORT = ("longitudinal forces tracked, lateral forces modestly biased; mu error up to 0.15 without a static "
          "load sensor, within one hypothesis (0.05) with it; worst case 0.10 quoted in the summary")


def run_experiment(cfg: Config) -> dict[str, Any]:
    import friction_env as fe
    from friction_env.physics.params import G_MPS2, TAURUS_1990_SIM_FULL_LOAD
    from friction_env.physics.sensors import SensorConfig

    truth = fe.simulate(road=fe.FIG2_ROAD, brake_torque_Nm=3000.0, steer_rad=0.15, duration_s=3.0)
    plots = plots_dir(cfg)
    plt = pyplot() if plots is not None else None
    from friction_env.estimation import ENV_MU_DEFAULTS, MuIdConfig

    report = MuIdConfig.report()  # the report's eqs. 4-7 (Figs. 11-12)
    variants: list[tuple[str, dict[str, Any], Any]] = [
        ("matched", {"mu": report}, "simulation"),
        ("mismatch_no_load_sensor", {"vehicle": TAURUS_1990_SIM_FULL_LOAD, "tire": "sti-p185-70r13", "mu": report},
         "simulation"),
        ("mismatch_static_load_sensor", {"vehicle": TAURUS_1990_SIM_FULL_LOAD, "tire": "sti-p185-70r13",
                                         "static_load_N": None, "mu": report}, SensorConfig(static_load_sensor=True)),
    ]

    # the same three with the robust identification the envs use (ENV_MU_DEFAULTS)
    robust = MuIdConfig(weights="braking", **ENV_MU_DEFAULTS)
    variants += [(f"{n}_robust", dict(kw, mu=robust), sens) for n, kw, sens in variants]
    records = []
    edges = [0.0, 0.5, 1.5, 2.25, 3.0]
    for name, kw, sens in variants:
        kw = dict(kw)
        if "static_load_N" in kw:
            # the sensor measures the true (driver-only) sprung load
            rng = np.random.default_rng(7)
            kw["static_load_N"] = fe.TAURUS_1990_SIM.mass_sprung_kg * G_MPS2 + 100.0 * rng.standard_normal()
        df, tr = run_case(truth, kw, sensors=sens)
        seg_err = []
        for a, b in zip(edges[:-1], edges[1:]):
            m = (df.t_s >= a + 0.5 * (b - a)) & (df.t_s < b)  # second half of each segment
            seg_err.append(float(np.max(np.abs(df.mu_hat[m] - tr.mu_fl[m]))))
        rec = metrics(name, df, tr, {"max_abs_error_settled_segments": max(seg_err), "segment_errors": seg_err})
        records.append(rec)
        if plt is not None and plots is not None:
            plot_case(plt, df, tr, f"robustness: {name}", str(plots / f"robustness_{name}.png"))
        print(f"{name:30s} final |err| {rec['abs_error_final']:.3f}  max |err| in settled halves of the segments "
              f"{max(seg_err):.3f}  force corr {', '.join(f'{k} {v:.2f}' for k, v in rec['force_corr'].items())}")
    print("report:", REPORT)
    res = {"machine": machine(), "records": records, "report": REPORT}
    write_json(cfg.json, res)
    return res


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robustness", help="Figs. 11-12: tyre-model and load mismatch, static load sensor")
    p.add_argument("--json")
    p.add_argument("--plots")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """The command line's entry: :func:`run_experiment` with the config of ``args``."""
    return run_experiment(from_args(Config, args))
