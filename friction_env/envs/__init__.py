"""Gymnasium environments (registered on ``import friction_env``)."""

from __future__ import annotations

#: id -> module:class stem (the scalar env is ``<stem>Env``, the native vector env ``<stem>VectorEnv``)
_REGISTRY = {
    "friction_env/Braking-v0": "friction_env.envs.braking:Braking",
    "friction_env/Following-v0": "friction_env.envs.following:Following",
}
ENV_IDS = tuple(_REGISTRY)
HIGHWAY_ID = "friction_env/Highway-v0"


def register_envs() -> None:
    import gymnasium as gym

    for env_id, stem in _REGISTRY.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=stem + "Env", vector_entry_point=stem + "VectorEnv",
                         disable_env_checker=False)
    # highway-env's traffic around our ego (no native vector env; needs the optional highway-env)
    if HIGHWAY_ID not in gym.registry:
        gym.register(id=HIGHWAY_ID, entry_point="friction_env.envs.highway:FrictionHighwayEnv")
