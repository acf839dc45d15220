# rl-zoo3 hyperparameters for the friction_env tasks (SAC); see ppo.yml
friction_env/Braking-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  learning_starts: 1000
  normalize: true
  env_kwargs:
    action_mode: slip_setpoint
    road: null
    road_mu_range: [0.2, 1.0]
    v0_mps: [15.0, 35.0]
    reward_lock: 0.002

friction_env/Following-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  learning_starts: 1000
  normalize: true
  env_kwargs:
    scenario: stop_and_go
    w_collision: 500.0   # the training CLI's weights (docs/parameter-provenance.md, "Learned policies")
    w_headway: 0.5
