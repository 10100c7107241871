algo: apg
env_id: FracVarOrderMemory-v0
seed: 1
residual: null
env_kwargs: &id001
  observation: default
config:
  algo: apg
  residual: null
  env_id: FracVarOrderMemory-v0
  env_kwargs: *id001
  seed: 1
  timesteps: 512000
  n_envs: 32
  normalize: false
  hyperparams:
    n_timesteps: 512000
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
    validation_freq: 32000
    validation_episodes: 5
    env_kwargs:
      observation: default
  iterations: 80
  rollout_steps: 200
  wall_clock_s: 48.0
  selected_timestep: 512000
  selected_iteration: 80
  best_validation_return: -0.06818009126929862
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
  S: 0.9391572197255442
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.09892820729084377
  S: 0.9526287762665625
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.07904341974213237
  S: 0.9679212392699753
check:
  episodes: 3
  seed: 0
  mean_return: -0.07124173897829815
  S: 0.9243654135849645
