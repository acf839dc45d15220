"""Rule-based car-following agents for ``friction_env/Following-v0`` (``action_mode="accel"``).

Every agent reads the observation by feature name from the bound env's layout, works on one
observation (d,) or a batch (N, d) (the native vector env), and runs in every obs mode: what it
"knows" about mu is whatever the env's obs_mode puts in the observation (the posterior, the
truth, ``assumed_mu``, or the prior frozen). The set speed comes from ``info["set_speed_mps"]``.

| agent | uses mu | rule |
|---|---|---|
| :class:`BrakeRatioLogic` | yes | the report's brake-ratio decision logic (cruise / follow / brake / emergency) |
| :class:`IDM` | no (reference) | Treiber's Intelligent Driver Model |
| :class:`Gipps` | yes | Gipps' safe-speed rule with both maximum decelerations from mu |
| :class:`TimeGapACC` | yes | constant-time-gap ACC whose gap and deceleration limit scale with the mu estimate |

Thresholds and gains are project choices (the report and its ref. 4 leave the rules open);
each is a row of docs/parameter-provenance.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from friction_env._validate import ConfigError, check_range
from friction_env.envs.following_core import required_decel_batch
from friction_env.physics.params import G_MPS2

from .base import Agent

__all__ = ["FollowingAgent", "BrakeRatioLogic", "IDM", "Gipps", "TimeGapACC", "STATE_NAMES"]

CRUISE, FOLLOW, BRAKE, EMERGENCY = 0, 1, 2, 3
STATE_NAMES = ("cruise", "follow", "brake", "emergency")


class FollowingAgent(Agent):
    """Base: binds to a Following-v0 env, reads features by name, maps accelerations to actions."""

    action_mode = "accel"

    def bind(self, env: Any) -> None:
        super().bind(env)
        cfg = self.env_config
        for k in ("max_accel_mps2", "max_decel_mps2"):
            if not hasattr(cfg, k):
                raise ConfigError(f"{type(self).__name__} drives friction_env/Following-v0 (its config has no {k})")
        self.a_up = float(cfg.max_accel_mps2)
        self.a_down = float(cfg.max_decel_mps2)

    def _f(self, obs: np.ndarray, name: str) -> np.ndarray:
        return self.layout.physical(obs, name)[..., 0]

    def _v_set(self, info: dict[str, Any], n: int) -> np.ndarray:
        v = np.asarray(info.get("set_speed_mps", np.nan), dtype=float)
        v = np.broadcast_to(v, (n,)).astype(float)
        if not np.all(np.isfinite(v)):
            raise ConfigError("info['set_speed_mps'] is missing: pass the env's info to act()")
        return v

    def _to_action(self, a: np.ndarray, single: bool) -> np.ndarray:
        act = np.where(a >= 0.0, a / self.a_up, a / self.a_down)
        act = np.clip(act, -1.0, 1.0).astype(np.float32)[:, None]
        return act[0] if single else act

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        self._bound()
        o = np.asarray(obs, dtype=np.float32)
        single = o.ndim == 1
        o2 = o[None, :] if single else o
        t = np.broadcast_to(np.asarray(info.get("t_s", np.inf), dtype=float), (o2.shape[0],))
        self.new_episode = t < 0.5 * self.control_dt_s  # an autoreset sub-env starts over
        a = self.accel(o2, self._v_set(info, o2.shape[0]))
        return self._to_action(a, single)

    def accel(self, obs: np.ndarray, v_set: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def _common(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        f = self._f
        d = {k: f(obs, k) for k in ("gap", "range_rate", "target_valid", "ego_speed", "lead_accel", "lead_accel_std",
                                    "mu_hat",
                                    "mu_lo90", "mu_hi90", "max_decel", "max_decel_lo", "max_decel_hi",
                                    "p_brake_ratio_rel_gt1")}
        d["valid"] = d.pop("target_valid") > 0.5
        d["v"] = np.maximum(d.pop("ego_speed"), 0.0)
        d["vl"] = np.maximum(d["v"] + d["range_rate"], 0.0)
        return d


def _cruise(v: np.ndarray, v_set: np.ndarray, k: float, a_max: float) -> np.ndarray:
    return np.clip(k * (v_set - v), -1.0, a_max)


@dataclass
class BrakeRatioLogic(FollowingAgent):
    """The report's brake-ratio decision logic (eq. 8 and its relative-motion form).

    Each step: the deceleration the lead's motion asks for (relative-motion form with a standstill
    margin ``s0_m`` and the lead's estimated deceleration, taken as it is: cautious) over the
    deceleration the road surely offers (A at the posterior's 5 % mu quantile, ``max_decel_lo``)
    gives the planning brake ratio br. Decision states:

    - ``emergency`` when the brake ratio at mu_hat, a_req / A(mu_hat), >= ``br_emergency`` or
      Pr[br > 1] (``p_brake_ratio_rel_gt1``) >= ``p_emergency``: full braking (the stack's slip
      PID holds the peak slip of the observed mu), latched until the closing speed is gone;
    - ``brake`` when the planning ratio br >= ``br_brake``: decelerate at ``brake_gain`` x the
      required deceleration (braking also excites the mu identification, which then sharpens);
    - ``follow`` when a target is closer than the desired gap plus ``follow_headway_s`` x v: a gap controller
      on the desired gap s0 + T v + (v^2 / (2 A_lo) - v^2 / (2 A_lead)), A_lead = 0.9 g mu_hi90
      (the hardest the lead could brake on the road the posterior allows);
    - ``cruise``: towards the set speed.

    ``state`` holds the last decision per car (names in ``STATE_NAMES``).
    """

    s0_m: float = 2.0
    time_gap_s: float = 1.8
    br_brake: float = 0.3
    br_emergency: float = 0.8
    p_emergency: float = 0.2
    brake_gain: float = 1.3
    follow_headway_s: float = 4.0
    k_gap: float = 0.25
    k_speed: float = 0.7
    k_cruise: float = 0.4
    a_follow_max: float = 1.5
    lead_efficiency: float = 0.9
    system: str = "brake_ratio_logic"

    def __post_init__(self) -> None:
        check_range("br_brake", self.br_brake, 0.0, 1.0, lo_open=True)
        check_range("br_emergency", self.br_emergency, self.br_brake, 2.0)
        check_range("p_emergency", self.p_emergency, 0.0, 1.0, lo_open=True)
        check_range("brake_gain", self.brake_gain, 1.0, 5.0)
        self.state = np.zeros(0, dtype=np.int64)
        self._latched = np.zeros(0, dtype=bool)

    def reset(self) -> None:
        self.state = np.zeros(0, dtype=np.int64)
        self._latched = np.zeros(0, dtype=bool)

    def accel(self, obs: np.ndarray, v_set: np.ndarray) -> np.ndarray:
        n = obs.shape[0]
        if self.state.shape[0] != n:
            self.state = np.zeros(n, dtype=np.int64)
            self._latched = np.zeros(n, dtype=bool)
        self._latched &= ~self.new_episode
        c = self._common(obs)
        v, vl, gap, valid = c["v"], c["vl"], c["gap"], c["valid"]
        d_lo = np.maximum(c["max_decel_lo"], 0.05)
        # the raw estimate (cautious): a 1-sigma dead-band, as the env's relative form uses, let the lead's
        # 1.7 m/s^2 on snow go unseen and the logic then braked too late in CCRb on snow and ice
        b_lead = np.maximum(-c["lead_accel"], 0.0)
        a_req = required_decel_batch(np.maximum(gap - self.s0_m, 0.01), v, vl, b_lead, np.empty(n))
        a_req = np.where(valid, a_req, 0.0)
        br = a_req / d_lo
        p = np.where(valid, c["p_brake_ratio_rel_gt1"], 0.0)
        a = _cruise(v, v_set, self.k_cruise, self.a_follow_max)
        state = np.full(n, CRUISE)
        # follow: a gap controller on the mu-aware desired gap
        d_lead = np.maximum(self.lead_efficiency * G_MPS2 * c["mu_hi90"], 0.05)
        extra = np.maximum(v * v / (2.0 * d_lo) - vl * vl / (2.0 * d_lead), 0.0)
        g_des = self.s0_m + self.time_gap_s * v + extra
        follow = valid & (gap < np.maximum(self.follow_headway_s * v, 0.0) + g_des)
        # gap and speed feedback plus the lead's deceleration as feed-forward (a lead braking at the
        # road's limit must be matched at once: capping this at a fraction of A let the gap close on ice)
        a_f = self.k_gap * (gap - g_des) + self.k_speed * c["range_rate"] + np.minimum(c["lead_accel"], 0.0)
        a_f = np.clip(a_f, -self.a_down, self.a_follow_max)
        a = np.where(follow, np.minimum(a, a_f), a)
        state = np.where(follow, FOLLOW, state)
        brake = valid & (br >= self.br_brake)
        a = np.where(brake, np.minimum(a, -self.brake_gain * a_req), a)
        state = np.where(brake, BRAKE, state)
        br_hat = a_req / np.maximum(c["max_decel"], 0.05)
        emerg = valid & ((br_hat >= self.br_emergency) | (p >= self.p_emergency))
        self._latched = (self._latched | emerg) & valid & (c["range_rate"] < 0.0) & (v > 0.1)
        emerg = emerg | self._latched
        a = np.where(emerg, -self.a_down, a)
        state = np.where(emerg, EMERGENCY, state)
        self.state = state
        return a


@dataclass
class IDM(FollowingAgent):
    """Treiber's Intelligent Driver Model: a = a_max [1 - (v / v_set)^delta - (s* / s)^2],
    s* = s0 + v T + v (v - v_lead) / (2 sqrt(a_max b)). Ignores mu (its braking is what the
    actuator delivers, slip-capped at the observed mu's peak slip): the reference agent.
    Defaults: Treiber, Hennecke & Helbing 2000, Table I (docs/parameter-provenance.md)."""

    a_max_mps2: float = 0.73
    b_mps2: float = 1.67
    time_gap_s: float = 1.6
    s0_m: float = 2.0
    delta: float = 4.0
    system: str = "idm"

    def accel(self, obs: np.ndarray, v_set: np.ndarray) -> np.ndarray:
        c = self._common(obs)
        v, gap, valid = c["v"], np.maximum(c["gap"], 0.1), c["valid"]
        free = 1.0 - (v / np.maximum(v_set, 0.1)) ** self.delta
        s_star = self.s0_m + np.maximum(v * self.time_gap_s + v * (-c["range_rate"])
                                        / (2.0 * math.sqrt(self.a_max_mps2 * self.b_mps2)), 0.0)
        inter = np.where(valid, (s_star / gap) ** 2, 0.0)
        return self.a_max_mps2 * (free - inter)


@dataclass
class Gipps(FollowingAgent):
    """Gipps (1981): v(t + tau) = min(v_free, v_safe), with
    v_free = v + 2.5 a tau (1 - v/V)(0.025 + v/V)^0.5 and
    v_safe = b tau + sqrt(b^2 tau^2 - b [2 (gap - s0) - v tau - v_lead^2 / b_hat]), b, b_hat < 0.
    Friction-aware: b = -A at the posterior's 5 % mu quantile (what the ego surely can), b_hat =
    -A(mu_hat) (the lead on the same road); the acceleration request is (v(t + tau) - v) / tau.
    tau, a: Gipps' simulation values (docs/parameter-provenance.md)."""

    tau_s: float = 2.0 / 3.0
    a_mps2: float = 1.7
    s0_m: float = 2.0
    system: str = "gipps"

    def accel(self, obs: np.ndarray, v_set: np.ndarray) -> np.ndarray:
        c = self._common(obs)
        v, vl, gap, valid = c["v"], c["vl"], c["gap"], c["valid"]
        tau = self.tau_s
        V = np.maximum(v_set, 0.1)
        r = np.clip(v / V, 0.0, 1.0)
        v_free = v + 2.5 * self.a_mps2 * tau * (1.0 - r) * np.sqrt(0.025 + r)
        b = -np.maximum(c["max_decel_lo"], 0.05)
        bh = -np.maximum(c["max_decel"], 0.05)
        disc = b * b * tau * tau - b * (2.0 * (gap - self.s0_m) - v * tau - vl * vl / bh)
        v_safe = np.where(disc > 0.0, b * tau + np.sqrt(np.maximum(disc, 0.0)), 0.0)
        v_next = np.where(valid, np.minimum(v_free, np.maximum(v_safe, 0.0)), v_free)
        return (v_next - v) / tau


@dataclass
class TimeGapACC(FollowingAgent):
    """Constant-time-gap ACC: a = k_gap (gap - s0 - T_mu v) + k_speed (v_lead - v), limited to
    [-min(decel_limit, A_hi), accel_limit] and by the set speed. mu scaling: T_mu = T x
    clip(A_ref / A_lo, 1, max_scale) with A_lo, A_hi the decelerations at the posterior's 5 % and
    95 % mu quantiles (an uncertain road widens the gap; the deceleration limit is what the road
    could give at best, so that uncertainty never weakens the brakes: asking for less than the road
    gives made the ACC unable to match a lead braking at its limit on ice). Limits: ISO
    15622:2018 as encoded by openpilot (docs/parameter-provenance.md)."""

    time_gap_s: float = 1.8
    s0_m: float = 2.0
    k_gap: float = 0.25
    k_speed: float = 0.7
    k_cruise: float = 0.4
    decel_limit_mps2: float = 3.5
    accel_limit_mps2: float = 2.0
    a_ref_mps2: float = 8.0
    max_scale: float = 3.0
    system: str = "time_gap_acc"

    def accel(self, obs: np.ndarray, v_set: np.ndarray) -> np.ndarray:
        c = self._common(obs)
        v, gap, valid = c["v"], c["gap"], c["valid"]
        d_lo = np.maximum(c["max_decel_lo"], 0.05)
        t_mu = self.time_gap_s * np.clip(self.a_ref_mps2 / d_lo, 1.0, self.max_scale)
        a_gap = self.k_gap * (gap - self.s0_m - t_mu * v) + self.k_speed * c["range_rate"]
        a = _cruise(v, v_set, self.k_cruise, self.accel_limit_mps2)
        a = np.where(valid, np.minimum(a, a_gap), a)
        d_hi = np.maximum(c["max_decel_hi"], 0.05)
        return np.clip(a, -np.minimum(self.decel_limit_mps2, d_hi), self.accel_limit_mps2)


@dataclass
class StraightLineStop(FollowingAgent):
    """The Fig. 17b rollout: full braking (slip-capped at the observed mu's peak slip) from the first
    step until the ego is no faster than the lead, then holds the lead's speed."""

    system: str = "straight_line_stop"

    def accel(self, obs: np.ndarray, v_set: np.ndarray) -> np.ndarray:
        c = self._common(obs)
        closing = c["valid"] & (c["range_rate"] < 0.0)
        return np.where(closing, -self.a_down, 0.3 * c["range_rate"])
