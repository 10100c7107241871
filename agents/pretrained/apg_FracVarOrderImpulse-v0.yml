algo: apg
env_id: FracVarOrderImpulse-v0
seed: 2
residual: null
env_kwargs: &id001
  observation: default
config:
  algo: apg
  residual: null
  env_id: FracVarOrderImpulse-v0
  env_kwargs: *id001
  seed: 2
  timesteps: 19200
  n_envs: 1
  normalize: false
  hyperparams:
    n_timesteps: 19200
    batch_size: 1
    horizon: null
    learning_rate: 0.01
    lr_final: 0.1
    grad_clip: 1.0
    net_arch:
    - 32
    - 32
    activation: tanh
    clock_frequencies: []
    validation_freq: 600
    validation_episodes: 1
    env_kwargs:
      observation: default
  iterations: 160
  rollout_steps: 120
  wall_clock_s: 28.7
  selected_timestep: 19200
  selected_iteration: 160
  best_validation_return: -0.11518277363793249
  validation_seeds:
  - 10000
  versions:
    torch: 2.13.0+cpu
    python: 3.11.7
  machine: x86_64, 2 CPU cores
selection: the seed with the best mean S on the validation episodes (seeds 10000..10019)
validation:
  episodes: 20
  seed: 10000
  S: 0.9962618252725409
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.11518277363793246
  S: 0.9962618252725409
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.11518277363793246
  S: 0.9962618252725409
check:
  episodes: 3
  seed: 0
  mean_return: -0.11518277363793249
  S: 0.9962618252725409
