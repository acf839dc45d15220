# rl-zoo3 hyperparameters for the friction_env tasks (PPO): the training CLI's PPO settings
# (agents/train.py, docs/learned-policies.md); Braking-v0 trains on plain mu 0.2-1.0 here (the
# first runs' distribution, expressible in yml) where the CLI draws random library surfaces:
#   python -m rl_zoo3.train --algo ppo --env friction_env/Braking-v0 --gym-packages friction_env \
#       --conf-file agents/rl_zoo/ppo.yml
# The lock penalty of 0.002 (the env's default is 0.05) and the slip set-point actions are the
# training distribution's choices (docs/parameter-provenance.md, "Learned policies").
friction_env/Braking-v0:
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 256
  normalize: true
  env_kwargs:
    action_mode: slip_setpoint
    road: null
    road_mu_range: [0.2, 1.0]
    v0_mps: [15.0, 35.0]
    reward_lock: 0.002

friction_env/Following-v0:
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 256
  normalize: true
  env_kwargs:
    scenario: stop_and_go
    w_collision: 500.0   # the training CLI's weights (docs/parameter-provenance.md, "Learned policies")
    w_headway: 0.5
