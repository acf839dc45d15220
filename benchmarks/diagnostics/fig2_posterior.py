"""The Fig. 2 run with the envs' default identification: the final joint (mu, shape) posterior and
the locked front axle's estimated vs true normalised force over the last road segment (quoted in
docs/estimation.md, "The report's cases with the robust identification").

    python -m benchmarks.diagnostics.fig2_posterior
"""

from __future__ import annotations

import numpy as np


def main() -> dict:
    import friction_env as fe
    from benchmarks.harness._est import run_case
    from friction_env.estimation import ENV_MU_DEFAULTS, Estimator, MuIdConfig
    from friction_env.estimation import core as C
    from friction_env.physics import dynamics as D
    from friction_env.physics.sensors import sensor_log

    truth = fe.simulate(road=fe.FIG2_ROAD, brake_torque_Nm=3000.0, steer_rad=0.15, duration_s=3.0, seed=0)
    cfg = MuIdConfig(weights="braking", **ENV_MU_DEFAULTS)
    est = Estimator(mu=cfg, sensors="simulation")
    x0 = np.zeros(D.N_X)
    x0[D.X_VX] = truth.vx_mps.iloc[0]
    x0[D.X_W:D.X_W + 4] = truth[[f"omega_{w}_radps" for w in D.WHEELS]].iloc[0].to_numpy()
    est.run_log(sensor_log(truth, "simulation", seed=0), x0_truth=x0)
    J, S = len(est.hypotheses), est.n_shapes
    joint = est.health[C.N_HEALTH:C.N_HEALTH + J * S].reshape(S, J)
    df, tr = run_case(truth, {"mu": cfg})
    m = (df.t_s >= 2.35).to_numpy()
    zf = (tr.Fz_fl_N + tr.Fz_fr_N)[m]
    out = {
        "mu_hat_final": float(df.mu_hat.iloc[-1]),
        "shape_marginal": joint.sum(axis=1).round(3).tolist(),
        "mu_marginal": {f"{h:.2f}": round(float(p), 3) for h, p in zip(est.hypotheses, joint.sum(axis=0)) if p > 1e-3},
        "front_axle_fx_over_fz_est_mean": float(((df.Fx_fl_hat_N + df.Fx_fr_hat_N)[m] / zf).mean()),
        "front_axle_fx_over_fz_true_mean": float(((tr.Fx_fl_N + tr.Fx_fr_N)[m] / zf).mean()),
        "front_axle_fx_over_fz_est_final": float(((df.Fx_fl_hat_N + df.Fx_fr_hat_N)
                                                  / (tr.Fz_fl_N + tr.Fz_fr_N)).iloc[-1]),
    }
    for k, v in out.items():
        print(f"{k}: {v}")
    return out


if __name__ == "__main__":
    main()
