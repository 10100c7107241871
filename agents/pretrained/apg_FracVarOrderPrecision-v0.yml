algo: apg
env_id: FracVarOrderPrecision-v0
seed: 0
residual: null
env_kwargs: &id001
  observation: default
config:
  algo: apg
  residual: null
  env_id: FracVarOrderPrecision-v0
  env_kwargs: *id001
  seed: 0
  timesteps: 1536000
  n_envs: 32
  normalize: false
  hyperparams:
    n_timesteps: 1536000
    batch_size: 32
    horizon: null
    learning_rate: 0.01
    lr_final: 0.1
    grad_clip: 1.0
    net_arch:
    - 32
    - 32
    activation: tanh
    clock_frequencies: []
    validation_freq: 96000
    validation_episodes: 5
    env_kwargs:
      observation: default
  iterations: 80
  rollout_steps: 600
  wall_clock_s: 57.7
  selected_timestep: 1152000
  selected_iteration: 60
  best_validation_return: -0.04632151164744452
  validation_seeds:
  - 10000
  - 10001
  - 10002
  - 10003
  - 10004
  versions:
    torch: 2.13.0+cpu
    python: 3.11.7
  machine: x86_64, 2 CPU cores
selection: the seed with the best mean S on the validation episodes (seeds 10000..10019)
validation:
  episodes: 20
  seed: 10000
  S: 0.9150834613422811
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.0911961175308779
  S: 0.9216293119696758
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.10277679974589571
  S: 0.9150595149751186
check:
  episodes: 3
  seed: 0
  mean_return: -0.060334965087392195
  S: 0.9320768718835529
