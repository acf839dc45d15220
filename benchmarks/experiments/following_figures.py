"""The figures of :mod:`benchmarks.experiments.following` (its ``plot``, also importable from there):
the CCRb wet-asphalt cell's car-0 series per obs mode and the summaries by agent, obs mode and
surface, written into the ``--plots`` folder."""

from __future__ import annotations

from typing import Any

import numpy as np

from benchmarks.harness._common import pyplot


def plot(out: dict[str, Any], folder) -> None:
    from benchmarks.experiments.following import OBS_MODES, SURFACES

    plt = pyplot()
    ser = out["ccrb_wet_series"]
    if ser:
        fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
        for m, s in ser.items():
            t = np.array(s["t_s"])
            ax[0].plot(t, s["gap_m"], label=m)
            ax[1].plot(t, s["ego_speed_mps"], label=f"ego ({m})")
            ax[2].plot(t, s["mu_obs"], label=m)
            ax[3].plot(t, s["brake_ratio"], label=m)
            ax[3].fill_between(t, s["brake_ratio_lo"], s["brake_ratio_hi"], alpha=0.2)
        s0 = next(iter(ser.values()))
        ax[1].plot(s0["t_s"], s0["lead_speed_mps"], "k--", label="lead")
        ax[2].plot(s0["t_s"], s0["mu_true"], "k--", label="true")
        ax[0].set_ylabel("gap [m]")
        ax[1].set_ylabel("speed [m/s]")
        ax[2].set_ylabel("mu in the obs")
        ax[3].set_ylabel("brake ratio (eq. 8)")
        ax[3].set_xlabel("t [s]")
        for a in ax:
            a.legend(fontsize=7)
        ax[0].set_title("CCRb 6 m/s^2, 12 m, wet asphalt: BrakeRatioLogic in three obs modes")
        fig.tight_layout()
        fig.savefig(folder / "following_ccrb_wet.png", dpi=110)
        plt.close(fig)
    rows = out["summary_agent_mode_surface"]
    agents = sorted({r["agent"] for r in rows})
    surfs = [s for s in SURFACES if any(r["surface"] == s for r in rows)]
    modes = [m for m in OBS_MODES if any(r["obs_mode"] == m for r in rows)]
    for metric, label, fname in (("collision_rate", "collision rate", "following_collision_rate.png"),
                                 ("mean_impact_speed_mps", "mean impact speed [m/s]", "following_impact_speed.png")):
        fig, axs = plt.subplots(1, len(agents), figsize=(4 * len(agents), 4), sharey=True, squeeze=False)
        for k, ag in enumerate(agents):
            ax = axs[0, k]
            w = 0.8 / max(len(modes), 1)
            for j, m in enumerate(modes):
                vals = [next((r[metric] for r in rows if r["agent"] == ag and r["obs_mode"] == m and r["surface"] == s),
                             np.nan) for s in surfs]
                ax.bar(np.arange(len(surfs)) + j * w, vals, w, label=m)
            ax.set_xticks(np.arange(len(surfs)) + 0.4 - w / 2)
            ax.set_xticklabels(surfs, rotation=45, fontsize=7)
            ax.set_title(ag)
            if k == 0:
                ax.set_ylabel(label)
                ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(folder / fname, dpi=110)
        plt.close(fig)
    if out["fig17b"]:
        fig, axs = plt.subplots(1, 2, figsize=(10, 4))
        for k, sc in enumerate(("fig17b_75", "fig17b_125")):
            ax = axs[k]
            for r in out["fig17b"]:
                if r["scenario"] != sc:
                    continue
                s = r["series"]
                ax.plot(s["t_s"], s["gap_m"], label=f"gap, {r['obs_mode']}")
            r0 = next(r for r in out["fig17b"] if r["scenario"] == sc)
            ax.set_title(f"{sc}: report br {r0['report_band'][0]:.2f}-{r0['report_band'][1]:.2f}, ours "
                         f"{r0['ours_band_hypothesis'][0]:.2f}-{r0['ours_band_hypothesis'][1]:.2f}", fontsize=8)
            ax.set_xlabel("t [s]")
            ax.set_ylabel("gap [m]")
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(folder / "following_fig17b.png", dpi=110)
        plt.close(fig)
