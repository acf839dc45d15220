"""friction_env: 8-DOF vehicle, hybrid EKF and Bayesian road-friction identification
(after L. R. Ray, *Adaptive Filtering for Advanced Vehicle Control*, 1995), wrapped as
Gymnasium environments."""

from ._validate import ConfigError
from .physics import sensors
from .physics.maneuver import columns, simulate
from .physics.params import TAURUS_1990_SIM, TAURUS_1994_FIELD, VEHICLES, VehicleParams, get_vehicle, load_vehicle
from .physics.profiles import Profile, ramp
from .physics.road import (
    FIG2_ROAD,
    ConstantRoad,
    DistancePatchRoad,
    LaneRoad,
    PiecewiseTimeRoad,
    RandomConstantRoad,
    RandomSurfaceRoad,
    SplitMuRoad,
)
from .physics.surfaces import SURFACES
from .physics.tires import peak_slip, tire_forces

__version__ = "0.1.0"

try:  # registering needs gymnasium (a core dependency); keep the physics importable without it
    from .envs import register_envs as _register

    _register()
except ImportError:  # pragma: no cover
    pass

__all__ = [
    "ConfigError", "TAURUS_1990_SIM", "TAURUS_1994_FIELD", "VEHICLES", "VehicleParams", "get_vehicle",
    "load_vehicle", "Profile", "ramp", "FIG2_ROAD", "ConstantRoad", "DistancePatchRoad", "LaneRoad",
    "PiecewiseTimeRoad", "RandomConstantRoad", "RandomSurfaceRoad", "SURFACES", "SplitMuRoad", "columns", "simulate",
    "peak_slip",
    "tire_forces", "sensors",
]
