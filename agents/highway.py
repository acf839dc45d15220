"""Ego agents for ``friction_env/Highway-v0`` with ``{"action": {"type": "LaneAccelAction"}}``.

They read the observation by feature name (``env.unwrapped.obs_layout``: Following-v0's features
against the vehicle ahead in the ego's lane, then the lanes beside it) and return
``[acceleration, lane]`` in the action type's convention (a > 0: a x the range's upper end, a < 0:
-a x its lower end; lane < -1/3 left, > 1/3 right).

- :class:`HighwayBrakeRatioLogic` (uses mu): the report's brake-ratio logic in its lane
  (:class:`~agents.following.BrakeRatioLogic`) with the lane-change branch of rule-based highway
  guidance: when the brake ratio asks to brake, change to a lane whose gaps the brake ratio and the
  follower allow, else brake.
- :class:`FrictionIDM` (uses mu when ``friction_aware``): IDM in the lane and MOBIL lane changes,
  their accelerations, decelerations and time gap scaled by the mu estimate's lower bound;
  ``friction_aware=False`` is the dry-road IDM/MOBIL of highway-env's traffic.
- :class:`FollowingPolicyOnHighway` (as trained): a learned Following-v0 policy
  (``agents.learned``) as the lane's longitudinal control (its observation is the same named
  features), keeping the lane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from friction_env._validate import ConfigError, check_range
from friction_env.envs.following_core import required_decel
from friction_env.estimation.decision import MU_MAX, MU_MIN

from .base import Agent
from .following import BRAKE, EMERGENCY, BrakeRatioLogic


class HighwayAgent(Agent):
    """Base: binds to Highway-v0 with LaneAccelAction; features by name."""

    def bind(self, env: Any) -> None:
        u = env.unwrapped
        act: Any = getattr(u, "action_type", None)
        if type(act).__name__ != "LaneAccelAction":
            raise ConfigError(f"{type(self).__name__} drives friction_env/Highway-v0 with config={{'action': "
                              f"{{'type': 'LaneAccelAction'}}}}; this env's action type is {type(act).__name__}")
        self.layout = u.obs_layout
        self.control_dt_s = float(u.control_dt_s)
        self.a_lo, self.a_hi = (float(v) for v in act.acceleration_range)
        self.v_set_default = float(u.config.get("reward_speed_range", (20.0, 30.0))[1])
        self.r_max = float(u.friction.radar.max_range_m)
        self.new_episode = True

    def reset(self) -> None:
        self.new_episode = True

    def f(self, obs: np.ndarray, name: str) -> float:
        return float(self.layout.physical(obs, name)[0])

    def action(self, accel: float, lane: int) -> np.ndarray:
        a = accel / self.a_hi if accel >= 0.0 else -accel / self.a_lo
        return np.array([np.clip(a, -1.0, 1.0), float(lane)], dtype=np.float32)

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        self._bound()
        out = self.decide(np.asarray(obs, dtype=np.float32))
        self.new_episode = False
        return out

    def decide(self, obs: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError


def _side(agent: HighwayAgent, obs: np.ndarray, side: str) -> dict[str, float]:
    f = agent.f
    v = max(f(obs, "ego_speed"), 0.0)
    return {"valid": f(obs, f"{side}_lane_valid") > 0.5, "gap_f": f(obs, f"{side}_front_gap"),
            "v_f": max(v + f(obs, f"{side}_front_rr"), 0.0), "gap_r": f(obs, f"{side}_rear_gap"),
            "v_r": max(v + f(obs, f"{side}_rear_rr"), 0.0)}


def _merging(agent: Any, obs: np.ndarray) -> str | None:
    """The side ("left" / "right") of a lane change in progress while the ego is still in its old
    lane (its features then describe the old lane; the target lane's vehicles are its side's)."""
    side = getattr(agent, "_change", None)
    if side is None:
        return None
    if int(round(agent.f(obs, "lane_index"))) != agent._from_lane or agent._since >= agent.cooldown_s:
        agent._change = None  # crossed into the target lane (its lead is now the lane's), or done
        return None
    return side


@dataclass
class HighwayBrakeRatioLogic(HighwayAgent):
    """:class:`~agents.following.BrakeRatioLogic` in the ego's lane plus the lane-change branch of
    rule-based highway guidance (the report's ref. 4: brake or change lane, whichever the brake
    ratio and the gaps allow). When the lane's decision is ``brake`` or ``emergency``, each
    adjacent lane is scored by the brake ratio its front gap would ask for (the same
    relative-motion required deceleration over A at the posterior's 5 % mu quantile) and is open
    when that ratio is below ``br_brake`` and the follower there would not have to brake harder
    than ``follower_br`` x A(mu 5 %) (the follower brakes on the same road); the ego then changes
    to the open lane with the lower ratio (left first on a tie) and, until it has crossed into it,
    also follows the target lane's vehicle ahead (the in-lane logic run on it: the lower of the two
    accelerations; when that lane asks for more braking than the change leaves, the change is
    aborted: back to the old lane, braking as its logic says). A lane needs a front gap of
    ``min_side_gap_m`` + ``min_side_headway_s`` x v and a rear gap of ``min_side_gap_m`` + half
    that headway x the follower's speed. While merging (until across), unless the in-lane state is
    emergency, braking is limited to ``lane_change_brake_frac`` x A(mu_hat) (the rest of the
    friction circle is the lateral grip the change needs; A at the 5 % quantile would forbid
    braking, and with it the excitation the identification needs, whenever the posterior is flat);
    after an abort or once across, the logic brakes as it says; with no open lane it brakes. A
    change is not repeated within ``cooldown_s``.
    ``set_speed_mps`` defaults to the top of highway-env's ``reward_speed_range``."""

    set_speed_mps: float | None = None
    follower_br: float = 0.3
    min_side_gap_m: float = 5.0
    min_side_headway_s: float = 1.0
    cooldown_s: float = 3.0
    lane_change_brake_frac: float = 0.5
    system: str = "highway_brake_ratio_logic"

    def __post_init__(self) -> None:
        check_range("follower_br", self.follower_br, 0.0, 1.0, lo_open=True)
        check_range("cooldown_s", self.cooldown_s, 0.0, 60.0)
        self.brl = BrakeRatioLogic()
        self.brl_target = BrakeRatioLogic()  # the same logic on the target lane's lead while merging
        self.state = "cruise"
        self._since = math.inf
        self._change: str | None = None
        self._from_lane = -1

    def bind(self, env: Any) -> None:
        super().bind(env)
        for b in (self.brl, self.brl_target):  # the in-lane logic reads the same feature names
            b.layout, b.control_dt_s = self.layout, self.control_dt_s
            b.a_up, b.a_down = self.a_hi, -self.a_lo
        u = env.unwrapped
        self._dt_policy = 1.0 / float(u.config["policy_frequency"])

    def reset(self) -> None:
        super().reset()
        self.brl.reset()
        self.brl_target.reset()
        self.state = "cruise"
        self._since = math.inf
        self._change = None

    def _side_as_lead(self, obs: np.ndarray, side: str) -> np.ndarray:
        """The observation with the side lane's vehicle ahead as the lead (its acceleration unknown:
        0 with no spread; the posterior's probabilities of the own lane dropped)."""
        o = obs.copy()
        lay = self.layout
        gap = self.f(obs, f"{side}_front_gap")
        vals = {"gap": gap, "range_rate": self.f(obs, f"{side}_front_rr") if gap < self.r_max - 1e-6 else 0.0,
                "target_valid": 1.0 if gap < self.r_max - 1e-6 else 0.0, "lead_accel": 0.0, "lead_accel_std": 0.0,
                "p_brake_ratio_rel_gt1": 0.0}
        for name, v in vals.items():
            o[lay.slice(name)] = v / lay.feature(name).scale
        return o

    def lane_ratio(self, obs: np.ndarray, side: str) -> tuple[bool, float]:
        """(open, brake ratio) of the adjacent lane ``side``."""
        s = _side(self, obs, side)
        if not s["valid"]:
            return False, math.inf
        v = max(self.f(obs, "ego_speed"), 0.0)
        d_lo = max(self.f(obs, "max_decel_lo"), 0.05)
        b = self.brl
        if (s["gap_f"] < self.min_side_gap_m + self.min_side_headway_s * v
                or s["gap_r"] < self.min_side_gap_m + 0.5 * self.min_side_headway_s * s["v_r"]):
            return False, math.inf
        br = required_decel(max(s["gap_f"] - b.s0_m, 0.01), v, s["v_f"], 0.0) / d_lo
        br_follower = required_decel(max(s["gap_r"] - b.s0_m, 0.01), s["v_r"], v, 0.0) / d_lo
        return bool(br < b.br_brake and br_follower < self.follower_br), float(br)

    def decide(self, obs: np.ndarray) -> np.ndarray:
        b = self.brl
        b.new_episode = np.array([self.new_episode])
        v_set = self.set_speed_mps if self.set_speed_mps is not None else self.v_set_default
        a = float(b.accel(obs[None, :], np.array([v_set]))[0])
        st = int(b.state[0])
        self._since += self._dt_policy
        merging = _merging(self, obs)
        a_lc = -self.lane_change_brake_frac * max(self.f(obs, "max_decel"), 0.05)
        lane = 0
        if merging is not None:
            bt = self.brl_target
            bt.new_episode = np.array([False])
            a_t = float(bt.accel(self._side_as_lead(obs, merging)[None, :], np.array([v_set]))[0])
            if a_t < a_lc:  # the target lane asks for more braking than the change leaves: back, brake
                self.state = "abort"
                self._change = None
                self._since = 0.0
                return self.action(a, 1 if merging == "left" else -1)
            a = min(a, a_t)
        if self._change is not None and st != EMERGENCY:  # merging (not yet across): keep lateral grip
            a = max(a, a_lc)
        self.state = {BRAKE: "brake", EMERGENCY: "emergency"}.get(st, "lane")
        if st in (BRAKE, EMERGENCY) and self._since >= self.cooldown_s:
            options = [(br, -1 if side == "left" else 1) for side in ("left", "right")
                       for ok, br in [self.lane_ratio(obs, side)] if ok]
            if options:
                lane = min(options)[1]
                self.state = "change_left" if lane < 0 else "change_right"
                self._since = 0.0
                self._change, self._from_lane = ("left" if lane < 0 else "right"), int(round(self.f(obs, "lane_index")))
                self.brl_target.reset()
                self.brl_target.new_episode = np.array([True])
                a = min(a, float(self.brl_target.accel(self._side_as_lead(obs, self._change)[None, :],
                                                       np.array([v_set]))[0]))
                if st != EMERGENCY:
                    a = max(a, a_lc)
        return self.action(a, lane)


@dataclass
class FrictionIDM(HighwayAgent):
    """IDM (Treiber) in the lane and MOBIL (Kesting, Treiber, Helbing 2007) lane changes for the
    ego. ``friction_aware``: the maximum acceleration a and comfortable deceleration b scale with
    k = min(1, mu_lo90 / mu_ref) (the mu estimate's lower bound: what the road surely gives) and
    the time gap with 1 / sqrt(k), MOBIL's safe deceleration is b_safe x k, and in-lane braking
    is allowed up to A(mu_hat), and no lane change starts while braking harder than half of A(mu 5 %)
    (the change needs lateral grip); otherwise k = 1 (highway-env's IDM/MOBIL on a dry road).
    Defaults are highway-env's IDMVehicle / MOBIL constants (a 3 m/s^2, b 5 m/s^2, T 1.5 s,
    delta 4, s0 5 m bumper to bumper, politeness 0, threshold 0.2 m/s^2, b_safe 2 m/s^2). Until
    the ego has crossed into the target lane it also follows that lane's vehicle ahead (the lower
    IDM acceleration)."""

    friction_aware: bool = True
    set_speed_mps: float | None = None
    a_max_mps2: float = 3.0
    b_comf_mps2: float = 5.0
    time_gap_s: float = 1.5
    s0_m: float = 5.0
    delta: float = 4.0
    mu_ref: float = 0.85
    politeness: float = 0.0
    lane_change_threshold_mps2: float = 0.2
    b_safe_mps2: float = 2.0
    cooldown_s: float = 3.0
    system: str = "friction_idm"

    def __post_init__(self) -> None:
        check_range("mu_ref", self.mu_ref, MU_MIN, MU_MAX)  # the decision tables' range
        check_range("politeness", self.politeness, 0.0, 1.0)
        if not self.friction_aware:
            self.system = "idm_mobil"
        self._since = math.inf
        self._change: str | None = None
        self._from_lane = -1

    def bind(self, env: Any) -> None:
        super().bind(env)
        self._dt_policy = 1.0 / float(env.unwrapped.config["policy_frequency"])

    def reset(self) -> None:
        super().reset()
        self._since = math.inf
        self._change = None

    def _k(self, obs: np.ndarray) -> float:
        if not self.friction_aware:
            return 1.0
        return float(np.clip(self.f(obs, "mu_lo90") / self.mu_ref, 0.05, 1.0))

    def idm(self, v: float, gap: float, v_lead: float | None, k: float, v_set: float) -> float:
        a, b, t = self.a_max_mps2 * k, self.b_comf_mps2 * k, self.time_gap_s / math.sqrt(k)
        acc = a * (1.0 - (max(v, 0.0) / max(v_set, 0.1)) ** self.delta)
        if v_lead is not None:
            s_star = self.s0_m + max(v * t + v * (v - v_lead) / (2.0 * math.sqrt(a * b)), 0.0)
            acc -= a * (s_star / max(gap, 0.1)) ** 2
        return acc

    def decide(self, obs: np.ndarray) -> np.ndarray:
        f = self.f
        k = self._k(obs)
        v = max(f(obs, "ego_speed"), 0.0)
        v_set = self.set_speed_mps if self.set_speed_mps is not None else self.v_set_default
        valid = f(obs, "target_valid") > 0.5
        v_lead = max(v + f(obs, "range_rate"), 0.0) if valid else None
        a = self.idm(v, f(obs, "gap"), v_lead, k, v_set)
        # braking down to A(mu_hat) (the slip cap guards the wheels; A at the 5 % quantile would keep a
        # flat posterior flat: no hard braking, no excitation)
        a_floor = -max(f(obs, "max_decel"), 0.5) if self.friction_aware else self.a_lo
        self._since += self._dt_policy
        merging = _merging(self, obs)
        if merging is not None:  # until crossed: the target lane's vehicle ahead too
            s_m = _side(self, obs, merging)
            lead_m = s_m["v_f"] if s_m["gap_f"] < self.r_max - 1e-6 else None
            a = min(a, self.idm(v, s_m["gap_f"], lead_m, k, v_set))
        a = max(a, a_floor)
        lane = 0
        grip_ok = (not self.friction_aware) or a >= -0.5 * max(f(obs, "max_decel_lo"), 0.05)
        if self._since >= self.cooldown_s and grip_ok:
            best, gain_best = 0, self.lane_change_threshold_mps2
            for side, cmd in (("left", -1), ("right", 1)):
                s = _side(self, obs, side)
                if not s["valid"] or s["gap_f"] < 1.0 or s["gap_r"] < 1.0:
                    continue
                lead = s["v_f"] if s["gap_f"] < self.r_max - 1e-6 else None  # max range: no vehicle there
                a_new = self.idm(v, s["gap_f"], lead, k, v_set)
                # the new follower's deceleration behind the ego (its own IDM on the same road)
                a_fol = self.idm(s["v_r"], s["gap_r"], v, k, v_set)
                if a_fol < -self.b_safe_mps2 * k:
                    continue
                gain = a_new - a + self.politeness * min(a_fol, 0.0)
                if gain > gain_best:
                    best, gain_best = cmd, gain
            if best != 0:
                lane = best
                self._since = 0.0
                self._change, self._from_lane = ("left" if lane < 0 else "right"), int(round(f(obs, "lane_index")))
        return self.action(a, lane)


class FollowingPolicyOnHighway(HighwayAgent):
    """A learned Following-v0 policy (``agents.learned.load(name)``) as the ego's longitudinal
    control on the highway, keeping its lane: its observation is Following-v0's named features,
    taken by name from Highway-v0's observation (the same features, scales and obs mode); its
    acceleration (Following-v0's convention: max_accel / max_decel of its training config) is
    passed on in LaneAccelAction's. Out of its training distribution in two ways, stated in
    docs/highway.md: it acts at highway-env's policy frequency (5 Hz in the benchmark) instead of
    40 Hz, and targets change with the traffic's lane changes."""

    def __init__(self, name_or_policy: Any):
        from . import learned

        self.policy = learned.load(name_or_policy) if isinstance(name_or_policy, str) else name_or_policy
        self.system = f"{self.policy.system}-on-highway"
        cfg = self.policy.metadata.get("action_config", {})
        if cfg.get("action_mode", "accel") != "accel":
            raise ConfigError(f"{self.policy.system}: only accel-mode following policies drive the highway ego")
        self.max_accel = float(cfg.get("max_accel_mps2", 2.5))
        self.max_decel = float(cfg.get("max_decel_mps2", 10.0))

    def bind(self, env: Any) -> None:
        super().bind(env)
        from friction_env.envs.following import following_layout

        fl = following_layout()
        if fl.hash() != self.policy.metadata["layout_hash"]:
            raise ConfigError(f"{self.policy.system} was trained on layout {self.policy.metadata['layout_hash']}; "
                              f"Following-v0's is now {fl.hash()}")
        self._idx = np.concatenate([np.arange(self.layout.slice(n).start, self.layout.slice(n).stop)
                                    for n in fl.names])

    def decide(self, obs: np.ndarray) -> np.ndarray:
        u = float(self.policy.act(obs[self._idx], {})[0])
        a = u * self.max_accel if u >= 0.0 else u * self.max_decel
        return self.action(a, 0)


__all__ = ["FollowingPolicyOnHighway", "FrictionIDM", "HighwayAgent", "HighwayBrakeRatioLogic"]
