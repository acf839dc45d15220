"""One Following-v0 task built once per process (slow without the JIT: the mutation tier builds it
before forking its mutants, ``warm`` in tests/mutation_scope.toml), whose parameter and state arrays the
kernel tests write hand-made truth states into."""

from __future__ import annotations

from typing import Any

_TASK: list[Any] = []


def task() -> Any:
    if not _TASK:
        from friction_env.envs.following import FollowingEnv

        env = FollowingEnv(scenario="ccrm", road="dry_asphalt", obs_mode="oracle")
        env.reset(seed=0)
        _TASK.append(env.unwrapped.task)
    return _TASK[0]
