"""The sweep spec and the env adapters of :mod:`benchmarks.harness.sweep` (which re-exports every
name here; import them from there, where the built-in adapters are registered).

An env id's *adapter* (:func:`register_adapter`): its agents (name -> factory), its episode
function, its metrics and its config check. :func:`load_spec` parses and validates a TOML spec
(format: docs/sweeps.md) before any episode runs: a :class:`SpecError` names the key.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import pathlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

from benchmarks.harness.runner import RUNNER_COLUMNS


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
#: benchmarks/experiments/highway.py registers Highway-v0's at import time.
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
