"""``python -m benchmarks learned_braking``: the shipped learned braking policies beside PID/EKF and
PID/ideal, in the env the policies were trained for (the envs' default estimator, slip set-point
actions), on the Fig. 14 cells (55 mph, mu 0.3 / 0.5 / 0.85, ``--seeds`` noise seeds each) and the
stopping-distance sweep (mu 0.2-1.0 x 10-35 m/s, seed 0).

The reproduction benchmark (``stopping_distance``) runs the report's estimator; a learned policy
refuses that env's observation layout, so the comparison lives here, every system in the same env
config (``LearnedPolicy.make_env`` with the cell's road and speed).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from ._common import machine, plots_dir, pyplot, write_json

MPH55 = 55 * 0.44704
FIG14_MU = (0.3, 0.5, 0.85)
SWEEP_MU = tuple(float(m) for m in np.round(np.arange(0.2, 1.0001, 0.1), 2))
SWEEP_V0 = (10.0, 15.0, 20.0, 25.0, 30.0, 35.0)
GOALS = {"fig14_per_cell_vs_pid_ekf_pct": ("<=", 0.5), "sweep_mean_vs_pid_ekf_pct": ("<=", -2.0)}


class ConstantSlip:
    """The baseline a slip set-point policy must beat to have learned anything: the same set-point
    on every wheel for the whole stop (``CONSTANT_SLIP`` of slip)."""

    system = "constant_slip"

    def __init__(self, slip: float):
        self.slip = slip

    def bind(self, env: Any) -> None:
        from agents.base import to_action

        u = env.unwrapped
        self.action = to_action(np.full(u.action_space.shape, self.slip), float(u.config.max_slip_setpoint))

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return self.action


#: the constant baseline's slip: the middle of the slip set-point action range (0-0.3), i.e. what
#: an untrained Gaussian policy with zero mean commands
CONSTANT_SLIP = 0.15


def _systems(policies: list[str], cross: bool = True) -> list[tuple[str, Any, Any]]:
    """(name, agent, make_env) — the learned policies in their own envs (and, with ``cross``, each
    also on the other of the estimated / oracle observations: ``name@oracle`` / ``name@estimated``,
    the same layout), and PID/EKF, PID/ideal and the constant set-point baseline in the env of the
    first slip set-point policy (or, if there is none, the training CLI's braking env with slip
    set-point actions); PID/ideal with oracle observations."""
    import functools

    from agents.braking import PIDSlip
    from agents.learned import load

    learned = [(name, load(name)) for name in policies]
    slip = [pol for _n, pol in learned if pol.metadata.get("action_config", {}).get("action_mode") == "slip_setpoint"]
    if slip:
        base = slip[0].make_env
    else:
        import gymnasium as gym

        from agents.train import training_defaults

        kw = {**training_defaults("braking"), "action_mode": "slip_setpoint"}
        base = functools.partial(lambda **o: gym.make("friction_env/Braking-v0", **{**kw, **o}))
    out: list[tuple[str, Any, Any]] = [(name, pol, pol.make_env) for name, pol in learned]
    if cross:
        for name, pol in learned:
            mine = pol.metadata.get("obs_mode")
            other = {"estimated": "oracle", "oracle": "estimated"}.get(mine)
            if other:
                out.append((f"{name}@{other}", pol, functools.partial(pol.make_env, obs_mode=other)))
    out.append(("pid_ekf", PIDSlip(), functools.partial(base, obs_mode="estimated")))
    out.append(("pid_ideal", PIDSlip(), functools.partial(base, obs_mode="oracle")))
    out.append((f"constant_slip_{CONSTANT_SLIP}", ConstantSlip(CONSTANT_SLIP),
                functools.partial(base, obs_mode="estimated")))
    return out


#: held-out conditions (none is in the training distribution: a patch road, grades, a heavier
#: car than the estimator's model): (name, env keys), from 25 m/s
OOD_CASES: tuple[tuple[str, dict[str, Any]], ...] = (
    ("dry_to_ice_patch_20m", {"road": "__patch__", "max_time_s": 120.0}),  # ~60 s to stop on ice
    ("wet_asphalt_downhill_6pct", {"road": "wet_asphalt", "grade": -0.06}),
    ("snow_uphill_6pct", {"road": "snow", "grade": 0.06}),
    ("mu0.5_headwind_15mps", {"road": 0.5, "headwind_mps": 15.0}),
)
OOD_V0 = 25.0


def _ood_keys(keys: dict[str, Any]) -> dict[str, Any]:
    from friction_env.road import DistancePatchRoad

    if keys.get("road") == "__patch__":
        return {**keys, "road": DistancePatchRoad((20.0,), ("dry_asphalt", "ice"))}
    return keys


def rollout(make_env: Any, agent: Any, mu: Any, v0: float, seed: int, **extra: Any) -> dict[str, Any]:
    from agents.braking import run_episode

    env = make_env(road=mu, v0_mps=v0, road_mu_range=None, **{"max_time_s": 30.0, **extra})
    r = run_episode(env, agent, seed=seed)
    return {"stopping_distance_m": r["distance_x_m"], "stable": r["stable"], "stopped": r["stopped"]}


def run(args: argparse.Namespace) -> dict[str, Any]:
    from agents.learned import available

    if args.seeds < 1:
        raise SystemExit(f"--seeds = {args.seeds}: must be at least 1")
    t0 = time.perf_counter()
    policies = list(args.policy) or [p for p in available() if p.startswith("braking-")]
    if not policies:
        raise SystemExit("no braking policy: none shipped (agents/policies/braking-*) and no --policy given")
    systems = _systems(policies)
    records: list[dict[str, Any]] = []
    for mu in FIG14_MU:
        for name, agent, make_env in systems:
            for seed in range(args.seeds):
                rec = rollout(make_env, agent, mu, MPH55, seed)
                records.append({"figure": "fig14", "system": name, "mu": mu, "v0_mps": MPH55, "seed": seed, **rec})
    for mu in SWEEP_MU if args.sweep else ():
        for v0 in SWEEP_V0:
            for name, agent, make_env in systems:
                rec = rollout(make_env, agent, mu, v0, 0)
                records.append({"figure": "sweep", "system": name, "mu": mu, "v0_mps": v0, "seed": 0, **rec})
    for case, keys in OOD_CASES if getattr(args, "ood", True) else ():
        kk = _ood_keys(keys)
        road = kk.pop("road")
        for name, agent, make_env in systems:
            for seed in range(min(args.seeds, 5)):
                rec = rollout(make_env, agent, road, OOD_V0, seed, **kk)
                records.append({"figure": "ood", "case": case, "system": name, "mu": None, "v0_mps": OOD_V0,
                                "seed": seed, **rec})
    summary = summarise(records, [s[0] for s in systems], args.sweep)
    res = {"machine": machine(), "policies": {name: agent.metadata.get("command") for name, agent, _ in systems
                                              if name in policies},
           "seeds": args.seeds, "records": records, "summary": summary, "wall_s": time.perf_counter() - t0}
    for name, s in summary["fig14"].items():
        print(f"{name:28s} " + ", ".join(f"mu {mu}: {d['mean_m']:.1f} m (sd {d['sd_m']:.1f})"
                                         for mu, d in s.items()))
    for name, s in summary["vs_pid_ekf"].items():
        print(f"{name:28s} vs PID/EKF: Fig. 14 cells {[round(x, 2) for x in s['fig14_pct']]} %, sweep mean "
              f"{s['sweep_mean_pct']} %, all stable {s['all_stable']}; goals {s['goals']}")
    for case, rows in summary["ood"].items():
        print(f"held out: {case:28s} " + ", ".join(
            f"{n} {d['mean_m']:.1f} m{'' if d['all_stable'] and d['all_stopped'] else ' (NOT all stable stops)'}"
            for n, d in rows.items()))
    p = plots_dir(args)
    if p is not None and args.sweep:
        plot(records, [s[0] for s in systems], p)
    write_json(args.json, res)
    return res


def summarise(records: list[dict[str, Any]], names: list[str], sweep: bool = True) -> dict[str, Any]:
    fig14: dict[str, Any] = {}
    for name in names:
        fig14[name] = {}
        for mu in FIG14_MU:
            d = [r["stopping_distance_m"] for r in records if r["figure"] == "fig14" and r["system"] == name
                 and r["mu"] == mu]
            fig14[name][str(mu)] = {"mean_m": float(np.mean(d)), "sd_m": float(np.std(d)), "n": len(d)}
    vs: dict[str, Any] = {}
    for name in names:
        if name == "pid_ekf":
            continue
        cells = [100.0 * (fig14[name][str(mu)]["mean_m"] / fig14["pid_ekf"][str(mu)]["mean_m"] - 1.0)
                 for mu in FIG14_MU]
        sw: list[float] = []
        for mu in SWEEP_MU if sweep else ():
            for v0 in SWEEP_V0:
                a = next(r for r in records if r["figure"] == "sweep" and r["system"] == name and r["mu"] == mu
                         and r["v0_mps"] == v0)
                b = next(r for r in records if r["figure"] == "sweep" and r["system"] == "pid_ekf" and r["mu"] == mu
                         and r["v0_mps"] == v0)
                sw.append(100.0 * (a["stopping_distance_m"] / b["stopping_distance_m"] - 1.0))
        stable = all(r["stable"] for r in records if r["system"] == name and r["figure"] in ("fig14", "sweep"))
        sw_mean = float(np.mean(sw)) if sw else None
        vs[name] = {"fig14_pct": cells, "sweep_mean_pct": sw_mean, "sweep_pct": sw, "all_stable": stable,
                    "goals": {"fig14_per_cell_vs_pid_ekf_pct": max(cells) <= GOALS["fig14_per_cell_vs_pid_ekf_pct"][1],
                              "sweep_mean_vs_pid_ekf_pct": (sw_mean is not None
                                                            and sw_mean <= GOALS["sweep_mean_vs_pid_ekf_pct"][1]),
                              "stable": stable}}
    ood: dict[str, Any] = {}
    for case, _k in OOD_CASES:
        rows = {}
        for name in names:
            d = [r for r in records if r["figure"] == "ood" and r.get("case") == case and r["system"] == name]
            if d:
                rows[name] = {"mean_m": float(np.mean([r["stopping_distance_m"] for r in d])), "n": len(d),
                              "all_stable": all(r["stable"] for r in d), "all_stopped": all(r["stopped"] for r in d)}
        if rows:
            ood[case] = rows
    return {"fig14": fig14, "vs_pid_ekf": vs, "ood": ood,
            "goals": {k: f"{a} {b}" for k, (a, b) in GOALS.items()}}


def plot(records: list[dict[str, Any]], names: list[str], out: Any) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    x = np.arange(len(FIG14_MU))
    w = 0.8 / len(names)
    for j, name in enumerate(names):
        m = [np.mean([r["stopping_distance_m"] for r in records if r["figure"] == "fig14" and r["system"] == name
                      and r["mu"] == mu]) for mu in FIG14_MU]
        axes[0].bar(x + w * j - 0.4 + w / 2, m, w, label=name)
    axes[0].set_xticks(x, [f"mu {mu}" for mu in FIG14_MU])
    axes[0].set_ylabel("stopping distance from 55 mph [m]")
    axes[0].set_title("Fig. 14 cells (mean over seeds)")
    axes[0].legend(fontsize=7)
    for name in names:
        if name.startswith(("pid_", "constant_")):
            continue
        pct = []
        for mu in SWEEP_MU:
            a = [r for r in records if r["figure"] == "sweep" and r["system"] == name and r["mu"] == mu]
            b = [r for r in records if r["figure"] == "sweep" and r["system"] == "pid_ekf" and r["mu"] == mu]
            pct.append(100.0 * (np.mean([r["stopping_distance_m"] for r in a])
                                / np.mean([r["stopping_distance_m"] for r in b]) - 1.0))
        axes[1].plot(SWEEP_MU, pct, "o-", label=name)
    axes[1].axhline(0.0, color="k", lw=0.8)
    axes[1].set_xlabel("mu")
    axes[1].set_ylabel("vs PID/EKF, mean over 10-35 m/s [%]")
    axes[1].set_title("sweep")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "learned_braking.png", dpi=100)
    plt.close(fig)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("learned_braking", help="shipped learned braking policies vs PID/EKF and PID/ideal")
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--policy", action="append", default=[],
                   help="a policy name or folder (repeatable; default: every shipped braking-* policy)")
    p.add_argument("--no-sweep", dest="sweep", action="store_false", help="the Fig. 14 cells only")
    p.add_argument("--no-ood", dest="ood", action="store_false",
                   help="skip the held-out conditions (patch road, grades, headwind)")
    p.add_argument("--json", help="write results to this JSON file")
    p.add_argument("--plots", help="write figures to this folder")
    p.set_defaults(func=run)
