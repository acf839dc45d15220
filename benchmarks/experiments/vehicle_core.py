"""``python -m benchmarks vehicle_core``: the Fig. 2 maneuver on the truth model (wheel lock
per friction segment) with figures, and the locked-wheel stop from 55 mph."""

from __future__ import annotations

import argparse
import pathlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.harness._common import machine, plots_dir, pyplot, write_json
from benchmarks.harness.config import check_path, from_args, option


@dataclass(frozen=True)
class Config:
    """The Fig. 2 maneuver on the truth model.

    ``json``: the result file, ``plots``: the figures' folder (None: neither is written)."""

    json: str | None = option(None, "--json")
    plots: str | None = option(None, "--plots")

    def __post_init__(self) -> None:
        check_path(self, "json", "plots")


WHEELS = ("fl", "fr", "rl", "rr")


def fig2_truth() -> tuple[Any, list[dict[str, Any]]]:
    import friction_env as fe

    df = fe.simulate(road=fe.FIG2_ROAD, brake_torque_Nm=3000.0, steer_rad=0.15, duration_s=3.0)
    edges = [0.0, *fe.FIG2_ROAD.breaks_s, 3.0]
    segs = []
    for k, mu in enumerate(fe.FIG2_ROAD.mu):
        m = (df.t_s >= edges[k]) & (df.t_s < edges[k + 1])
        rec: dict[str, Any] = {"segment": k, "t0_s": edges[k], "t1_s": edges[k + 1], "mu": mu}
        for w in WHEELS:
            s = df[f"slip_{w}"][m].to_numpy()
            t = df.t_s[m].to_numpy()
            rec[f"max_slip_{w}"] = float(s.max())
            locked = np.nonzero(s > 0.99)[0]
            rec[f"lock_time_{w}_s"] = float(t[locked[0]]) if locked.size else None
        rec["all_four_lock"] = all(rec[f"lock_time_{w}_s"] is not None for w in WHEELS)
        segs.append(rec)
    return df, segs


def plot_fig2(df, plots: pathlib.Path) -> list[str]:
    plt = pyplot()
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for w in WHEELS:
        ax[0].plot(df.t_s, df[f"slip_{w}"], label=w)
        ax[1].plot(df.t_s, df[f"Fx_{w}_N"], label=w)
        ax[2].plot(df.t_s, df[f"Fz_{w}_N"], label=w)
    ax[0].set_ylabel("slip [-]")
    ax[1].set_ylabel("Fx [N]")
    ax[2].set_ylabel("Fz [N]")
    ax[3].plot(df.t_s, df.mu_fl, "k", label="mu (road)")
    ax3b = ax[3].twinx()
    ax3b.plot(df.t_s, df.r_radps, "C1", label="r")
    ax[3].set_ylabel("mu [-]")
    ax3b.set_ylabel("yaw rate [rad/s]")
    ax[3].set_xlabel("t [s]")
    for a in ax[:3]:
        a.legend(ncol=4, fontsize=8)
    fig.suptitle("Fig. 2 maneuver on the truth model: Tb = 3000 N m, steer 0.15 rad, four-step mu road")
    fig.tight_layout()
    out = plots / "fig2_truth.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return [str(out)]


def run_experiment(cfg: Config) -> dict[str, Any]:
    df, segs = fig2_truth()
    res: dict[str, Any] = {"machine": machine(), "fig2_segments": segs}
    for s in segs:
        locks = ", ".join(f"{w} {s[f'lock_time_{w}_s']:.3f} s" if s[f"lock_time_{w}_s"] is not None
                          else f"{w} max slip {s[f'max_slip_{w}']:.2f}" for w in WHEELS)
        print(f"Fig. 2 segment {s['segment']} (mu {s['mu']}, {s['t0_s']}-{s['t1_s']} s): {locks}")
    print("report: 'all four wheels lock' on the mu = 0.3 parts")
    p = plots_dir(cfg)
    if p is not None:
        res["figures"] = plot_fig2(df, p)
    write_json(cfg.json, res)
    return res


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("vehicle_core", help="Fig. 2 maneuver on the truth model")
    p.add_argument("--json")
    p.add_argument("--plots")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """The command line's entry: :func:`run_experiment` with the config of ``args``."""
    return run_experiment(from_args(Config, args))
