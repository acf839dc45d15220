"""``python -m benchmarks decision_params``: Fig. 17 — stopping distance vs mu with bands,
its prediction error against simulated controlled (PID/ideal) stops, and the brake ratio for
55 mph closing on 30 mph at two gaps."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.harness._common import machine, plots_dir, pyplot, write_json
from benchmarks.harness.config import check_path, from_args, option


@dataclass(frozen=True)
class Config:
    """Stopping distance, its prediction error and the brake ratio (Fig. 17).

    ``json``: the result file, ``plots``: the figures' folder (None: neither is written)."""

    json: str | None = option(None, "--json")
    plots: str | None = option(None, "--plots")

    def __post_init__(self) -> None:
        check_path(self, "json", "plots")


MPH = 0.44704
REPORT = {"max_prediction_error_m": 0.93, "br_mu0.3_dx75": (0.77, 1.05), "br_mu0.3_large_gap": (0.46, 0.63)}


def run_experiment(cfg: Config) -> dict[str, Any]:
    from agents.slip_control import controlled_stop
    from friction_env.estimation import decision as dec

    mus = np.round(np.arange(0.2, 1.0001, 0.05), 3)
    speeds = [10.0, 15.0, 20.0, 25.0]
    curves = []
    for v in speeds:
        for mu in mus:
            b = dec.stopping_distance(v, float(mu))
            curves.append({"v0_mps": v, "mu": float(mu), "stopping_distance_m": b.value, "lo_m": b.lo, "hi_m": b.hi})
    stops = []
    v0 = 55 * MPH
    for mu in np.round(np.arange(0.3, 0.8501, 0.05), 3):
        sim = controlled_stop(float(mu), v0_mps=v0)
        pred = dec.stopping_distance(v0, float(mu)).value
        dist = float(sim["distance_x_m"])
        stops.append({"mu": float(mu), "v0_mps": v0, "simulated_m": dist, "predicted_m": pred, "error_m": pred - dist})
    max_err = max(abs(s["error_m"]) for s in stops)
    v_t = 30 * MPH
    br = {}
    for gap in (75.0, 125.0):
        b = dec.brake_ratio(v0, v_t, gap, 0.3)
        br[f"dx{int(gap)}"] = {"value": b.value, "lo": b.lo, "hi": b.hi}
    d_implied = {k: (v0**2 - v_t**2) / (2 * 75.0 * r) for k, r in (("mu0.25", 1.05), ("mu0.35", 0.77))}
    print(f"stopping-distance prediction vs simulated PID/ideal stops from 55 mph, mu 0.3-0.85: max |error| "
          f"{max_err:.2f} m (report: 0.93 m)")
    for s in stops:
        print(f"  mu {s['mu']:.2f}: simulated {s['simulated_m']:.2f} m, predicted {s['predicted_m']:.2f} m, "
              f"error {s['error_m']:+.2f} m")
    print(f"brake ratio 55 -> 30 mph at mu 0.3 +- 0.05: dx 75 m {br['dx75']['value']:.2f} "
          f"[{br['dx75']['lo']:.2f}, {br['dx75']['hi']:.2f}] (report 0.77-1.05); dx 125 m {br['dx125']['value']:.2f} "
          f"[{br['dx125']['lo']:.2f}, {br['dx125']['hi']:.2f}] (report 0.46-0.63, gap not stated; 125 m is the gap "
          f"that the report's two ranges imply)")
    res = {"machine": machine(), "stopping_distance_curves": curves, "controlled_stops": stops,
           "max_prediction_error_m": max_err, "brake_ratio_mu0.3": br, "report": REPORT,
           "report_implied_decel_mps2": d_implied}
    p = plots_dir(cfg)
    if p is not None:
        plt = pyplot()
        fig, ax = plt.subplots(1, 2, figsize=(12, 5))
        for v in speeds:
            c = [r for r in curves if r["v0_mps"] == v]
            m = [r["mu"] for r in c]
            ax[0].plot(m, [r["stopping_distance_m"] for r in c], "-", label=f"{v:.0f} m/s")
            ax[0].plot(m, [r["lo_m"] for r in c], "k:", lw=0.8)
            ax[0].plot(m, [r["hi_m"] for r in c], "k:", lw=0.8)
        ax[0].set_xlabel("mu")
        ax[0].set_ylabel("minimum stopping distance [m]")
        ax[0].legend()
        for gap in (75.0, 125.0):
            vals = [dec.brake_ratio(v0, v_t, gap, float(mu)) for mu in mus]
            ax[1].plot(mus, [b.value for b in vals], "-", label=f"dx {gap:.0f} m")
            ax[1].fill_between(mus, [b.lo for b in vals], [b.hi for b in vals], alpha=0.2)
        ax[1].axhline(1.0, color="k", lw=0.8)
        ax[1].set_xlabel("mu")
        ax[1].set_ylabel("brake ratio (55 -> 30 mph)")
        ax[1].legend()
        fig.suptitle("Fig. 17: decision parameters from mu (bands: mu +- 0.05)")
        fig.tight_layout()
        out = p / "fig17_decision_params.png"
        fig.savefig(out, dpi=100)
        plt.close(fig)
        res["figures"] = [str(out)]
    write_json(cfg.json, res)
    return res


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("decision_params", help="Fig. 17: stopping distance, prediction error, brake ratio")
    p.add_argument("--json")
    p.add_argument("--plots")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """The command line's entry: :func:`run_experiment` with the config of ``args``."""
    return run_experiment(from_args(Config, args))
