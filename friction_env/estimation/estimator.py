"""The estimator: hybrid EKF + Bayesian mu identification, configured with typed dataclasses.

``Estimator`` is the one object the envs, the offline CLI (``python -m friction_env.estimate``)
and the benchmarks use; every sample goes through the compiled
:func:`friction_env.estimation.core.estimator_step`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validate import ConfigError, check_finite, check_mu, check_positive, check_range, reject_unknown_keys
from ..physics import dynamics as D
from ..physics.params import G_MPS2, VehicleParams, get_vehicle
from ..physics.sensors import SensorConfig, get_sensor_config
from ..physics.surfaces import NAMES as SURFACE_NAMES
from ..physics.tires import TireParams, get_tire
from . import core as C
from .ekf_core import E_FD, E_FX, E_W, N_E
from .mu_core import MODE_EXCITATION, MODE_FIXED, MODE_INTERVAL, SHAPE_TYRE

if TYPE_CHECKING:  # pandas is imported where a frame is made (the offline CLI does not need it)
    import pandas as pd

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
    #: 0.025 s), since one 0.1 s step lets P lose positive definiteness (the filter diverges)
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


#: the robust identification: the default of :class:`MuIdConfig` (so of ``Estimator(...)``), of the envs
#: (StackConfig's mu_* defaults), of the offline CLI and of the benchmarks' "robust"/"after" columns —
#: one source for all of them
ENV_MU_DEFAULTS: dict[str, Any] = {"robust": True, "mode": "interval", "hypotheses": "fine", "shapes": "library"}
#: the report's eqs. 4-7 (fixed P, the report's grid for the vehicle, the tyre's curve family, no
#: robust parts): :meth:`MuIdConfig.report`, the offline CLI's ``--report``; the reproduction
#: benchmarks pin it
REPORT_MU: dict[str, Any] = {"robust": False, "mode": "fixed", "hypotheses": None, "shapes": "tyre"}


@dataclass(frozen=True)
class MuIdConfig:
    """Bayesian hypothesis selection (eqs. 4-7, with the robust identification by default).

    The defaults are the envs' identification (:data:`ENV_MU_DEFAULTS`); the report's eqs. 4-7 are
    ``MuIdConfig.report()`` (:data:`REPORT_MU`; keywords override either).
    """

    #: a preset name ("report", "field", "wide", "fine": 0.05-1.20 every 0.05), a strictly increasing
    #: tuple, or None: the report's grid for the vehicle (0.25-0.85; 0.25-0.90 for the field car)
    hypotheses: tuple[float, ...] | str | None = ENV_MU_DEFAULTS["hypotheses"]
    weights: str | tuple[float, ...] = "braking"  #: a WEIGHT_PRESETS name or the diagonal of P
    eps: float = 1e-5
    #: "fixed" (the report), "excitation" (excitation-aware: slip uncertainty linearised into the
    #: variance) or "interval" (each wheel's Fx compared with the curve's range over its slip interval)
    mode: str = ENV_MU_DEFAULTS["mode"]
    bad_wheels: tuple[str, ...] = ()  #: wheels whose speed sensor is known bad: left out
    #: below this estimated speed the posterior is held (no update): near standstill slip is
    #: noise over the regularising speed and the forces carry no friction information
    min_speed_mps: float = 2.0
    #: robust identification (beyond the report): observability-aware components for locked
    #: wheels, mismatch detection (the flag and fit figure are output either way), widening
    #: towards the prior while mismatched, the free-rolling speed reference, tempered evidence.
    #: False: the report's eqs. 4-7
    robust: bool = ENV_MU_DEFAULTS["robust"]
    #: curve families of the hypotheses (beyond the report): "tyre" — the configured tyre at each
    #: mu (the report's family); "library" — the tyre plus every library surface's Burckhardt curve
    #: scaled to each mu (joint (mu, shape) hypotheses, the mu marginal reported); or a tuple of
    #: names, "tyre" and/or surface names (friction_env.physics.surfaces.NAMES)
    shapes: str | tuple[str, ...] = ENV_MU_DEFAULTS["shapes"]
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
                check_mu(f"hypotheses[{i}]", x)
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

    @classmethod
    def report(cls, **overrides: Any) -> MuIdConfig:
        """The report's eqs. 4-7 (:data:`REPORT_MU`: fixed P, the report's grid for the vehicle, the
        configured tyre's curve family, no robust parts); ``overrides`` are further MuIdConfig fields."""
        return cls(**{**REPORT_MU, **overrides})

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


#: a gap in time longer than this (s) starts a new segment: the estimator restarts from the first
#: measurement after it (:meth:`Estimator.run_arrays`, the offline CLI's ``--max-gap-s``); shorter gaps
#: are bridged by propagation without update
DEFAULT_MAX_GAP_S = 2.0
#: the largest allowed ``max_gap_s``: bridging costs one propagation step per sample time of the gap
MAX_GAP_LIMIT_S = 60.0
#: rows per compiled call (and per block of a bridged gap): bounds the scratch memory of long gaps
BRIDGE_ROWS = 20_000
#: static_load_N (a static load sensor's reading of m_s g) as a multiple of the model's sprung weight
STATIC_LOAD_RANGE = (0.5, 2.0)


@dataclass(frozen=True)
class LogFrame:
    """How :meth:`Estimator.run_arrays` walks a log's time stamps (:func:`frame_log`).

    dts: per row, the last propagation interval before its update (0 at a segment start);
    segment_starts: rows where the estimator (re)starts (row 0 and every row after a gap longer
    than max_gap_s); bridged: rows after a gap longer than max_gap_factor sample times but at most
    max_gap_s (propagated without update in sample-time steps first); n_extra: per bridged row,
    floor(gap / sample time) (n_extra - 1 propagation-only steps, then the row's own)."""

    sample_dt_s: float
    dts: np.ndarray
    segment_starts: np.ndarray
    bridged: np.ndarray
    n_extra: np.ndarray


def frame_log(t: np.ndarray, sample_dt_s: float, max_gap_factor: float = 1.5,
              max_gap_s: float | None = DEFAULT_MAX_GAP_S) -> LogFrame:
    """Segments and bridged gaps of strictly increasing time stamps ``t`` (vectorised)."""
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        raise ConfigError("the log has no rows")
    ts = float(sample_dt_s)
    if max_gap_s is not None:
        check_range("max_gap_s", max_gap_s, max_gap_factor * ts, MAX_GAP_LIMIT_S, lo_open=True, unit="s")
    d = np.diff(t)
    dts = np.empty(len(t))
    dts[0] = 0.0
    dts[1:] = d
    new_seg = d > max_gap_s if max_gap_s is not None else np.zeros(len(d), dtype=bool)
    starts = np.concatenate([[0], np.nonzero(new_seg)[0] + 1]).astype(np.int64)
    dts[starts] = 0.0
    gap = (d > max_gap_factor * ts) & ~new_seg
    bridged = (np.nonzero(gap)[0] + 1).astype(np.int64)
    n_extra = np.floor(d[bridged - 1] / ts - 1e-9).astype(np.int64)
    # the row's own step starts where the last propagation-only step ended
    dts[bridged] = t[bridged] - (t[bridged - 1] + (n_extra - 1) * ts)
    return LogFrame(ts, dts, starts, bridged, n_extra)


def build_model(vehicle: VehicleParams, tire: TireParams, sensors: SensorConfig, ekf: EKFConfig,
                mu: MuIdConfig) -> C.EstimatorModel:
    """The compiled estimator's constants (:func:`friction_env.estimation.core.estimator_model`) from
    resolved configs: what :class:`Estimator` and the envs' stack run. The hypotheses are
    ``mu.hypotheses``, or (None) the report's grid for the vehicle."""
    hyps = mu.hypotheses
    if hyps is None:
        hyps = FIELD_HYPOTHESES if vehicle.name.startswith("taurus-1994-field") else DEFAULT_HYPOTHESES
    bad = set(mu.bad_wheels) | {D.WHEELS[i] for i in sensors.bad_wheels}
    use6 = np.array([D.WHEELS[i] not in bad for i in range(4)] + [True, True])
    mode = {"fixed": MODE_FIXED, "excitation": MODE_EXCITATION, "interval": MODE_INTERVAL}[mu.mode]
    shapes, shape_prior = mu.shape_arrays()
    return C.estimator_model(vehicle.to_array(), ekf.q_diag(), sensors.z_variances.copy(), ekf.wheel_lock_radps,
                             ekf.n_substeps, np.asarray(hyps, dtype=float), tire.kind, tire.to_array(),
                             1.0 / mu.weight_diag(), use6, mu.eps, mode, mu.min_speed_mps, ekf.p0_diag(), mu.robust,
                             shapes, shape_prior, mu.evidence_corr_time_s)


class Estimator:
    """EKF + mu identification for one vehicle.

    Parameters
    ----------
    vehicle: the estimation model's vehicle (name, file or VehicleParams).
    tire: the identification tyre model (``sti`` by default).
    sensors: the sensor config whose Table 4 variances form R (and whose faults mark bad wheels).
    ekf, mu: :class:`EKFConfig`, :class:`MuIdConfig` (or mappings with their field names); the
        default ``mu`` is the envs' identification (:data:`ENV_MU_DEFAULTS`), ``MuIdConfig.report()``
        the report's eqs. 4-7.
    static_load_N: a static load sensor reading of m_s g [N], within STATIC_LOAD_RANGE x the model's
        sprung weight; normal forces then use it instead of the model's sprung mass (report, Fig. 12).

    :meth:`run_log` / :meth:`run_arrays` initialise themselves; before :meth:`step`, call
    :meth:`reset` with the first measurement (``z0``, ``u0``) or a true state (``x0_truth``).
    """

    def __init__(self, vehicle: str | VehicleParams = "taurus-1990-sim", tire: str | TireParams = "sti",
                 sensors: str | SensorConfig = "simulation", ekf: EKFConfig | Mapping | None = None,
                 mu: MuIdConfig | Mapping | None = None, static_load_N: float | None = None):
        self.vehicle = get_vehicle(vehicle)
        self.tire = get_tire(tire)
        self.sensors = get_sensor_config(sensors)
        self.ekf = _config(EKFConfig, ekf, "ekf")
        self.mu = _config(MuIdConfig, mu, "mu")
        self.model = build_model(self.vehicle, self.tire, self.sensors, self.ekf, self.mu)
        m = self.model
        self.hypotheses, self.p_model, self.p0, self.rdiag, self.use6 = m.mu.hyps, m.p_model, m.p0, m.rdiag, m.use6
        self.n_shapes = len(m.shape_prior)
        if static_load_N is not None:
            ms_g = self.vehicle.mass_sprung_kg * G_MPS2
            lo, hi = STATIC_LOAD_RANGE
            load = check_finite("static_load_N", static_load_N)
            if not lo * ms_g <= load <= hi * ms_g:
                raise ConfigError(f"static_load_N = {load:g} N is outside the allowed range [{lo * ms_g:.0f}, "
                                  f"{hi * ms_g:.0f}] N ({lo:g}-{hi:g} x the sprung weight m_s g = {ms_g:.0f} N of "
                                  f"the model {self.vehicle.name!r}); it is the static load sensor's reading of m_s g "
                                  "in N")
            ms = load / G_MPS2
            try:
                self.p_fz = self.vehicle.replace(mass_sprung_kg=ms).to_array()
            except ConfigError as e:
                raise ConfigError(f"static_load_N = {load:g} N: the model {self.vehicle.name!r} with that sprung "
                                  f"mass is invalid ({e})") from None
        else:
            self.p_fz = self.p_model
        self._ws = C.new_workspace(len(self.hypotheses), self.n_shapes)
        self._out = np.zeros(C.N_OUT)
        self.reset()

    # ------------------------------------------------------------------ state handling
    def reset(self, z0: np.ndarray | None = None, u0: np.ndarray | None = None,
              x0_truth: np.ndarray | None = None) -> None:
        """Initialise: from a true 9-state (report: "initialised with the true state") when
        given, else from the first measurement z0 (8,) and inputs u0 (6,). With neither the
        estimator is not initialised and :meth:`step` raises."""
        self.xa = np.zeros(N_E)
        self.P = np.diag(self.p0)
        if x0_truth is not None:
            C.start_from_truth(self.xa, x0_truth)
        elif z0 is not None:  # the same start-up as the compiled re-initialisation
            C.reinit_from_measurement(self.xa, self.P, np.asarray(z0, dtype=float), self.p_model, self.p0)
        self.initialised = x0_truth is not None or z0 is not None
        self.prob = C.equal_prior(len(self.hypotheses))
        self.health = np.zeros(C.health_size(len(self.hypotheses), self.n_shapes))
        self.u_prev = np.zeros(D.N_U) if u0 is None else self._u6(u0)

    def filter_state(self) -> C.FilterState:  # the state arrays (the compiled step updates them), load model
        return C.FilterState(self.xa, self.P, self.prob, self.health, self.p_fz)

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
        inputs, update with z (8,) where valid, identify mu. Needs an initialised estimator
        (:meth:`reset` with ``z0``/``u0`` or ``x0_truth``)."""
        if not self.initialised:
            raise ConfigError("Estimator.step: the estimator is not initialised; call reset(z0=first measurement "
                              "(8,), u0=its inputs (5,) or (6,)) or reset(x0_truth=true state) first (run_log and "
                              "run_arrays initialise themselves)")
        u6, zz, st = self._u6(u), np.asarray(z, dtype=float), self.filter_state()
        vv = np.ones(8, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
        dt = self.ekf.sample_dt_s if dt_s is None else float(dt_s)
        C.estimator_step(st, self.u_prev, u6, zz, vv, dt, bool(update), self.model, self._ws, self._out)
        self.u_prev = u6
        o = self._out
        return EstimatorOutput(self.xa.copy(), float(o[C.O_MU_HAT]), float(o[C.O_MU_STD]), self.prob.copy(),
                               o[C.O_S:C.O_S + 4].copy(), o[C.O_ALPHA:C.O_ALPHA + 4].copy(),
                               o[C.O_V:C.O_V + 4].copy(), o[C.O_FZ:C.O_FZ + 4].copy(), float(o[C.O_NIS]),
                               int(o[C.O_NIS_DOF]), float(o[C.O_NIS_AVG]), bool(o[C.O_DIVERGED]),
                               float(o[C.O_MU_LO90]), float(o[C.O_MU_HI90]), bool(o[C.O_MISMATCH]), float(o[C.O_FIT]))

    # ------------------------------------------------------------------ whole logs
    def _write_start(self, i: int, X: np.ndarray, P: np.ndarray, PR: np.ndarray, O: np.ndarray) -> None:
        """Row i of the output buffers: the estimator as (re)initialised (the prior's moments)."""
        X[i] = self.xa
        P[i] = np.diag(self.P)
        PR[i] = self.prob
        O[i] = 0.0
        C.write_start_outputs(O[i], self.prob, self.hypotheses)
        O[i, C.O_NIS] = np.nan

    def _bridge(self, k: int, t: np.ndarray, U6: np.ndarray, Z: np.ndarray, V: np.ndarray, ts: float,
                n_extra: int) -> None:
        """The n_extra - 1 propagation-only steps (held inputs, no update) from row k-1 towards row k,
        at t[k-1] + j ts, in blocks of at most BRIDGE_ROWS rows (outputs discarded)."""
        j0 = 0
        while j0 < n_extra - 1:
            j1 = min(n_extra - 1, j0 + BRIDGE_ROWS)
            m = j1 - j0 + 1
            dts = np.concatenate([[0.0], np.diff(t[k - 1] + np.arange(j0, j1 + 1) * ts)])
            held = [np.repeat(a[k - 1:k], m, axis=0) for a in (U6, Z, V)]
            log = C.LogInputs(held[0], held[1], held[2], dts, np.zeros(m, dtype=bool))
            out = C.LogOutputs(np.zeros((m, N_E)), np.zeros((m, N_E)), np.zeros((m, len(self.hypotheses))),
                               np.zeros((m, C.N_OUT)))
            C.estimate_log(self.filter_state(), log, self.model, self._ws, out)
            j0 = j1

    def iter_arrays(self, t: np.ndarray, Z: np.ndarray, Uin: np.ndarray, valid: np.ndarray | None = None,
                    x0_truth: np.ndarray | None = None, max_gap_factor: float = 1.5, chunk: int | None = None,
                    sample_dt_s: float | None = None, max_gap_s: float | None = DEFAULT_MAX_GAP_S,
                    frame: LogFrame | None = None) -> Iterator[dict[str, np.ndarray]]:
        """:meth:`run_arrays` chunk by chunk: yields the results of ``chunk`` rows at a time (all
        rows at once for None) — the same keys as :meth:`run_arrays`, for rows ``rows[0]..rows[1]-1``
        (key ``rows``). The arrays of a chunk are fresh (they may be kept)."""
        t = np.asarray(t, dtype=float)
        Z = np.asarray(Z, dtype=float)
        U6 = np.column_stack([Uin, np.zeros(len(Uin))]) if Uin.shape[1] == 5 else np.asarray(Uin, dtype=float)
        V = np.ones(Z.shape, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
        n = len(t)
        if frame is None:
            ts = self.ekf.sample_dt_s if sample_dt_s is None else float(sample_dt_s)
            frame = frame_log(t, ts, max_gap_factor, max_gap_s)
        ts = frame.sample_dt_s
        upd = np.ones(n, dtype=bool)
        J = len(self.hypotheses)
        # rows where a compiled run must stop: segment starts (reset) and bridged rows (gap first)
        starts = set(frame.segment_starts.tolist())
        extra = dict(zip(frame.bridged.tolist(), frame.n_extra.tolist()))
        breaks = np.union1d(frame.segment_starts, frame.bridged)
        step = n if chunk is None else max(int(chunk), 1)
        for c0 in range(0, n, step):
            c1 = min(n, c0 + step)
            m = c1 - c0
            # buffers hold rows c0-1 .. c1-1; row c0-1 (index 0) is only the compiled loop's previous row
            X = np.zeros((m + 1, N_E))
            Pd = np.zeros((m + 1, N_E))
            PR = np.zeros((m + 1, J))
            O = np.zeros((m + 1, C.N_OUT))
            cuts = breaks[(breaks >= c0) & (breaks < c1)].tolist()
            a = c0
            for b in [*cuts, c1]:
                # rows a .. b-1 carry no break except possibly at a (handled before the run)
                if a < b:
                    lo = a
                    if a in starts:
                        self.reset(z0=Z[a], u0=U6[a], x0_truth=x0_truth if a == 0 else None)
                        self._write_start(a - c0 + 1, X, Pd, PR, O)
                        lo = a + 1
                    elif a in extra:
                        self._bridge(a, t, U6, Z, V, ts, extra[a])
                    if lo < b:
                        sl, ob = slice(lo - 1, b), slice(lo - c0, b - c0 + 1)  # ob: the buffers' rows of sl
                        log = C.LogInputs(U6[sl], Z[sl], V[sl], frame.dts[sl], upd[sl])
                        rec = C.LogOutputs(X[ob], Pd[ob], PR[ob], O[ob])
                        C.estimate_log(self.filter_state(), log, self.model, self._ws, rec)
                a = b
            self.u_prev = U6[c1 - 1].copy()
            yield {"t_s": t[c0:c1], "x": X[1:], "P_diag": Pd[1:], "prob": PR[1:], "out": O[1:],
                   "source_row": np.arange(c0, c1), "rows": np.array([c0, c1])}

    def run_arrays(self, t: np.ndarray, Z: np.ndarray, Uin: np.ndarray, valid: np.ndarray | None = None,
                   x0_truth: np.ndarray | None = None, max_gap_factor: float = 1.5, progress: Any = None,
                   chunk: int | None = None, sample_dt_s: float | None = None,
                   max_gap_s: float | None = DEFAULT_MAX_GAP_S) -> dict[str, np.ndarray]:
        """Process a whole log in compiled loops (``chunk`` rows each; ``progress`` a tqdm bar).

        The estimator starts from ``x0_truth`` when given, else from the first measurement. A gap
        (dt > max_gap_factor x the sample time) up to ``max_gap_s`` is bridged by propagating with
        the held inputs, without update, in sample-time steps; a longer gap starts a new segment:
        the estimator restarts from the first measurement after it (None: every gap is bridged,
        at one propagation step per sample time of the gap). The sample time defaults to the EKF
        config's. Memory: the outputs, plus at most BRIDGE_ROWS rows of scratch for a gap."""
        t = np.asarray(t, dtype=float)
        n = len(t)
        X_out = np.zeros((n, N_E))
        P_out = np.zeros((n, N_E))
        PR = np.zeros((n, len(self.hypotheses)))
        O = np.zeros((n, C.N_OUT))
        ts = self.ekf.sample_dt_s if sample_dt_s is None else float(sample_dt_s)
        frame = frame_log(t, ts, max_gap_factor, max_gap_s)
        for r in self.iter_arrays(t, Z, Uin, valid, x0_truth=x0_truth, chunk=chunk, frame=frame):
            a, b = (int(v) for v in r["rows"])
            X_out[a:b], P_out[a:b], PR[a:b], O[a:b] = r["x"], r["P_diag"], r["prob"], r["out"]
            if progress is not None:
                progress.update(b - a)
        return {"t_s": t, "x": X_out, "P_diag": P_out, "prob": PR, "out": O, "source_row": np.arange(n),
                "segment_starts": frame.segment_starts}

    def run_log(self, log: pd.DataFrame, x0_truth: np.ndarray | None = None,
                max_gap_s: float | None = DEFAULT_MAX_GAP_S) -> pd.DataFrame:
        """Estimates for a sensor-log DataFrame (:data:`friction_env.physics.sensors.LOG_COLUMNS`)."""
        t, Z, valid, Uin = log_arrays(log)
        return results_frame(self.run_arrays(t, Z, Uin, valid, x0_truth=x0_truth, max_gap_s=max_gap_s),
                             self.hypotheses)


def log_arrays(log: pd.DataFrame | Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, z, valid, inputs) from a sensor-log frame (or a mapping of column arrays). A channel is
    invalid at a sample where it is not finite or its ``valid_omega_<w>`` flag is 0; such samples
    are zeroed (never used)."""
    from ..physics.sensors import INPUT_NAMES, Z_NAMES

    def col(c: str, dtype: Any = float) -> np.ndarray:
        v = log[c]
        return v.to_numpy(dtype=dtype) if hasattr(v, "to_numpy") else np.asarray(v, dtype=dtype)

    Z = np.column_stack([col(c) for c in Z_NAMES])
    valid = np.isfinite(Z)
    Z = np.where(valid, Z, 0.0)
    for i, w in enumerate(D.WHEELS):
        c = f"valid_omega_{w}"
        if c in log:
            valid[:, 2 + i] &= col(c, bool)
    Uin = np.column_stack([col(c) for c in INPUT_NAMES])
    if "drive_torque_Nm" in log:
        Uin = np.column_stack([Uin, col("drive_torque_Nm")])
    return col("t_s"), Z, valid, Uin


STATE_COLUMNS = ["vx_hat_mps", "vy_hat_mps", "r_hat_radps", "p_hat_radps", "phi_hat_rad"] + \
    [f"omega_{w}_hat_radps" for w in D.WHEELS] + [f"Fx_{w}_hat_N" for w in D.WHEELS] + \
    ["Fy_f_hat_N", "Fy_r_hat_N"] + [f"dFx_{w}_hat_Nps" for w in D.WHEELS] + ["dFy_f_hat_Nps", "dFy_r_hat_Nps"]


def prob_column(mu: float) -> str:
    return f"prob_mu_{mu:.2f}"


def results_columns(hyps: Sequence[float] | np.ndarray) -> list[str]:
    """The output column names of the offline estimator, in order (see docs/estimation.md)."""
    cols = ["t_s", *STATE_COLUMNS]
    for w in D.WHEELS:
        cols += [f"slip_{w}_hat", f"alpha_{w}_hat_rad", f"v_{w}_hat_mps", f"Fz_{w}_hat_N"]
    cols += ["mu_hat", "mu_std", "mu_lo90", "mu_hi90", "mismatch", "fit_quality"]
    cols += [prob_column(h) for h in hyps]
    return cols + ["nis", "nis_dof", "diverged"]


def results_arrays(res: Mapping[str, np.ndarray], hyps: Sequence[float] | np.ndarray,
                   columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """The output columns (:func:`results_columns`, or ``columns`` of them, in their order) as 1-D
    arrays (views where possible) of a :meth:`Estimator.run_arrays` / ``iter_arrays`` result."""
    O = res["out"]
    src: dict[str, Any] = {"t_s": lambda: res["t_s"]}
    for j, c in enumerate(STATE_COLUMNS):
        src[c] = lambda j=j: res["x"][:, j]
    for i, w in enumerate(D.WHEELS):
        src[f"slip_{w}_hat"] = lambda i=i: O[:, C.O_S + i]
        src[f"alpha_{w}_hat_rad"] = lambda i=i: O[:, C.O_ALPHA + i]
        src[f"v_{w}_hat_mps"] = lambda i=i: O[:, C.O_V + i]
        src[f"Fz_{w}_hat_N"] = lambda i=i: O[:, C.O_FZ + i]
    src["mu_hat"] = lambda: O[:, C.O_MU_HAT]
    src["mu_std"] = lambda: O[:, C.O_MU_STD]
    src["mu_lo90"] = lambda: O[:, C.O_MU_LO90]
    src["mu_hi90"] = lambda: O[:, C.O_MU_HI90]
    src["mismatch"] = lambda: O[:, C.O_MISMATCH].astype(bool)
    src["fit_quality"] = lambda: O[:, C.O_FIT]
    for j, h in enumerate(hyps):
        src[prob_column(h)] = lambda j=j: res["prob"][:, j]
    src["nis"] = lambda: O[:, C.O_NIS]
    src["nis_dof"] = lambda: O[:, C.O_NIS_DOF]
    src["diverged"] = lambda: O[:, C.O_DIVERGED].astype(bool)
    names = list(src) if columns is None else list(columns)
    return {c: src[c]() for c in names}


def results_frame(res: Mapping[str, np.ndarray], hyps: Sequence[float] | np.ndarray) -> pd.DataFrame:
    """Documented output columns of the offline estimator (see docs/estimation.md)."""
    import pandas as pd

    return pd.DataFrame(results_arrays(res, hyps))
