"""``friction_env/Highway-v0``: highway-env's multi-lane highway (``HighwayEnvFast``) around our ego.

**State: first slice of tracker issue 11** (docs/highway.md): the ego is the shared stack (8-DOF
truth at 1 kHz, sensors, EKF + mu identification, actuators) stepped inside highway-env's
simulation; traffic is highway-env's IDM/MOBIL with its acceleration limited by the friction under
each vehicle; friction stretches run along the road across all lanes. Not yet: per-lane stretches,
rendering of the stretches, the decision parameters in the observation, the lane-change agents,
``benchmarks highway``.

Coordinates: highway-env's x along the road and y to the right (lane k at y = 4 k m), heading
clockwise; the stack's X is highway-env's x, its Y = -y and its yaw = -heading (left-handed
conversion), so a distance patch of the stack's road *is* a stretch at highway-env's x.

## Action

highway-env's action types, realised through our actuators: ``DiscreteMetaAction`` (highway-env's
own lane and speed controllers compute a steering angle and an acceleration, as for its
``MDPVehicle``) or ``ContinuousAction`` ([acceleration, steering] mapped by highway-env's ranges).
The acceleration goes to the stack's slip-capped acceleration controller, the steering angle to the
front wheels (sign converted).

## Observation

highway-env's ``Kinematics`` observation of the traffic (its config), flattened, followed by the
ego features of the observation mode, each scaled as listed in ``EGO_FEATURES``: ``estimated`` (EKF
speed and acceleration, the mu posterior's mean, spread and 90 % interval), ``oracle`` (the truth:
speed, acceleration, the mean peak mu under the wheels, spread 0), ``assumed`` (EKF, mu fixed at
``assumed_mu``).

## Rewards, episode end, info

highway-env's (``HighwayEnv._reward``, crash = termination, ``duration`` truncation); ``info`` keeps
highway-env's keys and adds ``mu_true``, ``mu_hat``, ``mu_std``, ``mu_obs``, ``cost`` (1 on a
crash), ``ego_x_m`` and the decision parameters as observed (``front_gap_m``,
``closing_speed_mps``, ``brake_ratio``, ``brake_ratio_band``, ``stopping_distance_m``,
``stopping_distance_band_m``).

## Arguments

``gym.make("friction_env/Highway-v0", config={...highway-env keys...}, road=..., obs_mode=...,
assumed_mu=..., vehicle=..., tire=..., control_dt_s=..., traffic_efficiency=...)``. highway-env's
``simulation_frequency`` must make 1 / frequency a whole number of control periods (default 5 Hz:
8 periods of 25 ms).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from .. import dynamics as D
from .._validate import ConfigError, check_range
from ..estimation import core as EC
from ..estimation.decision import stopping_distance_core
from ..estimation.ekf_core import E_VX
from ..params import G_MPS2
from ..road import ConstantRoad, DistancePatchRoad, as_road
from ..stack import StackConfig, VehicleStack
from ..stack import loops as L
from ..surfaces import SURFACE_CODE_BASE, SURFACES, surface_peak
from . import following_core as FC

try:  # highway-env is an optional dependency (the ``rl`` and ``dev`` extras)
    from highway_env.envs.common.action import ContinuousAction
    from highway_env.envs.highway_env import HighwayEnvFast
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.controller import MDPVehicle
    from highway_env.vehicle.kinematics import Vehicle
except ImportError as _e:  # pragma: no cover
    raise ImportError("friction_env/Highway-v0 needs highway-env >= 1.10 (pip install 'friction_env[rl]')") from _e

OBS_MODES = ("estimated", "oracle", "assumed")
#: the ego features appended to highway-env's observation: (name, scale)
EGO_FEATURES = (("ego_speed_mps", 40.0), ("ego_accel_mps2", 10.0), ("mu", 1.5), ("mu_std", 1.0),
                ("mu_lo90", 1.5), ("mu_hi90", 1.5), ("front_gap_m", 100.0), ("front_closing_mps", 30.0),
                ("brake_ratio", 1.0), ("brake_ratio_lo", 1.0), ("brake_ratio_hi", 1.0),
                ("stopping_distance_m", 100.0), ("stopping_distance_lo_m", 100.0), ("stopping_distance_hi_m", 100.0))
#: the range the front-vehicle features report when no vehicle is ahead in the ego's lane [m]
FRONT_RANGE_M = 200.0


class FrictionMap:
    """Peak friction along highway x of a road (a constant or a DistancePatchRoad): the value a
    traffic vehicle's acceleration is limited by. A library surface's peak is its curve's at the
    vehicle's speed; a plain value is itself. The same road, packed the same way, drives the ego's
    truth (its wheels' contact points)."""

    def __init__(self, road: Any):
        r = as_road(road)
        if not isinstance(r, (ConstantRoad, DistancePatchRoad)):
            raise ConfigError(f"road: a friction value, a surface name or a DistancePatchRoad; got {type(r).__name__}")
        packed = r.pack()
        self.breaks = [float(b) for b in packed.breaks]
        self.codes = [float(c) for c in packed.left]

    def peak_mu(self, x_m: float, v_mps: float) -> float:
        code = self.codes[bisect.bisect_right(self.breaks, x_m)]
        if code >= SURFACE_CODE_BASE:
            return float(surface_peak(int(code - SURFACE_CODE_BASE + 0.5), max(v_mps, 0.0))[0])
        return code


@dataclass(frozen=True)
class HighwayFrictionConfig:
    """Our keys of Highway-v0 (highway-env's own stay in its ``config`` dict)."""

    road: Any = 0.85
    obs_mode: str = "estimated"
    assumed_mu: float = 0.85
    vehicle: Any = "taurus-1990-sim"
    tire: Any = "sti"
    control_dt_s: float = 0.025
    traffic_efficiency: float = 0.9

    def __post_init__(self) -> None:
        r = as_road(self.road)
        if not isinstance(r, (ConstantRoad, DistancePatchRoad)):
            raise ConfigError(f"road: a friction value, a surface name ({', '.join(SURFACES)}) or a "
                              f"DistancePatchRoad along highway x; got {type(r).__name__}")
        object.__setattr__(self, "road", r)
        if self.obs_mode not in OBS_MODES:
            raise ConfigError(f"obs_mode = {self.obs_mode!r}; allowed: {list(OBS_MODES)}")
        check_range("assumed_mu", self.assumed_mu, 0.0, 1.5, lo_open=True)
        check_range("traffic_efficiency", self.traffic_efficiency, 0.0, 1.0, lo_open=True)


class _StackDriven:
    """Mixin for a highway-env vehicle whose motion comes from a :class:`VehicleStack` (car 0)."""

    stack: VehicleStack
    crashed: bool
    impact: Any
    action: dict

    def bind_stack(self, stack: VehicleStack, obs_mode: str, assumed_mu: float) -> None:
        """The stack (car 0) this vehicle's motion comes from; the obs mode sets the accel
        controller's feedback (oracle: the truth) and the mu its slip cap trusts."""
        self.stack = stack
        self.feedback = "true" if obs_mode == "oracle" else "estimated"
        self.cap_mode = {"estimated": L.CAP_ESTIMATED, "oracle": L.CAP_TRUE, "assumed": L.CAP_FIXED}[obs_mode]
        self.cap_value = float(assumed_mu)
        self._bufs = (np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))

    def step(self, dt: float) -> None:  # overrides highway-env's kinematic bicycle
        st = self.stack
        n = int(round(dt / st.dt))
        if abs(n * st.dt - dt) > 1e-9 or n < 1:
            raise ConfigError(f"simulation step {dt:g} s is not a whole number of control periods ({st.dt:g} s); "
                              "choose simulation_frequency accordingly")
        act = self.action
        a = -8.0 if self.crashed else float(act["acceleration"])
        steer = 0.0 if self.crashed else -float(act["steering"])
        a_req, st_req, acc, cap = self._bufs
        a_req[0] = a
        st_req[0] = steer
        # n control periods in one compiled call (accel controller + stack step each period)
        L.accel_periods(n, st.active_index(), a_req, st_req, self.cap_mode, self.cap_value, acc, cap,
                        st.accel_args(self.feedback), st.step_args())
        x = st.X[0]
        self.position = np.array([x[D.X_X], -x[D.X_Y]])  # type: ignore[attr-defined]
        self.heading = -float(x[D.X_PSI])  # type: ignore[attr-defined]
        self.speed = float(math.hypot(x[D.X_VX], x[D.X_VY]))  # type: ignore[attr-defined]
        if self.impact is not None:  # highway-env's collision response
            self.crashed = True
            self.impact = None
        self.on_state_update()  # type: ignore[attr-defined]


class StackVehicle(_StackDriven, Vehicle):
    """The ego for ``ContinuousAction``."""


class StackMDPVehicle(_StackDriven, MDPVehicle):
    """The ego for ``DiscreteMetaAction`` (highway-env's lane and speed controllers)."""


class FrictionIDMVehicle(IDMVehicle):
    """highway-env's IDM/MOBIL traffic with its acceleration limited to +- efficiency x peak mu x g
    at its position: a friction limit on a kinematic model (no sliding, no lateral limit)."""

    friction: FrictionMap = FrictionMap(0.85)
    efficiency: float = 0.9

    def act(self, action: dict | str | None = None) -> None:
        super().act(action)
        if self.crashed:
            return
        lim = self.efficiency * self.friction.peak_mu(float(self.position[0]), float(self.speed)) * G_MPS2
        self.action["acceleration"] = float(np.clip(self.action["acceleration"], -lim, lim))


class FrictionHighwayEnv(HighwayEnvFast):
    __doc__ = __doc__
    observation_type: Any
    controlled_vehicles: list

    def __init__(self, config: dict | None = None, render_mode: str | None = None, **kwargs: Any):
        self.friction = HighwayFrictionConfig(**kwargs)
        f = self.friction
        self.friction_map = FrictionMap(f.road)
        self.stack = VehicleStack(StackConfig(vehicle=f.vehicle, tire=f.tire, road=f.road, v0_mps=25.0,
                                              control_dt_s=f.control_dt_s), 1)
        self._feat_key: tuple | None = None
        self._feat = np.zeros(len(EGO_FEATURES))
        self._episode = -1
        super().__init__(config=config, render_mode=render_mode)

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        cfg["other_vehicles_type"] = "friction_env.envs.highway.FrictionIDMVehicle"
        return cfg

    def define_spaces(self) -> None:
        super().define_spaces()
        self._kin = self.observation_type
        n = int(np.prod(self._kin.space().shape))
        # highway-env's kinematics features are normalised and clipped to [-1, 1] by default (its space
        # says +-inf); with normalize or clip off they are unbounded
        bound = 1.0 if getattr(self._kin, "normalize", False) and getattr(self._kin, "clip", False) else np.inf
        lo = np.concatenate([np.full(n, -bound), np.full(len(EGO_FEATURES), -10.0)]).astype(np.float32)
        self.observation_space = spaces.Box(lo, -lo, dtype=np.float32)
        self.observation_type = _FrictionObservation(self)

    def reset(self, *, seed: int | None = None, options: dict | None = None):  # type: ignore[override]
        if seed is not None:
            self._episode = -1  # a seeded reset replays: the ego's streams restart with the seed
        return super().reset(seed=seed, options=options)

    def _reset(self) -> None:
        hz = self.config["simulation_frequency"]
        per = 1.0 / float(hz) / self.stack.dt
        if abs(per - round(per)) > 1e-9 or round(per) < 1:
            raise ConfigError(f"config['simulation_frequency'] = {hz!r}: 1 / frequency must be a whole number of "
                              f"control periods ({self.stack.dt:g} s): e.g. 5, 8, 10, 20 or 40 Hz")
        super()._reset()

    def _create_vehicles(self) -> None:
        f = self.friction
        super()._create_vehicles()
        for v in self.road.vehicles:  # per instance: two envs in one process may have other roads
            if isinstance(v, FrictionIDMVehicle):
                v.friction = self.friction_map
                v.efficiency = f.traffic_efficiency
        old = self.controlled_vehicles[0]
        cls = StackVehicle if isinstance(self.action_type, ContinuousAction) else StackMDPVehicle
        ego = cls(self.road, old.position.copy(), old.heading, old.speed)
        ego.bind_stack(self.stack, f.obs_mode, f.assumed_mu)
        st = self.stack
        # the ego's noise streams from the reset seed and an episode counter, not from np_random: the
        # traffic is then highway-env's own draw (the same as highway-fast-v0's for the same seed)
        self._episode += 1
        self._feat_key = None
        base = self.np_random_seed if self.np_random_seed is not None else 0
        st.reset(0, int(np.random.SeedSequence([int(base) % 2**63, self._episode]).generate_state(1)[0] % 2**31))
        st.X[0, D.X_X] = float(old.position[0])
        st.X[0, D.X_Y] = -float(old.position[1])
        st.x_start[0] = st.X[0, D.X_X]
        st.active[0] = True
        self.road.vehicles[self.road.vehicles.index(old)] = ego
        self.controlled_vehicles = [ego]

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """highway-env's frame with the friction stretches tinted on the road (the lower the peak mu,
        the stronger the blue) and, top left, a gauge of the ego's mu: the observed value (white bar),
        its 90 % interval (grey band) and the true peak mu (red tick), on a 0-1.2 scale."""
        frame = super().render()
        if frame is None or self.viewer is None:
            return frame
        frame = np.array(frame, copy=True)
        surf = self.viewer.sim_surface
        h, w = frame.shape[:2]
        lanes = int(self.config["lanes_count"])
        y0 = int(np.clip((-2.0 - surf.origin[1]) * surf.scaling, 0, h))
        y1 = int(np.clip((4.0 * (lanes - 1) + 2.0 - surf.origin[1]) * surf.scaling, 0, h))
        edges = [-np.inf] + self.friction_map.breaks + [np.inf]
        v = max(float(self.vehicle.speed), 1.0) if self.vehicle is not None else 20.0
        for k in range(len(edges) - 1):
            xa = int(np.clip((edges[k] - surf.origin[0]) * surf.scaling, 0, w))
            xb = int(np.clip((edges[k + 1] - surf.origin[0]) * surf.scaling, 0, w))
            if xb <= xa or y1 <= y0:
                continue
            mid = 0.5 * (max(edges[k], -1e6) + min(edges[k + 1], 1e6))
            mu = self.friction_map.peak_mu(mid, v)
            alpha = 0.55 * float(np.clip(1.0 - mu / 1.2, 0.0, 1.0))
            tint = np.array([90.0, 160.0, 255.0])
            region = frame[y0:y1, xa:xb].astype(float)
            frame[y0:y1, xa:xb] = ((1.0 - alpha) * region + alpha * tint).astype(np.uint8)
        feat = self.ego_features()
        mu_true = self.true_mu()

        def col(m: float) -> int:
            return 6 + int(np.clip(m / 1.2, 0.0, 1.0) * 120)

        frame[4:16, 6:126] = (40, 40, 40)
        frame[7:13, col(feat[4]):max(col(feat[5]), col(feat[4]) + 1)] = (150, 150, 150)
        frame[9:11, 6:col(feat[2])] = (255, 255, 255)
        frame[4:16, col(mu_true):col(mu_true) + 2] = (230, 40, 40)
        return frame

    def true_mu(self) -> float:
        """The ego's true mu: the mean peak friction under its four wheels."""
        return float(np.mean(self.stack.DG[0, D.D_MU:D.D_MU + 4]))

    def ego_features(self) -> np.ndarray:
        """The ego features (``EGO_FEATURES``, physical units) of the obs mode: speed, acceleration,
        mu with its spread and 90 % interval, then the decision parameters of Following-v0 against
        the vehicle ahead in the ego's lane (highway-env's ``neighbour_vehicles``; the gap bumper to
        bumper from highway-env's positions and lengths, no radar noise yet): the closing speed, the
        brake ratio of eq. (8) with its band (A(mu) at the posterior's 5 and 95 % quantiles; a point
        mu in the oracle and assumed modes collapses it), the stopping distance at the mu."""
        st, f = self.stack, self.friction
        key = (float(st.t[0]), self._episode)
        if self._feat_key == key:  # observe, info and render of one step share one evaluation
            return self._feat.copy()
        point = True
        if f.obs_mode == "oracle":
            mu = self.true_mu()
            base = [float(st.X[0, D.X_VX]), float(st.DG[0, D.D_AX]), mu, 0.0, mu, mu]
        else:
            out = st.OUT[0]
            v, a = float(st.XA[0, E_VX]), float(out[EC.O_AX])
            if f.obs_mode == "assumed":
                m = f.assumed_mu
                base = [v, a, m, 0.0, m, m]
            else:
                base = [v, a, float(out[EC.O_MU_HAT]), float(out[EC.O_MU_STD]), float(out[EC.O_MU_LO90]),
                        float(out[EC.O_MU_HI90])]
                point = False
        v, mu = float(base[0]), float(base[2])
        eta_tab, ps_tab, mus, fzs = st.tables
        if point:
            q05 = q95 = mu
        else:
            q05 = FC.cell_quantile(st.PROB[0], st.hyps, 0.05)
            q95 = FC.cell_quantile(st.PROB[0], st.hyps, 0.95)
        d_hat = max(FC.max_decel(eta_tab, ps_tab, mus, fzs, mu, G_MPS2), 1e-3)
        d_lo = max(FC.max_decel(eta_tab, ps_tab, mus, fzs, q05, G_MPS2), 1e-3)
        d_hi = max(FC.max_decel(eta_tab, ps_tab, mus, fzs, q95, G_MPS2), 1e-3)
        gap, closing = FRONT_RANGE_M, 0.0
        ego = self.vehicle
        if ego is not None and self.road is not None:
            front, _rear = self.road.neighbour_vehicles(ego, ego.lane_index)
            if front is not None:
                gap = min(float(ego.lane_distance_to(front)) - 0.5 * (ego.LENGTH + front.LENGTH), FRONT_RANGE_M)
                closing = float(ego.speed - front.speed)
        vl = max(v - closing, 0.0)
        d_lit = max(v * v - vl * vl, 0.0) / (2.0 * max(gap, 0.1))  # eq. (8): the deceleration the gap asks for
        br = min(d_lit / d_hat, FC.BR_MAX)
        tau, cd = float(st.vehicle.brake_time_constant_s), float(st.cdrag)

        def sd(d: float) -> float:
            return stopping_distance_core(v, d, tau, cd) if v > 0.1 else 0.0

        # the stopping distance with its band: at the posterior's 95 % quantile of mu (shortest) and
        # its 5 % quantile (longest)
        self._feat = np.array(base + [gap, closing, br, min(d_lit / d_hi, FC.BR_MAX), min(d_lit / d_lo, FC.BR_MAX),
                                      sd(d_hat), sd(d_hi), sd(d_lo)])
        self._feat_key = key
        return self._feat.copy()

    def _info(self, obs: np.ndarray, action: Any) -> dict:
        info = super()._info(obs, action)
        out = self.stack.OUT[0]
        info["mu_true"] = self.true_mu()
        info["mu_hat"] = float(out[EC.O_MU_HAT])  # the estimator's, whatever the obs mode
        info["mu_std"] = float(out[EC.O_MU_STD])
        feat = self.ego_features()
        info["mu_obs"] = float(feat[2])
        info["front_gap_m"], info["closing_speed_mps"] = float(feat[6]), float(feat[7])
        info["brake_ratio"] = float(feat[8])
        info["brake_ratio_band"] = (float(feat[9]), float(feat[10]))
        info["stopping_distance_m"] = float(feat[11])
        info["stopping_distance_band_m"] = (float(feat[12]), float(feat[13]))
        info["cost"] = float(self.vehicle.crashed) if self.vehicle is not None else 0.0
        info["ego_x_m"] = float(self.stack.X[0, D.X_X])  # along the road (highway-env's x)
        return info


class _FrictionObservation:
    """highway-env's observation of the traffic, flattened, plus the scaled ego features."""

    def __init__(self, env: FrictionHighwayEnv):
        self.env = env

    def space(self) -> spaces.Space:
        return self.env.observation_space

    def observe(self) -> np.ndarray:
        kin = np.asarray(self.env._kin.observe(), dtype=np.float32).ravel()
        ego = self.env.ego_features() / np.array([s for _n, s in EGO_FEATURES])
        return np.concatenate([kin, np.clip(ego, -10.0, 10.0).astype(np.float32)])


__all__ = ["FrictionHighwayEnv", "FrictionIDMVehicle", "HighwayFrictionConfig", "StackMDPVehicle", "StackVehicle"]
