"""``python -m benchmarks sweep SPEC.toml --backend {local,ray} [--workers N] [--ray-address ADDR] --out DIR``.

A TOML spec names an env id, a grid over its config keys, the agents, the seeds and the metrics
(format: docs/sweeps.md; examples in ``benchmarks/specs/``). The whole spec is validated before
any episode runs (:class:`SpecError` names the key); the Cartesian product grid x agents x seeds
becomes one :class:`~benchmarks.runner.Job` per episode, run by :func:`benchmarks.runner.run_tasks`
into ``DIR/episodes.parquet`` (resumable: rerun the same command to finish an interrupted sweep).

Each env id has an *adapter* (:func:`register_adapter`): its agents (name -> factory), its episode
function, its metrics and its config check. Braking-v0 and Following-v0 are registered here; an
env whose adapter lives elsewhere is listed in :data:`ADAPTER_MODULES` (imported on first use:
Highway-v0, registered by benchmarks/highway.py).

``--scaling`` measures the runner on the spec instead (episodes/s for 1 and 2 local workers and
Ray with 2, and the per-task overhead of a no-op task, median and spread of repeats): :func:`scaling`.
"""

from __future__ import annotations

import argparse
import functools
import itertools
import json
import math
import os
import pathlib
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

import numpy as np

from benchmarks.harness.runner import (
    RUNNER_COLUMNS,
    Job,
    RunInterrupted,
    RunnerOptionWarning,
    TableError,
    option_conflicts,
    positive_int_arg,
    resolve,
    run_tasks,
    workers_arg,
    writable_dir,
)


class SpecError(ValueError):
    """A sweep spec that cannot run; the message starts with the offending key."""


@dataclass(frozen=True)
class Adapter:
    """How the sweep runs episodes of one env id (see :func:`register_adapter`)."""

    env_id: str
    agents: Mapping[str, Callable[[], Any]]
    episode_fn: str
    metrics: tuple[str, ...]
    config_check: Any
    config_keys: tuple[str, ...] | None = None
    agent_config: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    description: str = ""

    def allowed_keys(self) -> list[str] | None:
        if self.config_keys is not None:
            return list(self.config_keys)
        cc = self.config_check
        if hasattr(cc, "keys") and isinstance(cc, type):
            return list(cc.keys())  # type: ignore[attr-defined]
        if is_dataclass(cc) and isinstance(cc, type):
            return [f.name for f in fields(cc)]
        return None

    def check(self, config: dict[str, Any]) -> None:
        """Raise if the config is not a valid config of the env."""
        cc = self.config_check
        if isinstance(cc, type):
            if hasattr(cc, "from_kwargs"):
                cc.from_kwargs(config)
            else:
                cc(**config)
        elif cc is not None:
            cc(config)


#: env id -> its adapter
ADAPTERS: dict[str, Adapter] = {}
#: env id -> the module that registers its adapter (imported on first use of that env id):
#: benchmarks/highway.py registers Highway-v0's at import time.
ADAPTER_MODULES: dict[str, str] = {"friction_env/Highway-v0": "benchmarks.experiments.highway"}
#: columns the sweep adds beside the grid keys (a grid key or metric must not use them)
SWEEP_COLUMNS = ("agent", "seed")
SPEC_KEYS = {"sweep": ("env", "agents", "seeds", "metrics", "name", "description"), "config": None, "grid": None}


def register_adapter(env_id: str, agents: Mapping[str, Callable[[], Any]], episode_fn: str,
                     metrics: Sequence[str], config_check: Any, *, config_keys: Sequence[str] | None = None,
                     agent_config: Mapping[str, Mapping[str, Any]] | None = None,
                     description: str = "") -> Adapter:
    """Register how sweeps run ``env_id``.

    agents: agent name -> a factory of a fresh agent (called in the worker, once per episode).
    episode_fn: ``"package.module:function"``, called as ``fn(config=dict, agent=<agent>, seed=int)``
        in the worker; returns a dict holding at least every metric (scalars; None / NaN allowed).
    metrics: the metric names a spec may ask for.
    config_check: the env's config dataclass (its ``keys()`` / fields are the allowed grid keys; a
        config is checked by ``from_kwargs`` or the constructor), or a callable ``check(config)``
        that raises on an invalid config (then pass ``config_keys``).
    agent_config: agent name -> config keys the agent fixes (e.g. its action_mode); merged into each
        of its episodes' configs; a spec setting them otherwise is an error.
    """
    bad = [m for m in metrics if m in SWEEP_COLUMNS or m in RUNNER_COLUMNS]
    if bad:
        raise ValueError(f"metrics {bad} clash with the sweep's columns {SWEEP_COLUMNS + RUNNER_COLUMNS}")
    unknown = sorted(set(agent_config or {}) - set(agents))
    if unknown:
        raise ValueError(f"agent_config names unknown agents {unknown}; agents: {sorted(agents)}")
    ad = Adapter(env_id, dict(agents), episode_fn, tuple(metrics), config_check,
                 tuple(config_keys) if config_keys is not None else None, dict(agent_config or {}), description)
    ADAPTERS[env_id] = ad
    return ad


def get_adapter(env_id: str) -> Adapter:
    if env_id not in ADAPTERS and env_id in ADAPTER_MODULES:
        import importlib

        try:
            importlib.import_module(ADAPTER_MODULES[env_id])
        except ImportError as exc:
            raise SpecError(f"sweep.env: {env_id!r}: its adapter module {ADAPTER_MODULES[env_id]} failed to import: "
                            f"{exc}") from exc
    if env_id not in ADAPTERS:
        hint = (f" ({ADAPTER_MODULES[env_id]} registers no adapter yet)" if env_id in ADAPTER_MODULES else "")
        raise SpecError(f"sweep.env: unknown env id {env_id!r}{hint}; allowed: {sorted(ADAPTERS)}")
    return ADAPTERS[env_id]


# ---------------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class Spec:
    env: str
    agents: tuple[str, ...]
    seeds: tuple[int, ...]
    metrics: tuple[str, ...]
    config: dict[str, Any]
    grid: dict[str, list[Any]]
    name: str = ""
    description: str = ""
    raw: dict = field(default_factory=dict)

    def n_episodes(self) -> int:
        return math.prod(len(v) for v in self.grid.values()) * len(self.agents) * len(self.seeds)


def _is_scalar(v: Any) -> bool:
    return isinstance(v, (bool, int, float, str))


def _type_name(v: Any) -> str:
    return type(v).__name__


def load_spec(source: str | os.PathLike | Mapping[str, Any]) -> Spec:
    """Parse and validate a spec (a TOML file path or an already-parsed mapping); a SpecError names
    the key. Every grid point x agent is checked against the env's config before anything runs."""
    if isinstance(source, Mapping):
        raw = dict(source)
    else:
        try:
            import tomllib
        except ImportError:  # Python 3.10
            import tomli as tomllib  # type: ignore[no-redef]
        p = pathlib.Path(source)
        if not p.is_file():
            raise SpecError(f"spec: no such file {str(p)!r}")
        try:
            raw = tomllib.loads(p.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"spec: {p} is not valid TOML: {exc}") from exc
    for k in raw:
        if k not in SPEC_KEYS:
            raise SpecError(f"{k}: unknown section; allowed: {sorted(SPEC_KEYS)}")
    sw = raw.get("sweep")
    if not isinstance(sw, Mapping):
        raise SpecError("sweep: missing [sweep] table (env, agents, seeds, metrics)")
    for k in sw:
        if k not in SPEC_KEYS["sweep"]:  # type: ignore[operator]
            raise SpecError(f"sweep.{k}: unknown key; allowed: {list(SPEC_KEYS['sweep'] or ())}")
    env = sw.get("env")
    if not isinstance(env, str):
        raise SpecError(f"sweep.env: expected an env id string, got {_type_name(env)}; allowed: {sorted(ADAPTERS)}")
    ad = get_adapter(env)
    # agents
    agents = _names("agents", "agent", sw.get("agents"), sorted(ad.agents), env)
    seeds = _seeds(sw.get("seeds"))
    metrics = _names("metrics", "metric", sw.get("metrics", list(ad.metrics)), list(ad.metrics), env)
    for k in ("name", "description"):
        if k in sw and not isinstance(sw[k], str):
            raise SpecError(f"sweep.{k}: expected a string, got {_type_name(sw[k])}")
    # config and grid
    allowed = ad.allowed_keys()
    config = raw.get("config", {})
    grid = raw.get("grid")
    if not isinstance(config, Mapping):
        raise SpecError(f"config: expected a table of config keys, got {_type_name(config)}")
    if not isinstance(grid, Mapping):
        raise SpecError("grid: missing [grid] table (config key -> list of values)" if grid is None
                        else f"grid: expected a table of config keys, got {_type_name(grid)}")
    if not grid:
        raise SpecError(f"grid: empty; give at least one config key with a list of values; allowed: {allowed}")
    fixed_by_agent: dict[str, dict[str, Any]] = {}
    for a in agents:
        for k, v in ad.agent_config.get(a, {}).items():
            fixed_by_agent.setdefault(k, {})[a] = v
    for sec, table in (("config", config), ("grid", grid)):
        for k in table:
            if allowed is not None and k not in allowed:
                raise SpecError(f"{sec}.{k}: unknown config key of {env}; allowed: {sorted(allowed)}")
            if k in SWEEP_COLUMNS or k in RUNNER_COLUMNS or k in metrics:
                raise SpecError(f"{sec}.{k}: clashes with a column of the episode table "
                                f"({sorted(set(SWEEP_COLUMNS + RUNNER_COLUMNS) | set(metrics))})")
            if k in fixed_by_agent:
                raise SpecError(f"{sec}.{k}: fixed by the agents of {env} ({fixed_by_agent[k]}); "
                                "choose the agents instead")
    for k in config:
        if k in grid:
            raise SpecError(f"grid.{k}: also in [config]; a key is either fixed or swept")
    for k, vals in grid.items():
        if not isinstance(vals, list):
            raise SpecError(f"grid.{k}: expected a list of values, got {_type_name(vals)} {vals!r}")
        if not vals:
            raise SpecError(f"grid.{k}: empty list; the grid would have no episodes")
        for j, v in enumerate(vals):
            if not _is_scalar(v):
                raise SpecError(f"grid.{k}[{j}]: {_type_name(v)} {v!r} is not a scalar (str, int, float, bool); "
                                "a fixed non-scalar value belongs in [config]")
        if len({json.dumps(v) for v in vals}) != len(vals):
            raise SpecError(f"grid.{k}: duplicate values in {vals}")
    spec = Spec(env=env, agents=tuple(agents), seeds=seeds, metrics=tuple(metrics), config=dict(config),
                grid={k: list(v) for k, v in grid.items()}, name=sw.get("name", ""),
                description=sw.get("description", ""), raw=raw)
    _check_configs(spec, ad)
    return spec


def _names(key: str, what: str, values: Any, allowed: list[str], env: str) -> list[str]:
    """``sweep.<key>``: a non-empty list of distinct names from ``allowed`` (else a SpecError naming it)."""
    if not isinstance(values, list) or not all(isinstance(v, str) for v in values):
        raise SpecError(f"sweep.{key}: expected a list of {what} names; allowed: {allowed}")
    if not values:
        raise SpecError(f"sweep.{key}: empty; allowed: {allowed}")
    for j, v in enumerate(values):
        if v not in allowed:
            raise SpecError(f"sweep.{key}[{j}]: unknown {what} {v!r} of {env}; allowed: {allowed}")
    if len(set(values)) != len(values):
        raise SpecError(f"sweep.{key}: duplicates in {values}")
    return values


def _seeds(s: Any) -> tuple[int, ...]:
    if isinstance(s, Mapping):
        extra = sorted(set(s) - {"start", "count"})
        if extra or "count" not in s:
            raise SpecError(f"sweep.seeds: a table needs exactly 'start' (default 0) and 'count'; got {sorted(s)}")
        start, count = s.get("start", 0), s["count"]
        for k, v in (("start", start), ("count", count)):
            if not isinstance(v, int) or isinstance(v, bool):
                raise SpecError(f"sweep.seeds.{k}: expected an integer, got {_type_name(v)} {v!r}")
        if count < 1:
            raise SpecError(f"sweep.seeds.count: {count}; the sweep would have no episodes (need >= 1)")
        if start < 0:
            raise SpecError(f"sweep.seeds.start: {start}; seeds are >= 0")
        return tuple(range(start, start + count))
    if not isinstance(s, list):
        raise SpecError(f"sweep.seeds: expected a list of integers or {{start, count}}, got {_type_name(s)}")
    if not s:
        raise SpecError("sweep.seeds: empty; the sweep would have no episodes")
    for j, v in enumerate(s):
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            raise SpecError(f"sweep.seeds[{j}]: expected an integer >= 0, got {_type_name(v)} {v!r}")
    if len(set(s)) != len(s):
        raise SpecError(f"sweep.seeds: duplicates in {s}")
    return tuple(s)


def _points(spec: Spec) -> list[dict[str, Any]]:
    keys = list(spec.grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(spec.grid[k] for k in keys))]


def episode_config(spec: Spec, ad: Adapter, point: Mapping[str, Any], agent: str) -> dict[str, Any]:
    return {**spec.config, **point, **ad.agent_config.get(agent, {})}


def _check_configs(spec: Spec, ad: Adapter) -> None:
    checked: set[str] = set()
    for point in _points(spec):
        for a in spec.agents:
            cfg = episode_config(spec, ad, point, a)
            blob = json.dumps(cfg, sort_keys=True, default=repr)
            if blob in checked:
                continue
            checked.add(blob)
            try:
                ad.check(cfg)
            except Exception as exc:  # noqa: BLE001 - any rejection of the config is the spec's error
                where = ", ".join(f"{k}={v!r}" for k, v in point.items())
                raise SpecError(f"grid point ({where}), agent {a!r}: {env_error(exc)}") from exc


def env_error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def tasks(spec: Spec) -> list[Job]:
    """The spec's episodes: grid point x agent x seed, key (grid keys..., agent, seed)."""
    ad = get_adapter(spec.env)
    out = []
    for point in _points(spec):
        for a in spec.agents:
            cfg = episode_config(spec, ad, point, a)
            for s in spec.seeds:
                out.append(Job("benchmarks.harness.sweep:run_episode",
                                {"env_id": spec.env, "config": cfg, "agent": a, "seed": s,
                                 "metrics": list(spec.metrics)},
                                (*point.items(), ("agent", a), ("seed", s))))
    return out


def run_episode(env_id: str, config: dict[str, Any], agent: str, seed: int, metrics: list[str]) -> dict[str, Any]:
    """The sweep's task function (in the worker): one episode through the env's adapter; the row
    holds the requested metrics (a metric the episode function did not return is an error)."""
    ad = get_adapter(env_id)
    row = resolve(ad.episode_fn)(config=dict(config), agent=ad.agents[agent](), seed=seed)
    missing = [m for m in metrics if m not in row]
    if missing:
        raise KeyError(f"{ad.episode_fn} returned no {missing} (it returned {sorted(row)})")
    return {m: row[m] for m in metrics}


def run_spec(spec: Spec, *, out: str | os.PathLike | None, backend: str = "local", workers: int | None = None,
             ray_address: str | None = None, progress: bool = True, stop_after: int | None = None,
             spec_path: str | None = None) -> Any:
    table = pathlib.Path(out) / "episodes.parquet" if out is not None else None
    meta = {"spec": spec.raw, "spec_path": spec_path, "env": spec.env, "n_episodes": spec.n_episodes()}
    return run_tasks(tasks(spec), backend=backend, workers=workers, ray_address=ray_address, table=table,
                     metadata=meta, progress=progress, stop_after=stop_after)


def summary(df: Any, spec: Spec) -> Any:
    """Per agent: episodes, errors and, for each numeric / boolean metric, the mean over its finite
    values and beside it ``<metric>_missing``: how many ok episodes are not in that mean (a missing
    value, None / NaN, or an infinite one, e.g. a time to collision that never became finite).
    Nothing is dropped silently: a mean over fewer episodes says so."""
    import pandas as pd

    rows = []
    for a in spec.agents:
        d = df[df["agent"] == a]
        ok = d[d["status"] == "ok"]
        row: dict[str, Any] = {"agent": a, "episodes": len(d), "errors": int((d["status"] != "ok").sum())}
        for m in spec.metrics:
            if m not in ok:
                continue
            vals = ok[m].tolist()
            if any(isinstance(v, str) for v in vals):
                continue  # a text metric: no mean
            col = np.array([math.nan if v is None or v is pd.NA else float(v) for v in vals], dtype=float)
            finite = col[np.isfinite(col)]
            row[m] = float(finite.mean()) if len(finite) else None
            row[f"{m}_missing"] = int(len(col) - len(finite))
        rows.append(row)
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------- Braking-v0
BRAKING_METRICS = ("stopping_distance_m", "path_length_m", "stop_time_s", "stopped", "stable", "mean_slip",
                   "max_slip", "peak_ax_mps2", "mean_ax_mps2", "peak_ay_mps2", "final_y_m", "final_mu_hat",
                   "locked_wheel_steps", "steps")


def _braking_agent(name: str) -> Any:
    from benchmarks.experiments.stopping_distance import systems

    return next(agent for n, agent, _kw in systems() if n == name)


def _braking_agent_config() -> dict[str, dict[str, Any]]:
    from benchmarks.experiments.stopping_distance import systems

    return {n: dict(kw) for n, _a, kw in systems()}


def braking_episode(config: dict[str, Any], agent: Any, seed: int) -> dict[str, Any]:
    """One Braking-v0 episode (agents.braking.run_episode): stopping distance along X (as the
    stopping_distance benchmark), the path length, the stop time (None when the car did not stop),
    stability, the wheels' mean / max true slip while above 1 m/s, acceleration peaks and means."""
    import gymnasium as gym

    import friction_env  # noqa: F401 - registers the envs
    from agents.braking import run_episode as run
    from benchmarks.experiments.stopping_distance import _mean_while_moving

    env = gym.make("friction_env/Braking-v0", **config)
    r = run(env, agent, seed=seed)
    infos = r["infos"]
    moving = [i for i in infos if i["speed_mps"] > 1.0] or infos
    slips = np.array([i["slip_true"] for i in moving])
    env.close()
    return {"stopping_distance_m": r["distance_x_m"], "path_length_m": r["stopping_distance_m"],
            "stop_time_s": float(infos[-1]["t_s"]) if r["stopped"] else None, "stopped": r["stopped"],
            "stable": r["stable"], "mean_slip": float(slips.mean()), "max_slip": float(slips.max()),
            "peak_ax_mps2": float(np.max(np.abs(r["ax_mps2"]))), "mean_ax_mps2": _mean_while_moving(r, "ax_mps2"),
            "peak_ay_mps2": float(np.max(np.abs(r["ay_mps2"]))), "final_y_m": float(r["y_m"][-1]),
            "final_mu_hat": float(infos[-1]["mu_hat"]),
            "locked_wheel_steps": int(sum(i["locked_wheels"] > 0 for i in infos)), "steps": len(infos)}


# ---------------------------------------------------------------------------- Following-v0
FOLLOWING_METRICS = ("collided", "impact_speed_mps", "min_ttc_s", "ttc_exposure_s", "max_drac_mps2",
                     "mean_time_headway_s", "rms_jerk_mps3", "mean_speed_mps", "min_gap_m", "unstable",
                     "duration_s", "cost_steps", "ncap_points", "feasible", "reference_min_gap_m", "mu",
                     "ego_min_mu")


def _following_agent(name: str) -> Any:
    from benchmarks.experiments.following import AGENTS

    return AGENTS[name]()


def following_episode(config: dict[str, Any], agent: Any, seed: int) -> dict[str, Any]:
    """One Following-v0 episode, measured as benchmarks.following measures a cell (Euro NCAP end
    of test for the CCR scenarios); ``mu`` is the case's mu (the lowest peak mu the feasibility
    reference drove on)."""
    from benchmarks.experiments.following import run_cell
    from friction_env.envs.following import FollowingVectorEnv

    env = FollowingVectorEnv(num_envs=1, **config)
    recs, _ = run_cell(env, agent, str(config.get("scenario", "custom")), {}, "", str(env.config.obs_mode), [seed])
    return recs[0]


def _register_builtin() -> None:
    from benchmarks.experiments.following import AGENTS as FOLLOWING_AGENTS
    from benchmarks.experiments.stopping_distance import systems
    from friction_env.envs.braking import BrakingConfig
    from friction_env.envs.following import FollowingConfig

    names = [n for n, _a, _kw in systems()]
    register_adapter("friction_env/Braking-v0", {n: functools.partial(_braking_agent, n) for n in names},
                     "benchmarks.harness.sweep:braking_episode", BRAKING_METRICS, BrakingConfig,
                     agent_config=_braking_agent_config(),
                     description="the report's braking systems (benchmarks.stopping_distance.systems)")
    register_adapter("friction_env/Following-v0",
                     {n: functools.partial(_following_agent, n) for n in FOLLOWING_AGENTS},
                     "benchmarks.harness.sweep:following_episode", FOLLOWING_METRICS, FollowingConfig,
                     description="the rule-based following agents (benchmarks.following.AGENTS)")


_register_builtin()


# ---------------------------------------------------------------------------- scaling
def scaling(spec: Spec, *, noop_tasks: int = 200, ray_workers: int = 2, with_ray: bool = True,
            repeats: int = 5) -> list[dict[str, Any]]:
    """Episodes/s of the spec for 1 and 2 local workers and Ray with ``ray_workers``, each end to end
    (one run_tasks call: pool or cluster start, worker imports, the episodes; Ray also on a running
    cluster with warm workers), and the runner's per-task overhead: :func:`benchmarks.runner.noop`
    tasks at ``noop_tasks`` and 5x as many, the slope (marginal ms per task) and the intercept
    (start-up) of the wall time, each pair ``repeats`` times: the median and the min-max spread
    (one pair is noise on a shared machine)."""
    if repeats < 1:
        raise ValueError(f"repeats = {repeats}; allowed: an integer >= 1")
    ts = tasks(spec)
    out: list[dict[str, Any]] = []
    print(f"load average before: {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} CPUs", flush=True)

    def timed(label: str, what: str, n: int, **kw: Any) -> float:
        t0 = time.perf_counter()
        df = run_tasks(**kw, progress=False)
        wall = time.perf_counter() - t0
        errors = int((df["status"] != "ok").sum())
        out.append({"what": what, "backend": label, "tasks": n, "wall_s": wall, "per_s": n / wall,
                    "per_task_ms": 1000 * wall / n, "errors": errors, "load_avg_1min": os.getloadavg()[0]})
        print(f"{what:12s} {label:28s} {n:5d} tasks {wall:8.2f} s {n / wall:9.2f} /s {1000 * wall / n:9.3f} ms/task "
              f"errors {errors}  (load {os.getloadavg()[0]:.2f})", flush=True)
        return wall

    def overhead(label: str, **kw: Any) -> None:
        n1, n2 = noop_tasks, 5 * noop_tasks
        slopes, startups = [], []
        for _ in range(repeats):
            w1 = timed(label, "no-op", n1,
                       tasks=[Job("benchmarks.harness.runner:noop", {"i": i}, (("i", i),)) for i in range(n1)], **kw)
            w2 = timed(label, "no-op", n2,
                       tasks=[Job("benchmarks.harness.runner:noop", {"i": i}, (("i", i),)) for i in range(n2)], **kw)
            slopes.append((w2 - w1) / (n2 - n1))
            startups.append(w1 - slopes[-1] * n1)
        ms = [1000 * x for x in slopes]
        out.append({"what": "overhead", "backend": label, "repeats": repeats,
                    "marginal_ms_per_task": float(np.median(ms)), "marginal_ms_min": min(ms),
                    "marginal_ms_max": max(ms), "marginal_ms_all": ms, "startup_s": float(np.median(startups)),
                    "startup_s_min": min(startups), "startup_s_max": max(startups)})
        print(f"overhead     {label:28s} marginal {np.median(ms):.3f} ms/task (median of {repeats}; "
              f"{min(ms):.3f}-{max(ms):.3f}), start-up {np.median(startups):.2f} s "
              f"({min(startups):.2f}-{max(startups):.2f})", flush=True)

    timed("local, in-process", "episodes", len(ts), tasks=ts)
    timed("local, 2 workers", "episodes", len(ts), tasks=ts, workers=2)
    if with_ray:
        timed(f"ray, {ray_workers} CPUs (new cluster)", "episodes", len(ts), tasks=ts, backend="ray",
              workers=ray_workers)
    overhead("local, in-process")
    overhead("local, 2 workers", workers=2)
    if with_ray:
        import ray

        t0 = time.perf_counter()
        ray.init(num_cpus=ray_workers, include_dashboard=False, log_to_driver=False)
        start = time.perf_counter() - t0
        out.append({"what": "ray.init", "backend": f"ray, {ray_workers} CPUs", "wall_s": start})
        print(f"ray.init of a local cluster: {start:.2f} s", flush=True)
        try:
            run_tasks([Job("benchmarks.harness.runner:noop", {"i": i}, (("i", i),)) for i in range(20)], backend="ray",
                      progress=False)  # start the workers
            overhead(f"ray, {ray_workers} CPUs (running)", backend="ray")
            timed(f"ray, {ray_workers} CPUs (running, warm)", "episodes", len(ts), tasks=ts, backend="ray")
        finally:
            ray.shutdown()
    return out


# ---------------------------------------------------------------------------- CLI
#: the exit status of a sweep stopped by Ctrl-C (128 + SIGINT, as a shell reports it)
EXIT_INTERRUPTED = 130


def _fail(msg: str, code: int = 2) -> SystemExit:
    """One line on stderr; the SystemExit to raise (status 2: bad input, nothing ran)."""
    print(msg, file=sys.stderr, flush=True)
    return SystemExit(code)


def run(args: argparse.Namespace) -> Any:
    """The CLI: bad input (spec, --out, a table already there) is one line on stderr, exit 2, before any
    episode runs; Ctrl-C is one line (tasks done, how to resume), exit 130."""
    try:
        return _run(args)
    except RunInterrupted as exc:
        raise _fail(str(exc), EXIT_INTERRUPTED) from None
    except KeyboardInterrupt:
        raise _fail("interrupted (Ctrl-C) before any episode ran; nothing was written", EXIT_INTERRUPTED) from None


def _run(args: argparse.Namespace) -> Any:
    try:
        spec = load_spec(args.spec)
    except SpecError as exc:
        raise _fail(f"{args.spec}: {exc}") from None
    if args.out:
        try:
            writable_dir(args.out, "--out")
        except TableError as exc:
            raise _fail(str(exc)) from None
    ad = get_adapter(spec.env)
    print(f"{spec.env}: {len(list(_points(spec)))} grid points x {len(spec.agents)} agents x {len(spec.seeds)} seeds "
          f"= {spec.n_episodes()} episodes ({ad.description})", flush=True)
    if args.scaling:
        if args.out and (pathlib.Path(args.out) / "scaling.json").is_dir():
            raise _fail(f"{pathlib.Path(args.out) / 'scaling.json'}: a folder where the result file belongs; "
                        "remove it or choose another --out")
        res = scaling(spec, noop_tasks=args.noop_tasks, ray_workers=args.workers or 2, with_ray=not args.no_ray,
                      repeats=args.repeats)
        if args.out:
            p = pathlib.Path(args.out)
            p.mkdir(parents=True, exist_ok=True)
            from benchmarks.harness._common import machine

            (p / "scaling.json").write_text(json.dumps({"machine": machine(), "spec": args.spec, "rows": res},
                                                       indent=2) + "\n")
            print(f"wrote {p / 'scaling.json'}")
        return res
    if not args.out:
        raise _fail("--out DIR is required (the episode table is DIR/episodes.parquet)")
    for msg in option_conflicts(args.backend, args.workers, args.ray_address):
        print(f"warning: {msg}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RunnerOptionWarning)  # printed above
            df = run_spec(spec, out=args.out, backend=args.backend, workers=args.workers,
                          ray_address=args.ray_address, progress=not args.no_progress, spec_path=str(args.spec))
    except ImportError as exc:
        if "friction_env[ray]" in str(exc):
            raise _fail(str(exc)) from None
        raise
    except TableError as exc:  # the folder, the table or the journal: checked before any episode ran
        raise _fail(str(exc)) from None
    wall = time.perf_counter() - t0
    import pandas as pd

    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(summary(df, spec).to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    n_err = int((df["status"] != "ok").sum())
    print(f"{len(df)} episodes ({n_err} errors) in {wall:.1f} s -> {pathlib.Path(args.out) / 'episodes.parquet'}")
    if n_err:
        first = df[df["status"] != "ok"].iloc[0]
        print(f"first error ({dict((k, first[k]) for k in [*spec.grid, 'agent', 'seed'])}):\n{first['error']}",
              file=sys.stderr)
    return df


_repeats_arg = positive_int_arg("--repeats")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run a TOML sweep spec (grid x agents x seeds) into a Parquet table")
    p.add_argument("spec", help="the sweep spec (TOML; docs/sweeps.md, benchmarks/specs/)")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--workers", type=workers_arg, default=None,
                   help="local: worker processes, >= 1 (default: in-process); ray: CPUs of a new local cluster "
                        "(ignored, with a warning, with --ray-address)")
    p.add_argument("--ray-address", dest="ray_address", default=None,
                   help="an existing Ray cluster (e.g. auto or HEAD:6379); default: a new local cluster "
                        "(ignored, with a warning, with --backend local)")
    p.add_argument("--out", help="output folder: DIR/episodes.parquet (rerun to resume)")
    p.add_argument("--no-progress", dest="no_progress", action="store_true")
    p.add_argument("--scaling", action="store_true",
                   help="measure episodes/s (1 and 2 local workers, Ray with --workers or 2) and per-task overhead")
    p.add_argument("--noop-tasks", dest="noop_tasks", type=int, default=200)
    p.add_argument("--repeats", type=_repeats_arg, default=5,
                   help="--scaling: repeats (>= 1) of each per-task overhead pair; the median and min-max are reported")
    p.add_argument("--no-ray", dest="no_ray", action="store_true", help="--scaling without the Ray rows")
    p.set_defaults(func=run)
