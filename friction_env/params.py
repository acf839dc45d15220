"""Vehicle parameter sets (report Table 1) and the flat array the compiled core reads.

Field names carry their units; each docstring line ties a field to its Table 1 symbol.
Every value that Table 1 does not give is listed, with its source or derivation, in
``docs/parameter-provenance.md``.

Conventions (the report's Fig. 5 is lost; these are deduced from eqs. A.1-A.13):

* body axes: x forward, y left, z up; yaw rate r positive counter-clockwise;
* roll angle phi positive when the body rolls towards the right (outward in a left
  turn), which is the sign that makes eq. (A.4) statically stable;
* tyre longitudinal force Fx positive as a *braking* force (it spins the wheel up in
  eq. (A.6) and enters eq. (A.10) with a minus sign); tyre lateral force Fy positive
  to the left in the wheel frame;
* Table 1's unsprung masses m_uf, m_ur are per axle: total mass
  m = m_s + m_uf + m_ur (1467.6 kg for the field car, a 1994 Taurus's curb mass).
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._validate import ConfigError, check_finite, check_positive, check_range, reject_unknown_keys

G_MPS2 = 9.80665
AIR_DENSITY_KGPM3 = 1.225

# ----------------------------------------------------------------------------------
# Flat parameter vector layout read by the compiled core (friction_env.dynamics).
# ----------------------------------------------------------------------------------
P_M = 0  # total mass m [kg]
P_MS = 1  # sprung mass m_s [kg]
P_MUF = 2
P_MUR = 3
P_LF = 4
P_LR = 5
P_H = 6  # roll axis to sprung cg h [m]
P_TF = 7
P_TR = 8
P_RW = 9
P_HF = 10
P_HR = 11
P_IZZ = 12
P_IXZ = 13
P_IXXS = 14
P_IW = 15
P_KPHI_F = 16
P_KPHI_R = 17
P_CPHI_F = 18
P_CPHI_R = 19
P_EPS_F = 20
P_EPS_R = 21
P_KXF = 22
P_KYF = 23
P_KMF = 24
P_KXR = 25
P_KYR = 26
P_KMR = 27
P_HCG = 28  # total cg height (derived) [m]
P_G = 29
P_TAU_B = 30
P_FRONT_FRAC = 31
P_DRAG = 32  # 0.5 rho Cd A [N s^2/m^2]
P_TAU_LT = 33
P_TAU_CS = 34
P_V_LOW = 35
# inverse of the constant 3x3 mass matrix coupling (vy_dot, r_dot, p_dot), eqs. A.2-A.4
P_MINV = 36  # 9 entries, row-major
P_FZ0_F = 45  # static normal force per front wheel [N] (derived)
P_FZ0_R = 46
P_MSF_FRAC = 47  # share of the sprung mass carried by the front axle (derived)
# road and air (set per car by the caller, not vehicle properties): grade angle theta with
# tan(theta) = grade (uphill positive), headwind speed [m/s]
P_GRADE_SIN = 48
P_GRADE_COS = 49
P_WIND = 50
P_V_LOCK = 51  # slip denominator floor for a wheel held locked by its brake [m/s]
N_PARAMS = 52


@dataclass(frozen=True)
class VehicleParams:
    """An 8-DOF vehicle (report Appendix A). Lengths m, masses kg, inertias kg m^2."""

    name: str
    L_f_m: float  #: cg to front axle, Table 1 L_f
    L_r_m: float  #: cg to rear axle, Table 1 L_r
    e_m: float  #: sprung-mass cg to vehicle cg (longitudinal, positive rearward), Table 1 e
    h_m: float  #: roll axis to sprung-mass cg, Table 1 h
    t_f_m: float  #: front track width, Table 1 t_f
    t_r_m: float  #: rear track width, Table 1 t_r
    R_w_m: float  #: wheel radius (= unsprung cg heights h_uf, h_ur), Table 1 R_w
    h_f_m: float  #: front roll-centre height, Table 1 h_f
    h_r_m: float  #: rear roll-centre height, Table 1 h_r
    mass_sprung_kg: float  #: Table 1 m_s
    mass_unsprung_front_kg: float  #: per axle, Table 1 m_uf
    mass_unsprung_rear_kg: float  #: per axle, Table 1 m_ur
    I_zz_kgm2: float  #: yaw inertia, Table 1 I_zz
    I_xz_kgm2: float  #: roll-yaw product of inertia, Table 1 I_xz
    I_w_kgm2: float  #: wheel spin inertia, Table 1 I_w
    I_xxs_kgm2: float  #: sprung-mass roll inertia about the roll axis, Table 1 I_xxs
    # ---- not in Table 1: see docs/parameter-provenance.md ----
    roll_stiffness_front_Nm_per_rad: float = 28_000.0
    roll_stiffness_rear_Nm_per_rad: float = 18_700.0
    roll_damping_front_Nms_per_rad: float = 1_660.0
    roll_damping_rear_Nms_per_rad: float = 1_110.0
    roll_steer_front_rad_per_rad: float = -0.05  #: eps_f, eq. (A.14)
    roll_steer_rear_rad_per_rad: float = 0.05  #: eps_r, eq. (A.15)
    compliance_steer_Fx_front_rad_per_N: float = -1.0e-7  #: K_xf, eq. (A.16)
    compliance_steer_Fy_front_rad_per_N: float = -1.5e-6  #: K_yf
    compliance_steer_Mz_front_rad_per_Nm: float = 2.0e-5  #: K_mf
    compliance_steer_Fx_rear_rad_per_N: float = -5.0e-8  #: K_xr
    compliance_steer_Fy_rear_rad_per_N: float = 3.0e-7  #: K_yr
    compliance_steer_Mz_rear_rad_per_Nm: float = 5.0e-6  #: K_mr
    brake_time_constant_s: float = 0.1  #: report App. A: first-order brakes, tau = 0.1 s
    brake_front_fraction: float = 0.7  #: report App. A: 70 % front / 30 % rear
    drag_area_m2: float = 0.69  #: C_d A
    load_transfer_lag_s: float = 0.02
    compliance_steer_lag_s: float = 0.01
    slip_low_speed_mps: float = 3.0  #: regularising speed in the slip denominators
    #: slip denominator floor of a wheel held still by its brake (omega = 0): small, so that a
    #: braked car on a grade creeps by millimetres, not centimetres, per second
    slip_lock_speed_mps: float = 0.25

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError("name must be a non-empty string")
        positive = [
            ("L_f_m", "m"), ("L_r_m", "m"), ("h_m", "m"), ("t_f_m", "m"), ("t_r_m", "m"),
            ("R_w_m", "m"), ("mass_sprung_kg", "kg"), ("mass_unsprung_front_kg", "kg"),
            ("mass_unsprung_rear_kg", "kg"), ("I_zz_kgm2", "kg m^2"), ("I_w_kgm2", "kg m^2"),
            ("I_xxs_kgm2", "kg m^2"), ("brake_time_constant_s", "s"),
            ("load_transfer_lag_s", "s"), ("compliance_steer_lag_s", "s"),
            ("slip_low_speed_mps", "m/s"), ("slip_lock_speed_mps", "m/s"),
        ]
        for fname, unit in positive:
            check_positive(fname, getattr(self, fname), unit)
        for fname in ("roll_stiffness_front_Nm_per_rad", "roll_stiffness_rear_Nm_per_rad",
                      "roll_damping_front_Nms_per_rad", "roll_damping_rear_Nms_per_rad",
                      "drag_area_m2", "I_xz_kgm2"):
            check_range(fname, getattr(self, fname), 0.0, None)
        for fname in ("e_m", "h_f_m", "h_r_m", "roll_steer_front_rad_per_rad",
                      "roll_steer_rear_rad_per_rad", "compliance_steer_Fx_front_rad_per_N",
                      "compliance_steer_Fy_front_rad_per_N", "compliance_steer_Mz_front_rad_per_Nm",
                      "compliance_steer_Fx_rear_rad_per_N", "compliance_steer_Fy_rear_rad_per_N",
                      "compliance_steer_Mz_rear_rad_per_Nm"):
            check_finite(fname, getattr(self, fname))
        check_range("brake_front_fraction", self.brake_front_fraction, 0.0, 1.0)
        check_range("roll_steer_front_rad_per_rad", self.roll_steer_front_rad_per_rad, -1.0, 1.0)
        check_range("roll_steer_rear_rad_per_rad", self.roll_steer_rear_rad_per_rad, -1.0, 1.0)
        # roll must be statically stable: total roll stiffness above the gravity term m_s g h
        k_tot = self.roll_stiffness_front_Nm_per_rad + self.roll_stiffness_rear_Nm_per_rad
        k_min = self.mass_sprung_kg * G_MPS2 * self.h_m
        if k_tot <= k_min:
            raise ConfigError(
                f"roll_stiffness_front_Nm_per_rad + roll_stiffness_rear_Nm_per_rad = {k_tot:g} "
                f"N m/rad must exceed m_s g h = {k_min:g} N m/rad (roll would be unstable)"
            )
        # Sylvester: with m, I_zz > 0 the (vy, r, p) mass matrix of eqs. A.2-A.4 is positive
        # definite iff det > 0, i.e. I_xxs > (m_s h)^2 / m + I_xz^2 / I_zz
        need_h = (self.mass_sprung_kg * self.h_m) ** 2 / self.mass_total_kg
        need_xz = self.I_xz_kgm2**2 / self.I_zz_kgm2
        if self.I_xxs_kgm2 <= need_h + need_xz:
            raise ConfigError(
                f"I_xxs_kgm2 = {self.I_xxs_kgm2:g} kg m^2 must exceed (m_s h)^2 / m + I_xz^2 / I_zz = "
                f"{need_h + need_xz:g} kg m^2 ({need_h:g} from mass_sprung_kg x h_m, {need_xz:g} from I_xz_kgm2): "
                "otherwise the (vy, r, p) mass matrix of eqs. A.2-A.4 is not positive definite"
            )

    # ---------------------------------------------------------------- derived values
    @property
    def wheelbase_m(self) -> float:
        return self.L_f_m + self.L_r_m

    @property
    def mass_total_kg(self) -> float:
        """m = m_s + m_uf + m_ur (Table 1 unsprung masses are per axle)."""
        return self.mass_sprung_kg + self.mass_unsprung_front_kg + self.mass_unsprung_rear_kg

    @property
    def sprung_cg_from_front_axle_m(self) -> float:
        return self.L_f_m + self.e_m

    @property
    def roll_axis_height_at_sprung_cg_m(self) -> float:
        """Roll axis through the two roll centres, evaluated under the sprung cg."""
        frac = self.sprung_cg_from_front_axle_m / self.wheelbase_m
        return self.h_f_m + (self.h_r_m - self.h_f_m) * frac

    @property
    def sprung_cg_height_m(self) -> float:
        return self.roll_axis_height_at_sprung_cg_m + self.h_m

    @property
    def cg_height_m(self) -> float:
        """Total cg height: sprung cg (roll axis + h) and unsprung masses at R_w."""
        m_u = self.mass_unsprung_front_kg + self.mass_unsprung_rear_kg
        return (self.mass_sprung_kg * self.sprung_cg_height_m + m_u * self.R_w_m) / self.mass_total_kg

    @property
    def sprung_front_fraction(self) -> float:
        return 1.0 - self.sprung_cg_from_front_axle_m / self.wheelbase_m

    @property
    def static_wheel_loads_N(self) -> tuple[float, float, float, float]:
        w = self.mass_total_kg * G_MPS2
        f = w * self.L_r_m / self.wheelbase_m / 2.0
        r = w * self.L_f_m / self.wheelbase_m / 2.0
        return (f, f, r, r)

    @property
    def valve_shares(self) -> np.ndarray:
        """Per-wheel (fl, fr, rl, rr) share of a total brake torque Tb through the proportioning
        valve (report App. A: 70 % front, 30 % rear, split equally on each axle)."""
        return valve_shares(self.brake_front_fraction)

    def mass_matrix(self) -> np.ndarray:
        """Constant matrix M with M @ [vy_dot, r_dot, p_dot] = rhs of eqs. A.2-A.4."""
        m, ms, h = self.mass_total_kg, self.mass_sprung_kg, self.h_m
        return np.array(
            [
                [m, 0.0, -ms * h],
                [0.0, self.I_zz_kgm2, -self.I_xz_kgm2],
                [-ms * h, -self.I_xz_kgm2, self.I_xxs_kgm2],
            ]
        )

    def mass_matrix_det(self) -> float:
        return float(np.linalg.det(self.mass_matrix()))

    def replace(self, **changes: Any) -> VehicleParams:
        return dataclasses.replace(self, **changes)

    def to_array(self) -> np.ndarray:
        """Flat float64 vector read by the compiled core (layout: the P_* constants)."""
        p = np.zeros(N_PARAMS)
        p[P_M] = self.mass_total_kg
        p[P_MS] = self.mass_sprung_kg
        p[P_MUF] = self.mass_unsprung_front_kg
        p[P_MUR] = self.mass_unsprung_rear_kg
        p[P_LF] = self.L_f_m
        p[P_LR] = self.L_r_m
        p[P_H] = self.h_m
        p[P_TF] = self.t_f_m
        p[P_TR] = self.t_r_m
        p[P_RW] = self.R_w_m
        p[P_HF] = self.h_f_m
        p[P_HR] = self.h_r_m
        p[P_IZZ] = self.I_zz_kgm2
        p[P_IXZ] = self.I_xz_kgm2
        p[P_IXXS] = self.I_xxs_kgm2
        p[P_IW] = self.I_w_kgm2
        p[P_KPHI_F] = self.roll_stiffness_front_Nm_per_rad
        p[P_KPHI_R] = self.roll_stiffness_rear_Nm_per_rad
        p[P_CPHI_F] = self.roll_damping_front_Nms_per_rad
        p[P_CPHI_R] = self.roll_damping_rear_Nms_per_rad
        p[P_EPS_F] = self.roll_steer_front_rad_per_rad
        p[P_EPS_R] = self.roll_steer_rear_rad_per_rad
        p[P_KXF] = self.compliance_steer_Fx_front_rad_per_N
        p[P_KYF] = self.compliance_steer_Fy_front_rad_per_N
        p[P_KMF] = self.compliance_steer_Mz_front_rad_per_Nm
        p[P_KXR] = self.compliance_steer_Fx_rear_rad_per_N
        p[P_KYR] = self.compliance_steer_Fy_rear_rad_per_N
        p[P_KMR] = self.compliance_steer_Mz_rear_rad_per_Nm
        p[P_HCG] = self.cg_height_m
        p[P_G] = G_MPS2
        p[P_TAU_B] = self.brake_time_constant_s
        p[P_FRONT_FRAC] = self.brake_front_fraction
        p[P_DRAG] = 0.5 * AIR_DENSITY_KGPM3 * self.drag_area_m2
        p[P_TAU_LT] = self.load_transfer_lag_s
        p[P_TAU_CS] = self.compliance_steer_lag_s
        p[P_V_LOW] = self.slip_low_speed_mps
        p[P_MINV : P_MINV + 9] = np.linalg.inv(self.mass_matrix()).ravel()
        fz = self.static_wheel_loads_N
        p[P_FZ0_F] = fz[0]
        p[P_FZ0_R] = fz[2]
        p[P_MSF_FRAC] = self.sprung_front_fraction
        p[P_GRADE_SIN] = 0.0
        p[P_GRADE_COS] = 1.0
        p[P_WIND] = 0.0
        p[P_V_LOCK] = self.slip_lock_speed_mps
        return p

    def without_steer_effects(self) -> VehicleParams:
        """The same car with roll steer and compliance steer switched off."""
        return self.replace(
            roll_steer_front_rad_per_rad=0.0,
            roll_steer_rear_rad_per_rad=0.0,
            compliance_steer_Fx_front_rad_per_N=0.0,
            compliance_steer_Fy_front_rad_per_N=0.0,
            compliance_steer_Mz_front_rad_per_Nm=0.0,
            compliance_steer_Fx_rear_rad_per_N=0.0,
            compliance_steer_Fy_rear_rad_per_N=0.0,
            compliance_steer_Mz_rear_rad_per_Nm=0.0,
        )


MAX_GRADE = 0.3  #: |grade| limit (30 %): steeper than any public road
MAX_WIND_MPS = 40.0


def set_road_and_air(p: np.ndarray, grade: float = 0.0, headwind_mps: float = 0.0) -> np.ndarray:
    """Write a road grade (rise over run, uphill positive, |grade| <= 0.3) and a headwind speed
    [m/s] (|w| <= 40, negative: tailwind) into a parameter vector, in place; returns it."""
    from ._validate import check_range

    g = check_range("grade", grade, -MAX_GRADE, MAX_GRADE)
    w = check_range("headwind_mps", headwind_mps, -MAX_WIND_MPS, MAX_WIND_MPS, unit="m/s")
    th = float(np.arctan(g))
    p[P_GRADE_SIN] = float(np.sin(th))
    p[P_GRADE_COS] = float(np.cos(th))
    p[P_WIND] = w
    return p


def valve_shares(front_fraction: float) -> np.ndarray:
    """(fl, fr, rl, rr) shares of a total brake torque for a given front fraction."""
    f = float(front_fraction)
    return np.array([0.5 * f, 0.5 * f, 0.5 * (1.0 - f), 0.5 * (1.0 - f)])


#: 1990 Ford Taurus simulation model, Table 1 "Simulation model" column.
TAURUS_1990_SIM = VehicleParams(
    name="taurus-1990-sim",
    L_f_m=1.2, L_r_m=1.5, e_m=0.198, h_m=0.183, t_f_m=1.56, t_r_m=1.54, R_w_m=0.32,
    h_f_m=0.277, h_r_m=0.017, mass_sprung_kg=1702.0, mass_unsprung_front_kg=81.2,
    mass_unsprung_rear_kg=91.6, I_zz_kgm2=2526.0, I_xz_kgm2=61.7, I_w_kgm2=1.07,
    I_xxs_kgm2=489.0,
    # roll gradient 4 deg/g: K_phi = m_s g h (1 + 1/0.0698) split 60/40; zeta = 0.3
    roll_stiffness_front_Nm_per_rad=28_000.0, roll_stiffness_rear_Nm_per_rad=18_700.0,
    roll_damping_front_Nms_per_rad=1_660.0, roll_damping_rear_Nms_per_rad=1_110.0,
)

#: 1994 Ford Taurus field-test vehicle (VRTC), Table 1 "Field test vehicle" column.
TAURUS_1994_FIELD = VehicleParams(
    name="taurus-1994-field",
    L_f_m=0.92, L_r_m=1.77, e_m=-0.033, h_m=0.47, t_f_m=1.56, t_r_m=1.53, R_w_m=0.31,
    h_f_m=0.13, h_r_m=0.11, mass_sprung_kg=1290.0, mass_unsprung_front_kg=98.1,
    mass_unsprung_rear_kg=79.5, I_zz_kgm2=2798.0, I_xz_kgm2=0.0, I_w_kgm2=0.99,
    I_xxs_kgm2=683.0,
    # roll gradient 5 deg/g: K_phi = m_s g h (1 + 1/0.0873), split 60/40; zeta = 0.3
    roll_stiffness_front_Nm_per_rad=44_500.0, roll_stiffness_rear_Nm_per_rad=29_700.0,
    roll_damping_front_Nms_per_rad=2_455.0, roll_damping_rear_Nms_per_rad=1_637.0,
)

#: The simulation car fully loaded (four passengers and luggage, +350 kg sprung), for the
#: report's Fig. 11-12 robustness study: the estimation model assumes this while the truth is
#: driver-only. Derivation in docs/parameter-provenance.md.
TAURUS_1990_SIM_FULL_LOAD = TAURUS_1990_SIM.replace(
    name="taurus-1990-sim-full-load", mass_sprung_kg=2052.0, L_f_m=1.30, L_r_m=1.40, h_m=0.213,
    I_zz_kgm2=2905.0, I_xxs_kgm2=538.0,
)

VEHICLES: dict[str, VehicleParams] = {
    TAURUS_1990_SIM.name: TAURUS_1990_SIM,
    TAURUS_1994_FIELD.name: TAURUS_1994_FIELD,
    TAURUS_1990_SIM_FULL_LOAD.name: TAURUS_1990_SIM_FULL_LOAD,
}


def vehicle_from_mapping(data: Mapping[str, Any], where: str = "vehicle mapping") -> VehicleParams:
    """Build a vehicle from a mapping with VehicleParams' field names.

    An optional ``base`` key names a registered vehicle whose values fill the fields the
    mapping leaves out; without it every Table 1 field is required.
    """
    data = dict(data)
    base_name = data.pop("base", None)
    reject_unknown_keys(VehicleParams, data, where)
    if base_name is not None:
        base = get_vehicle(str(base_name))
        merged = dataclasses.asdict(base)
        merged.update(data)
        if "name" not in data:
            merged["name"] = f"{base.name}-custom"
        data = merged
    required = [f.name for f in dataclasses.fields(VehicleParams)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    missing = [k for k in required if k not in data]
    if missing:
        raise ConfigError(f"missing required key(s) {missing} in {where}")
    return VehicleParams(**data)


def load_vehicle(path: str | pathlib.Path) -> VehicleParams:
    """Load a vehicle from a TOML (``.toml``) or JSON (``.json``) file."""
    p = pathlib.Path(path)
    if not p.is_file():
        raise ConfigError(f"vehicle file {str(p)!r} does not exist")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"vehicle file {str(p)!r} cannot be read as UTF-8 text ({e})") from None
    if p.suffix.lower() == ".toml":
        try:
            import tomllib
        except ModuleNotFoundError:  # pragma: no cover - Python 3.10
            import tomli as tomllib  # type: ignore[no-redef]
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"vehicle file {str(p)!r} is not valid TOML ({e}); fix the file") from None
    elif p.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ConfigError(f"vehicle file {str(p)!r} is not valid JSON ({e}); fix the file") from None
    else:
        raise ConfigError(f"vehicle file {str(p)!r}: suffix must be .toml or .json")
    if not isinstance(data, dict):
        raise ConfigError(f"vehicle file {str(p)!r} must hold a table/object at top level")
    return vehicle_from_mapping(data, where=f"vehicle file {str(p)!r}")


def get_vehicle(vehicle: str | pathlib.Path | VehicleParams) -> VehicleParams:
    """Resolve a registered name, a TOML/JSON path or a VehicleParams instance."""
    if isinstance(vehicle, VehicleParams):
        return vehicle
    if isinstance(vehicle, (str, pathlib.Path)):
        key = str(vehicle)
        if key in VEHICLES:
            return VEHICLES[key]
        if key.endswith((".toml", ".json")):
            return load_vehicle(key)
        raise ConfigError(f"vehicle = {key!r} is unknown; allowed: {sorted(VEHICLES)} or a .toml/.json file")
    raise ConfigError(f"vehicle must be a name, a file path or VehicleParams, got {type(vehicle).__name__}")


__all__ = [
    "VehicleParams", "TAURUS_1990_SIM", "TAURUS_1994_FIELD", "VEHICLES", "get_vehicle",
    "load_vehicle", "vehicle_from_mapping", "G_MPS2",
]
