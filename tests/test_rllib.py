"""RLlib trains on the envs by id: PPO, one iteration, one env runner (its own process, which has
not imported friction_env: the ``"friction_env:<id>"`` form imports it there) stepping the native
vector env (``gym_env_vectorize_mode="vector_entry_point"``).

Marker ``rllib``, not in the default selection: RLlib pins its own gymnasium, so this runs in a
virtual environment of its own with the ``rllib`` extra (.ci/run builds ``.venv-rllib``):

    python -m pytest tests/test_rllib.py -m rllib
"""

import pytest

pytestmark = pytest.mark.rllib

IDS = ("friction_env/Braking-v0", "friction_env/Following-v0")


@pytest.fixture(scope="module")
def ray_local():
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


@pytest.mark.parametrize("env_id", IDS)
def test_ppo_trains_one_iteration_on_the_native_vector_env_by_id(ray_local, env_id):
    from ray.rllib.algorithms.ppo import PPOConfig

    n_envs, batch = 2, 128
    config = (
        PPOConfig()
        .environment(f"friction_env:{env_id}")
        .env_runners(num_env_runners=1, num_envs_per_env_runner=n_envs, gym_env_vectorize_mode="vector_entry_point",
                     rollout_fragment_length=batch // n_envs, num_cpus_per_env_runner=1)
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=batch, minibatch_size=64, num_epochs=1, lr=1e-4)
        .rl_module(model_config={"fcnet_hiddens": [32, 32]})
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        # the runner's env is the package's own native vector env, made in the runner's process
        kinds = algo.env_runner_group.foreach_env_runner(
            lambda r: (type(r.env.unwrapped).__module__, type(r.env.unwrapped).__name__, r.num_envs),
            local_env_runner=False)
        assert kinds and all(m.startswith("friction_env.envs.") and name.endswith("VectorEnv") and n == n_envs
                             for m, name, n in kinds), kinds
        result = algo.train()
    finally:
        algo.stop()
    sampled = result["env_runners"]["num_env_steps_sampled_lifetime"]
    assert sampled >= batch, result["env_runners"]
    learner = result["learners"]["default_policy"]
    assert learner["num_module_steps_trained"] > 0
    for k in ("total_loss", "policy_loss", "vf_loss"):
        assert k in learner and learner[k] == learner[k], (k, learner.get(k))  # present and not NaN
