"""The estimator: hybrid EKF + Bayesian mu identification, configured with typed dataclasses.

``Estimator`` is the one object the envs, the offline CLI (``python -m friction_env.estimate``)
and the benchmarks use; every sample goes through the compiled
:func:`friction_env.estimation.core.estimator_step`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .. import dynamics as D
from .._validate import ConfigError, check_positive, check_range, reject_unknown_keys
from ..params import G_MPS2, VehicleParams, get_vehicle
from ..sensors import SensorConfig, get_sensor_config
from ..surfaces import NAMES as SURFACE_NAMES
from ..tires import TireParams, get_tire
from . import core as C
from .ekf_core import E_FD, E_FX, E_W, N_E
from .mu_core import MODE_EXCITATION, MODE_FIXED, MODE_INTERVAL, SHAPE_TYRE

#: weight matrices P (diagonal) of eq. (5). ``braking`` is the report's; the others are ours.
WEIGHT_PRESETS: dict[str, tuple[float, ...]] = {
    "braking": (0.01, 0.01, 0.01, 0.01, 1.25, 1.25),
    "steering": (1.25, 1.25, 1.25, 1.25, 0.01, 0.01),
    "combined": (0.01, 0.01, 0.01, 0.01, 0.01, 0.01),
}


def hypothesis_grid(lo: float = 0.25, hi: float = 0.85, step: float = 0.05) -> tuple[float, ...]:
    n = int(round((hi - lo) / step)) + 1
    return tuple(round(lo + k * step, 10) for k in range(n))


DEFAULT_HYPOTHESES = hypothesis_grid(0.25, 0.85)  # 13 hypotheses, simulation stage
FIELD_HYPOTHESES = hypothesis_grid(0.25, 0.90)  # 14 hypotheses, Stage 2
#: spans the surface library (ice 0.05 .. dry asphalt 1.17): 0.05 apart up to 0.3, 0.1 apart above
WIDE_HYPOTHESES = hypothesis_grid(0.05, 0.30) + hypothesis_grid(0.40, 1.20, 0.10)  # 15 hypotheses
FINE_HYPOTHESES = hypothesis_grid(0.05, 1.20)  # 24 hypotheses, every 0.05
HYPOTHESIS_PRESETS: dict[str, tuple[float, ...]] = {"report": DEFAULT_HYPOTHESES, "field": FIELD_HYPOTHESES,
                                                     "wide": WIDE_HYPOTHESES, "fine": FINE_HYPOTHESES}


@dataclass(frozen=True)
class EKFConfig:
    """Process noise (continuous white-noise intensities) and initial covariance.

    Units: q_vx, q_vy (m/s^2)^2 s; q_r, q_p (rad/s^2)^2 s; q_phi (rad/s)^2 s; q_omega
    (rad/s^2)^2 s; q_force N^2/s; q_force_rate N^2/s^3. Initial standard deviations in the
    state's units. See docs/parameter-provenance.md.
    """

    sample_dt_s: float = 0.025
    q_vx: float = 0.05
    q_vy: float = 0.05
    q_r: float = 0.01
    q_p: float = 0.05
    q_phi: float = 1e-4
    q_omega: float = 100.0
    q_force: float = 1e5
    q_force_rate: float = 1e9
    init_std_vx: float = 1.0
    init_std_vy: float = 0.5
    init_std_rate: float = 0.05
    init_std_phi: float = 0.02
    init_std_omega: float = 1.0
    init_std_force: float = 3000.0
    init_std_force_rate: float = 30000.0
    wheel_lock_radps: float = 1.0
    #: RK4 steps per sample for the state and the Riccati equation; None: ceil(sample_dt_s /
    #: 0.025 s), since one 0.1 s step lets P lose positive definiteness (measured: diverges)
    n_substeps: int | None = None

    def __post_init__(self) -> None:
        check_range("sample_dt_s", self.sample_dt_s, 0.001, 0.1, unit="s")
        for f in dataclasses.fields(self):
            if f.name.startswith(("q_", "init_std_")):
                check_positive(f.name, getattr(self, f.name))
        check_range("wheel_lock_radps", self.wheel_lock_radps, 0.0, 20.0, unit="rad/s")
        if self.n_substeps is None:
            object.__setattr__(self, "n_substeps", max(1, int(np.ceil(self.sample_dt_s / 0.025 - 1e-9))))
        if not isinstance(self.n_substeps, int) or not 1 <= self.n_substeps <= 50:
            raise ConfigError(f"n_substeps = {self.n_substeps!r} must be an integer in [1, 50]")

    def q_diag(self) -> np.ndarray:
        q = np.zeros(N_E)
        q[0], q[1], q[2], q[3], q[4] = self.q_vx, self.q_vy, self.q_r, self.q_p, self.q_phi
        q[E_W:E_W + 4] = self.q_omega
        q[E_FX:E_FX + 6] = self.q_force
        q[E_FD:E_FD + 6] = self.q_force_rate
        return q

    def p0_diag(self) -> np.ndarray:
        s = np.zeros(N_E)
        s[0], s[1], s[2], s[3], s[4] = (self.init_std_vx, self.init_std_vy, self.init_std_rate,
                                        self.init_std_rate, self.init_std_phi)
        s[E_W:E_W + 4] = self.init_std_omega
        s[E_FX:E_FX + 6] = self.init_std_force
        s[E_FD:E_FD + 6] = self.init_std_force_rate
        return s**2


#: the robust identification the envs use by default (StackConfig's mu_* defaults, the offline CLI's
#: ``--robust``, the benchmarks' "robust"/"after" columns): one source for all of them
ENV_MU_DEFAULTS: dict[str, Any] = {"robust": True, "mode": "interval", "hypotheses": "fine", "shapes": "library"}


@dataclass(frozen=True)
class MuIdConfig:
    """Bayesian hypothesis selection (eqs. 4-7)."""

    #: None: 0.25-0.85 (0.25-0.90 for the field car); or a preset name ("report", "field", "wide")
    hypotheses: tuple[float, ...] | str | None = None
    weights: str | tuple[float, ...] = "braking"  #: a WEIGHT_PRESETS name or the diagonal of P
    eps: float = 1e-5
    #: "fixed" (the report), "excitation" (excitation-aware: slip uncertainty linearised into the
    #: variance) or "interval" (each wheel's Fx compared with the curve's range over its slip interval)
    mode: str = "fixed"
    bad_wheels: tuple[str, ...] = ()  #: wheels whose speed sensor is known bad: left out
    #: below this estimated speed the posterior is held (no update): near standstill slip is
    #: noise over the regularising speed and the forces carry no friction information
    min_speed_mps: float = 2.0
    #: robust identification (beyond the report): observability-aware components for locked
    #: wheels, mismatch detection (the flag and fit figure are output either way), widening
    #: towards the prior while mismatched. False: the report's eqs. 4-7 (reproduction default)
    robust: bool = False
    #: curve families of the hypotheses (beyond the report): "tyre" — the configured tyre at each
    #: mu (the report's family); "library" — the tyre plus every library surface's Burckhardt curve
    #: scaled to each mu (joint (mu, shape) hypotheses, the mu marginal reported); or a tuple of
    #: names, "tyre" and/or surface names (friction_env.surfaces.NAMES)
    shapes: str | tuple[str, ...] = "tyre"
    #: prior probability of the configured tyre's family when other shapes are listed, in (0, 1);
    #: the rest is shared equally by the surface shapes (unused when "tyre" is not listed: the
    #: listed surfaces then share the prior equally)
    shape_prior_tyre: float = 0.6
    #: robust identification: correlation time of the evidence [s] (successive EKF force-estimate
    #: errors are correlated); each sample's log-likelihood counts as min(dt / evidence_corr_time_s, 1)
    #: of an independent one (the report's eqs. 5-6 count every sample fully); the default is
    #: measured, see docs/parameter-provenance.md
    evidence_corr_time_s: float = C.TAU_CORR_S

    def __post_init__(self) -> None:
        if isinstance(self.hypotheses, str):
            if self.hypotheses not in HYPOTHESIS_PRESETS:
                raise ConfigError(f"hypotheses = {self.hypotheses!r}; allowed presets: {sorted(HYPOTHESIS_PRESETS)} "
                                  "or a strictly increasing tuple of values in (0, 1.5]")
            object.__setattr__(self, "hypotheses", HYPOTHESIS_PRESETS[self.hypotheses])
        if not isinstance(self.robust, bool):
            raise ConfigError(f"robust must be True or False, got {self.robust!r}")
        if self.hypotheses is not None:
            h = tuple(float(x) for x in self.hypotheses)
            if len(h) < 2:
                raise ConfigError("hypotheses needs at least 2 values")
            for i, x in enumerate(h):
                check_range(f"hypotheses[{i}]", x, 0.0, 1.5, lo_open=True)
                if i and not h[i] > h[i - 1]:
                    raise ConfigError(f"hypotheses must be strictly increasing; hypotheses[{i}] = {h[i]:g}")
            object.__setattr__(self, "hypotheses", h)
        if isinstance(self.weights, str):
            if self.weights not in WEIGHT_PRESETS:
                raise ConfigError(f"weights = {self.weights!r}; allowed presets: {sorted(WEIGHT_PRESETS)} "
                                  "or 6 positive variances")
        else:
            w = tuple(float(x) for x in self.weights)
            if len(w) != 6:
                raise ConfigError(f"weights needs 6 variances (Fx x4, Fy_f, Fy_r), got {len(w)}")
            for i, x in enumerate(w):
                check_positive(f"weights[{i}]", x)
            object.__setattr__(self, "weights", w)
        check_range("eps", self.eps, 0.0, 0.05, lo_open=True)
        check_range("min_speed_mps", self.min_speed_mps, 0.0, 30.0, unit="m/s")
        if self.mode not in ("fixed", "excitation", "interval"):
            raise ConfigError(f"mode = {self.mode!r}; allowed: 'fixed', 'excitation', 'interval'")
        for wheel in self.bad_wheels:
            if wheel not in D.WHEELS:
                raise ConfigError(f"bad_wheels entry {wheel!r}; allowed: {list(D.WHEELS)}")
        allowed = ["tyre", *SURFACE_NAMES]
        if not isinstance(self.shapes, (str, tuple, list)):
            raise ConfigError(f"shapes = {self.shapes!r}; allowed: 'tyre', 'library' or a tuple of names "
                              f"from {allowed}")
        if isinstance(self.shapes, str):
            if self.shapes not in ("tyre", "library"):
                raise ConfigError(f"shapes = {self.shapes!r}; allowed: 'tyre', 'library' or a tuple of names "
                                  f"from {allowed}")
        else:
            sh = tuple(self.shapes)
            if not sh:
                raise ConfigError(f"shapes needs at least one name from {allowed}")
            for i, name in enumerate(sh):
                if name not in allowed:
                    raise ConfigError(f"shapes[{i}] = {name!r}; allowed: {allowed}")
            if len(set(sh)) != len(sh):
                raise ConfigError(f"shapes has a repeated name: {sh}")
            object.__setattr__(self, "shapes", sh)
        # open at both ends: 1 would leave the surface shapes only the eps floor
        check_range("shape_prior_tyre", self.shape_prior_tyre, 0.0, 1.0, lo_open=True, hi_open=True)
        check_range("evidence_corr_time_s", self.evidence_corr_time_s, 0.0, 10.0, lo_open=True, unit="s")

    def shape_names(self) -> tuple[str, ...]:
        """The curve families in the compiled order ("tyre" first when listed)."""
        if self.shapes == "tyre":
            return ("tyre",)
        if self.shapes == "library":
            return ("tyre", *SURFACE_NAMES)
        return tuple(sorted(self.shapes, key=lambda n: -1 if n == "tyre" else SURFACE_NAMES.index(n)))

    def shape_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(codes (S,) int64: SHAPE_TYRE or a surface index, prior (S,)) for the compiled update."""
        names = self.shape_names()
        codes = np.array([SHAPE_TYRE if n == "tyre" else SURFACE_NAMES.index(n) for n in names], dtype=np.int64)
        n_surf = sum(n != "tyre" for n in names)
        if "tyre" in names and n_surf:
            prior = np.array([self.shape_prior_tyre if n == "tyre" else (1.0 - self.shape_prior_tyre) / n_surf
                              for n in names])
        else:
            prior = np.full(len(names), 1.0 / len(names))
        return codes, prior

    def weight_diag(self) -> np.ndarray:
        w = WEIGHT_PRESETS[self.weights] if isinstance(self.weights, str) else self.weights
        return np.asarray(w, dtype=float)


def _config(cls: type, value: Any, name: str) -> Any:
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        reject_unknown_keys(cls, value, name)
        return cls(**value)
    raise ConfigError(f"{name} must be a {cls.__name__} or a mapping, got {type(value).__name__}")


@dataclass
class EstimatorOutput:
    """One sample's estimates (SI units; see the offline CSV column docs)."""

    state: np.ndarray  #: the 21-state EKF estimate
    mu_hat: float
    mu_std: float
    probabilities: np.ndarray
    slip: np.ndarray
    alpha_rad: np.ndarray
    v_wheel_mps: np.ndarray
    Fz_N: np.ndarray
    nis: float
    nis_dof: int
    nis_avg: float
    diverged: bool
    mu_lo90: float  #: the smallest hypothesis set holding >= 90 % of the posterior, padded by half a step
    mu_hi90: float
    mismatch: bool  #: the forces and slips fit no hypothesis (sustained): "cannot tell"
    fit: float  #: the best hypothesis's mean squared normalised force residual per component


class Estimator:
    """EKF + mu identification for one vehicle.

    Parameters
    ----------
    vehicle: the estimation model's vehicle (name, file or VehicleParams).
    tire: the identification tyre model (``sti`` by default).
    sensors: the sensor config whose Table 4 variances form R (and whose faults mark bad wheels).
    ekf, mu: :class:`EKFConfig`, :class:`MuIdConfig` (or mappings with their field names).
    static_load_N: a static load sensor reading of m_s g; normal forces then use it instead of
        the model's sprung mass (report, Fig. 12).
    """

    def __init__(self, vehicle: str | VehicleParams = "taurus-1990-sim", tire: str | TireParams = "sti",
                 sensors: str | SensorConfig = "simulation", ekf: EKFConfig | Mapping | None = None,
                 mu: MuIdConfig | Mapping | None = None, static_load_N: float | None = None):
        self.vehicle = get_vehicle(vehicle)
        self.tire = get_tire(tire)
        self.sensors = get_sensor_config(sensors)
        self.ekf = _config(EKFConfig, ekf, "ekf")
        self.mu = _config(MuIdConfig, mu, "mu")
        hyps = self.mu.hypotheses
        if hyps is None:
            hyps = FIELD_HYPOTHESES if self.vehicle.name.startswith("taurus-1994-field") else DEFAULT_HYPOTHESES
        self.hypotheses = np.asarray(hyps, dtype=float)
        self.p_model = self.vehicle.to_array()
        if static_load_N is not None:
            ms = check_positive("static_load_N", static_load_N, "N") / G_MPS2
            self.p_fz = self.vehicle.replace(mass_sprung_kg=ms).to_array()
        else:
            self.p_fz = self.p_model
        self.q = self.ekf.q_diag()
        self.p0 = self.ekf.p0_diag()
        self.rdiag = self.sensors.z_variances.copy()
        w = self.mu.weight_diag()
        self.pinv = 1.0 / w
        bad = set(self.mu.bad_wheels) | {D.WHEELS[i] for i in self.sensors.bad_wheels}
        self.use6 = np.array([D.WHEELS[i] not in bad for i in range(4)] + [True, True])
        self.mode = {"fixed": MODE_FIXED, "excitation": MODE_EXCITATION, "interval": MODE_INTERVAL}[self.mu.mode]
        self.shapes, self.shape_prior = self.mu.shape_arrays()
        self.n_shapes = len(self.shapes)
        self._ws = C.new_workspace(len(self.hypotheses), self.n_shapes)
        self.model = C.model_tuple(self.p_model, self.p_fz, self.q, self.rdiag, self.ekf.wheel_lock_radps,
                                   self.ekf.n_substeps, self.hypotheses, self.tire.kind, self.tire.to_array(),
                                   self.pinv, self.use6, self.mu.eps, self.mode, self.mu.min_speed_mps, self.p0,
                                   self.mu.robust, self.shapes, self.shape_prior, self.mu.evidence_corr_time_s)
        self._out = np.zeros(C.N_OUT)
        self.reset()

    # ------------------------------------------------------------------ state handling
    def reset(self, z0: np.ndarray | None = None, u0: np.ndarray | None = None,
              x0_truth: np.ndarray | None = None) -> None:
        """Initialise: from a true 9-state (report: "initialised with the true state") when
        given, else from the first measurement z0 (8,) and inputs u0 (6,)."""
        self.xa = np.zeros(N_E)
        self.P = np.diag(self.p0)
        if x0_truth is not None:
            x = np.asarray(x0_truth, dtype=float)
            self.xa[0:5] = x[0:5]
            self.xa[E_W:E_W + 4] = x[D.X_W:D.X_W + 4]
        elif z0 is not None:  # the same start-up as the compiled re-initialisation
            C.reinit_from_measurement(self.xa, self.P, np.asarray(z0, dtype=float), self.p_model, self.p0)
        self.prob = np.full(len(self.hypotheses), 1.0 / len(self.hypotheses))
        self.health = np.zeros(C.health_size(len(self.hypotheses), self.n_shapes))
        self.u_prev = np.zeros(D.N_U) if u0 is None else self._u6(u0)

    @staticmethod
    def _u6(u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if u.shape == (5,):
            return np.concatenate([u, [0.0]])
        if u.shape != (D.N_U,):
            raise ConfigError(f"inputs must have shape (5,) [delta, T x4] or (6,) [.., drive torque], got {u.shape}")
        return u

    def step(self, z: np.ndarray, u: np.ndarray, valid: np.ndarray | None = None,
             dt_s: float | None = None, update: bool = True) -> EstimatorOutput:
        """Advance one sample: propagate over dt_s (default the sample time) with the previous
        inputs, update with z (8,) where valid, identify mu."""
        u6 = self._u6(u)
        zz = np.asarray(z, dtype=float)
        vv = np.ones(8, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
        dt = self.ekf.sample_dt_s if dt_s is None else float(dt_s)
        ws = self._ws
        C.estimator_step(self.xa, self.P, self.prob, self.health, self.u_prev, u6, zz, vv, dt, bool(update),
                         self.model, ws, self._out)
        self.u_prev = u6
        o = self._out
        return EstimatorOutput(self.xa.copy(), float(o[C.O_MU_HAT]), float(o[C.O_MU_STD]), self.prob.copy(),
                               o[C.O_S:C.O_S + 4].copy(), o[C.O_ALPHA:C.O_ALPHA + 4].copy(),
                               o[C.O_V:C.O_V + 4].copy(), o[C.O_FZ:C.O_FZ + 4].copy(), float(o[C.O_NIS]),
                               int(o[C.O_NIS_DOF]), float(o[C.O_NIS_AVG]), bool(o[C.O_DIVERGED]),
                               float(o[C.O_MU_LO90]), float(o[C.O_MU_HI90]), bool(o[C.O_MISMATCH]), float(o[C.O_FIT]))

    # ------------------------------------------------------------------ whole logs
    def run_arrays(self, t: np.ndarray, Z: np.ndarray, Uin: np.ndarray, valid: np.ndarray | None = None,
                   x0_truth: np.ndarray | None = None, max_gap_factor: float = 1.5, progress: Any = None,
                   chunk: int | None = None, sample_dt_s: float | None = None) -> dict[str, np.ndarray]:
        """Process a whole log in compiled loops (``chunk`` rows each; ``progress`` a tqdm bar).
        A gap (dt > max_gap_factor x the sample time) is bridged by propagating without update
        in sample-time steps. The sample time defaults to the EKF config's."""
        t = np.asarray(t, dtype=float)
        Z = np.asarray(Z, dtype=float)
        U6 = np.column_stack([Uin, np.zeros(len(Uin))]) if Uin.shape[1] == 5 else np.asarray(Uin, dtype=float)
        V = np.ones(Z.shape, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
        # expand gaps into propagation-only rows
        ts = self.ekf.sample_dt_s if sample_dt_s is None else float(sample_dt_s)
        rows = [0]
        upd = [True]
        tt = [t[0]]
        for k in range(1, len(t)):
            gap = t[k] - t[k - 1]
            if gap > max_gap_factor * ts:
                n_extra = int(np.floor(gap / ts - 1e-9))
                for j in range(1, n_extra):
                    rows.append(k - 1)
                    upd.append(False)
                    tt.append(t[k - 1] + j * ts)
            rows.append(k)
            upd.append(True)
            tt.append(t[k])
        idx = np.asarray(rows)
        tt_a = np.asarray(tt)
        dts = np.concatenate([[0.0], np.diff(tt_a)])
        Ze, Ue, Ve = Z[idx], U6[idx], V[idx]
        self.reset(z0=Z[0], u0=U6[0], x0_truth=x0_truth)
        n = len(idx)
        X_out = np.zeros((n, N_E))
        P_out = np.zeros((n, N_E))
        PR = np.zeros((n, len(self.hypotheses)))
        O = np.zeros((n, C.N_OUT))
        X_out[0] = self.xa
        P_out[0] = np.diag(self.P)
        PR[0] = self.prob
        O[0, C.O_MU_HAT] = float(self.prob @ self.hypotheses)
        O[0, C.O_MU_STD] = float(np.sqrt(self.prob @ (self.hypotheses - O[0, C.O_MU_HAT]) ** 2))
        O[0, C.O_MU_LO90], O[0, C.O_MU_HI90] = C.credible_set(self.prob, self.hypotheses, 0.9)
        O[0, C.O_NIS] = np.nan
        upd_a = np.asarray(upd)
        step = n if chunk is None else max(int(chunk), 1)
        for a in range(1, n, step):
            b = min(n, a + step)
            sl = slice(a - 1, b)
            C.estimate_log(self.xa, self.P, self.prob, self.health, Ue[sl], Ze[sl], Ve[sl], dts[sl], upd_a[sl],
                           self.model, self._ws, X_out[sl], P_out[sl], PR[sl], O[sl])
            if progress is not None:
                progress.update(b - a)
        self.u_prev = Ue[-1].copy()
        keep = np.asarray(upd)
        return {"t_s": tt_a[keep], "x": X_out[keep], "P_diag": P_out[keep], "prob": PR[keep], "out": O[keep],
                "source_row": idx[keep]}

    def run_log(self, log: pd.DataFrame, x0_truth: np.ndarray | None = None) -> pd.DataFrame:
        """Estimates for a sensor-log DataFrame (:data:`friction_env.sensors.LOG_COLUMNS`)."""
        t, Z, valid, Uin = log_arrays(log)
        return results_frame(self.run_arrays(t, Z, Uin, valid, x0_truth=x0_truth), self.hypotheses)


def log_arrays(log: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, z, valid, inputs) from a sensor-log frame. A channel is invalid at a sample where it
    is NaN or its ``valid_omega_<w>`` flag is 0; NaN samples are zeroed (never used)."""
    from ..sensors import INPUT_NAMES, Z_NAMES

    Z = log[list(Z_NAMES)].to_numpy(dtype=float)
    valid = np.isfinite(Z)
    Z = np.where(valid, Z, 0.0)
    for i, w in enumerate(D.WHEELS):
        c = f"valid_omega_{w}"
        if c in log.columns:
            valid[:, 2 + i] &= log[c].to_numpy(dtype=bool)
    Uin = log[list(INPUT_NAMES)].to_numpy(dtype=float)
    if "drive_torque_Nm" in log.columns:
        Uin = np.column_stack([Uin, log["drive_torque_Nm"].to_numpy(dtype=float)])
    return log["t_s"].to_numpy(dtype=float), Z, valid, Uin


STATE_COLUMNS = ["vx_hat_mps", "vy_hat_mps", "r_hat_radps", "p_hat_radps", "phi_hat_rad"] + \
    [f"omega_{w}_hat_radps" for w in D.WHEELS] + [f"Fx_{w}_hat_N" for w in D.WHEELS] + \
    ["Fy_f_hat_N", "Fy_r_hat_N"] + [f"dFx_{w}_hat_Nps" for w in D.WHEELS] + ["dFy_f_hat_Nps", "dFy_r_hat_Nps"]


def prob_column(mu: float) -> str:
    return f"prob_mu_{mu:.2f}"


def results_frame(res: dict[str, np.ndarray], hyps: Sequence[float] | np.ndarray) -> pd.DataFrame:
    """Documented output columns of the offline estimator (see docs/estimation.md)."""
    O = res["out"]
    data: dict[str, Any] = {"t_s": res["t_s"]}
    for j, c in enumerate(STATE_COLUMNS):
        data[c] = res["x"][:, j]
    for i, w in enumerate(D.WHEELS):
        data[f"slip_{w}_hat"] = O[:, C.O_S + i]
        data[f"alpha_{w}_hat_rad"] = O[:, C.O_ALPHA + i]
        data[f"v_{w}_hat_mps"] = O[:, C.O_V + i]
        data[f"Fz_{w}_hat_N"] = O[:, C.O_FZ + i]
    data["mu_hat"] = O[:, C.O_MU_HAT]
    data["mu_std"] = O[:, C.O_MU_STD]
    data["mu_lo90"] = O[:, C.O_MU_LO90]
    data["mu_hi90"] = O[:, C.O_MU_HI90]
    data["mismatch"] = O[:, C.O_MISMATCH].astype(bool)
    data["fit_quality"] = O[:, C.O_FIT]
    for j, h in enumerate(hyps):
        data[prob_column(h)] = res["prob"][:, j]
    data["nis"] = O[:, C.O_NIS]
    data["nis_dof"] = O[:, C.O_NIS_DOF]
    data["diverged"] = O[:, C.O_DIVERGED].astype(bool)
    return pd.DataFrame(data)



