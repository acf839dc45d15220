"""Offline processing of a recorded log (the report's Stage 2).

    python -m friction_env.estimate LOG.csv --vehicle NAME_OR_FILE --out OUT.csv

Input columns (SI units; see docs/estimation.md): ``t_s, r_radps, p_radps, omega_fl_radps,
omega_fr_radps, omega_rl_radps, omega_rr_radps, ax_mps2, ay_mps2, delta_f_rad, T_fl_Nm,
T_fr_Nm, T_rl_Nm, T_rr_Nm``; optional ``drive_torque_Nm``, ``valid_omega_<w>`` (0/1) and
``static_load_N``.

Bad logs: a missing column, non-increasing time, NaN in ``t_s`` or an input column, and
wheel speeds or rates whose range says "wrong units" raise :class:`LogError` naming the column
and the row. Handled, and reported on stderr: a NaN in a measured channel (that channel is not
used at that sample) and a gap in time longer than 1.5 sample times (the EKF propagates without
update across it). The same compiled estimator step as the envs processes every sample.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np
import pandas as pd

from ._validate import ConfigError
from .dynamics import WHEELS
from .estimation.estimator import ENV_MU_DEFAULTS, Estimator, MuIdConfig, log_arrays, results_frame
from .sensors import INPUT_NAMES, Z_NAMES

REQUIRED = ("t_s",) + Z_NAMES + INPUT_NAMES
MAX_WHEEL_SPEED_RADPS = 350.0  # 112 m/s at R_w = 0.32 m: anything above is not rad/s
MAX_RATE_RADPS = 3.0  # yaw or roll rate above ~170 deg/s: deg/s mistaken for rad/s
MAX_ACCEL_MPS2 = 30.0  # ~3 g: probably g-units mixed up or a broken channel
CHUNK = 20_000
#: (columns, limit, unit, hint): a value above the limit means the column is in the wrong units
UNIT_CHECKS = (
    (tuple(f"omega_{w}_radps" for w in WHEELS), MAX_WHEEL_SPEED_RADPS, "rad/s",
     "wheel speeds must be in rad/s (rpm? divide by 9.549)"),
    (("r_radps", "p_radps"), MAX_RATE_RADPS, "rad/s", "rates must be in rad/s (deg/s? multiply by 0.01745)"),
    (("ax_mps2", "ay_mps2"), MAX_ACCEL_MPS2, "m/s^2", "accelerations must be in m/s^2"),
)


class LogError(ConfigError):
    """A recorded log cannot be processed; the message names the column and the row."""


def validate_log(log: pd.DataFrame) -> dict[str, object]:
    """Check a log; raise LogError or return notes on handled irregularities."""
    for c in REQUIRED:
        if c not in log.columns:
            raise LogError(f"log is missing required column {c!r}; required: {list(REQUIRED)}")
    notes: dict[str, object] = {}
    t = log["t_s"].to_numpy(dtype=float)
    for c in ("t_s",) + INPUT_NAMES + (("drive_torque_Nm",) if "drive_torque_Nm" in log.columns else ()):
        a = log[c].to_numpy(dtype=float)
        bad = ~np.isfinite(a)
        if bad.any():
            raise LogError(f"column {c!r} has a non-finite value at row {int(np.argmax(bad))} (data row, 0-based)")
    d = np.diff(t)
    if len(t) < 2:
        raise LogError("log needs at least 2 rows")
    if np.any(d <= 0):
        k = int(np.argmax(d <= 0)) + 1
        raise LogError(f"column 't_s' must be strictly increasing; row {k} has t = {t[k]:g} <= {t[k-1]:g}")
    for cols, limit, unit, hint in UNIT_CHECKS:
        for c in cols:
            a = np.abs(log[c].to_numpy(dtype=float))
            big = a > limit  # NaN compares False: NaN samples are handled below, not here
            if big.any():
                k = int(np.argmax(big))
                raise LogError(f"column {c!r} row {k}: {a[k]:g} exceeds {limit:g} {unit}; {hint}")
    nan_z = {c: int(np.sum(~np.isfinite(log[c].to_numpy(dtype=float)))) for c in Z_NAMES}
    notes["nan_samples_per_channel"] = {c: n for c, n in nan_z.items() if n}
    dt = float(np.median(d))
    notes["sample_dt_s"] = dt
    gaps = np.nonzero(d > 1.5 * dt)[0]
    notes["gaps"] = [(int(k + 1), float(d[k])) for k in gaps]
    return notes


def process_log(log: pd.DataFrame, estimator: Estimator, progress: bool = False) -> pd.DataFrame:
    """Estimates for a validated log, in chunks (with an optional progress bar)."""
    notes = validate_log(log)
    t, Z, valid, Uin = log_arrays(log)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(t), unit="sample", desc="estimating", file=sys.stderr)
    res = estimator.run_arrays(t, Z, Uin, valid, progress=bar, chunk=CHUNK,
                               sample_dt_s=float(notes["sample_dt_s"]))  # type: ignore[arg-type]
    if bar is not None:
        bar.close()
    out = results_frame(res, estimator.hypotheses)
    out.attrs["notes"] = notes
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m friction_env.estimate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log", help="input CSV")
    ap.add_argument("--vehicle", default="taurus-1990-sim", help="registered vehicle name or .toml/.json file")
    ap.add_argument("--out", required=True, help="output CSV")
    ap.add_argument("--tire", default="sti")
    ap.add_argument("--sensors", default="simulation", help="sensor preset whose Table 4 variances form R")
    ap.add_argument("--weights", default="braking", help="P preset (braking, steering, combined)")
    ap.add_argument("--mode", default=None, choices=["fixed", "excitation", "interval"],
                    help="identification mode (default: fixed; with --robust the envs' interval mode)")
    ap.add_argument("--bad-wheel", action="append", default=[], choices=list(WHEELS),
                    help="leave this wheel out of mu identification (repeatable)")
    ap.add_argument("--robust", action="store_true",
                    help="the envs' robust identification (observability-aware, mismatch widening, free-rolling "
                         "speed reference; interval mode, fine grid, library shapes unless --mode / --hypotheses / "
                         "--shapes say otherwise); the mismatch flag, fit figure and 90 %% interval are written "
                         "either way")
    ap.add_argument("--hypotheses", default=None, choices=["report", "field", "wide", "fine"],
                    help="hypothesis grid preset (default: the report's for the vehicle; with --robust fine)")
    ap.add_argument("--shapes", default=None, choices=["tyre", "library"],
                    help="curve families of the hypotheses (default: tyre; with --robust library)")
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(argv)
    try:
        log = pd.read_csv(a.log)
        static = float(log["static_load_N"].iloc[0]) if "static_load_N" in log.columns else None
        base = dict(ENV_MU_DEFAULTS) if a.robust else {"mode": "fixed", "hypotheses": None, "shapes": "tyre"}
        given = {k: v for k, v in (("mode", a.mode), ("hypotheses", a.hypotheses), ("shapes", a.shapes))
                 if v is not None}
        mu_cfg = MuIdConfig(weights=a.weights, bad_wheels=tuple(a.bad_wheel), **{**base, **given, "robust": a.robust})
        est = Estimator(a.vehicle, a.tire, a.sensors, mu=mu_cfg, static_load_N=static)
        out = process_log(log, est, progress=not a.no_progress and len(log) > CHUNK)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    notes = out.attrs["notes"]
    if notes["gaps"]:
        print(f"note: {len(notes['gaps'])} gap(s) in t_s bridged by propagation without update: "
              f"{notes['gaps'][:5]}", file=sys.stderr)
    if notes["nan_samples_per_channel"]:
        print(f"note: NaN samples left out per channel: {notes['nan_samples_per_channel']}", file=sys.stderr)
    out.to_csv(a.out, index=False)
    print(f"wrote {a.out} ({len(out)} rows); final mu_hat = {out.mu_hat.iloc[-1]:.3f} "
          f"+- {out.mu_std.iloc[-1]:.3f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
