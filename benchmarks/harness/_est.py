"""Shared helpers for the estimation benchmarks: truth + sensors + estimator, metrics, plots."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

WHEELS = ("fl", "fr", "rl", "rr")


def run_case(truth: pd.DataFrame, est_kwargs: dict[str, Any] | None = None, seed: int = 0,
             sensors: Any = "simulation") -> tuple[pd.DataFrame, pd.DataFrame]:
    from friction_env.estimation import Estimator
    from friction_env.physics.sensors import sensor_log

    log = sensor_log(truth, sensors, seed=seed)
    kw = dict(est_kwargs or {})
    kw.setdefault("sensors", sensors)
    est = Estimator(**kw)
    from friction_env.physics import dynamics as D

    x0 = np.zeros(D.N_X)
    x0[D.X_VX] = truth.vx_mps.iloc[0]
    x0[D.X_W:D.X_W + 4] = truth[[f"omega_{w}_radps" for w in WHEELS]].iloc[0].to_numpy()
    df = est.run_log(log, x0_truth=x0)  # report: "initialized with ... the true state"
    idx = np.searchsorted(truth.t_s.to_numpy(), df.t_s.to_numpy() - 1e-9)
    tr = truth.iloc[np.minimum(idx, len(truth) - 1)].reset_index(drop=True)
    return df, tr


def force_correlations(df: pd.DataFrame, tr: pd.DataFrame) -> dict[str, float]:
    pairs = {f"Fx_{w}": (df[f"Fx_{w}_hat_N"], tr[f"Fx_{w}_N"]) for w in WHEELS}
    pairs["Fy_f"] = (df.Fy_f_hat_N, tr.Fy_fl_N + tr.Fy_fr_N)
    pairs["Fy_r"] = (df.Fy_r_hat_N, tr.Fy_rl_N + tr.Fy_rr_N)
    out = {}
    for k, (a, b) in pairs.items():
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        out[k] = float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 0 and np.std(b) > 1e-9 else float("nan")
    return out


def settling_time(t: np.ndarray, y: np.ndarray, final: float, tol_frac: float = 0.05) -> float:
    """Earliest time after which |y - final| <= tol_frac * final for good."""
    bad = np.nonzero(np.abs(y - final) > tol_frac * abs(final))[0]
    if bad.size == 0:
        return float(t[0])
    k = bad[-1] + 1
    return float(t[k]) if k < len(t) else float("nan")


def metrics(case: str, df: pd.DataFrame, tr: pd.DataFrame, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    mu_true = float(tr.mu_fl.iloc[-1])
    mu_hat = float(df.mu_hat.iloc[-1])
    corr = force_correlations(df, tr)
    finite = [v for v in corr.values() if np.isfinite(v)]
    # settling to the true mu (5 %) measured from the last change of the true mu
    t = df.t_s.to_numpy()
    mu_t = tr.mu_fl.to_numpy()
    ch = np.nonzero(np.diff(mu_t) != 0)[0]
    k0 = ch[-1] + 1 if ch.size else 0
    st = settling_time(t[k0:], df.mu_hat.to_numpy()[k0:], mu_true) - t[k0]
    rec = {"case": case, "mu_true_final": mu_true, "mu_hat_final": mu_hat, "abs_error_final": abs(mu_hat - mu_true),
           "settling_time_s": st, "force_corr_min": min(finite) if finite else float("nan"),
           "force_corr": corr, "mu_std_final": float(df.mu_std.iloc[-1]),
           "max_slip_true": float(tr[[f"slip_{w}" for w in WHEELS]].abs().max().max()),
           "peak_ax_mps2": float(tr.ax_mps2.abs().max()), "peak_ay_mps2": float(tr.ay_mps2.abs().max()),
           "vx_error_max_mps": float(np.abs(df.vx_hat_mps - tr.vx_mps).max()),
           "nis_mean": float(np.nanmean(df.nis)), "diverged_any": bool(df.diverged.any())}
    if extra:
        rec.update(extra)
    return rec


def plot_case(plt: Any, df: pd.DataFrame, tr: pd.DataFrame, title: str, path: str, hyps: Any = None) -> None:
    fig, ax = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    t = df.t_s
    for k, w in enumerate(WHEELS):
        col = f"C{k}"
        ax[0, 0].plot(tr.t_s, tr[f"slip_{w}"], "-", color=col, lw=1)
        ax[0, 0].plot(t, df[f"slip_{w}_hat"], "--", color=col, lw=1)
        ax[1, 0].plot(tr.t_s, tr[f"Fx_{w}_N"], "-", color=col, lw=1, label=f"{w}")
        ax[1, 0].plot(t, df[f"Fx_{w}_hat_N"], "--", color=col, lw=1)
    ax[0, 0].set_ylabel("slip (solid true, dashed EKF)")
    ax[1, 0].set_ylabel("Fx [N]")
    ax[1, 0].legend(fontsize=7, ncol=4)
    ax[2, 0].plot(tr.t_s, tr.Fy_fl_N + tr.Fy_fr_N, "C0-", label="Fy_f true")
    ax[2, 0].plot(t, df.Fy_f_hat_N, "C0--", label="Fy_f EKF")
    ax[2, 0].plot(tr.t_s, tr.Fy_rl_N + tr.Fy_rr_N, "C1-", label="Fy_r true")
    ax[2, 0].plot(t, df.Fy_r_hat_N, "C1--", label="Fy_r EKF")
    ax[2, 0].legend(fontsize=7)
    ax[2, 0].set_ylabel("Fy per axle [N]")
    ax[0, 1].plot(tr.t_s, tr.r_radps, "k-", label="r true")
    ax[0, 1].plot(t, df.r_hat_radps, "k--", label="r EKF")
    ax[0, 1].plot(tr.t_s, tr.vy_mps, "C2-", label="vy true")
    ax[0, 1].plot(t, df.vy_hat_mps, "C2--", label="vy EKF")
    ax[0, 1].legend(fontsize=7)
    ax[1, 1].plot(tr.t_s, tr.mu_fl, "k-", label="mu true")
    ax[1, 1].plot(t, df.mu_hat, "r--", label="mu-hat")
    ax[1, 1].fill_between(t, df.mu_hat - df.mu_std, df.mu_hat + df.mu_std, color="r", alpha=0.2)
    ax[1, 1].set_ylim(0, 1.0)
    ax[1, 1].legend(fontsize=7)
    pcols = [c for c in df.columns if c.startswith("prob_mu_")]
    for c in pcols:
        ax[2, 1].plot(t, df[c], lw=1, label=c.replace("prob_mu_", ""))
    ax[2, 1].set_ylabel("Pr[mu_j | F]")
    ax[2, 1].legend(fontsize=6, ncol=4)
    for a in ax[2]:
        a.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
