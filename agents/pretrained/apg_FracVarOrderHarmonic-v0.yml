algo: apg
env_id: FracVarOrderHarmonic-v0
seed: 2
residual: null
env_kwargs: &id001
  observation: default
config:
  algo: apg
  residual: null
  env_id: FracVarOrderHarmonic-v0
  env_kwargs: *id001
  seed: 2
  timesteps: 1024000
  n_envs: 32
  normalize: false
  hyperparams:
    n_timesteps: 1024000
    batch_size: 32
    horizon: null
    learning_rate: 0.01
    lr_final: 0.1
    grad_clip: 1.0
    net_arch:
    - 32
    - 32
    activation: tanh
    clock_frequencies:
    - 3.0
    validation_freq: 32000
    validation_episodes: 5
    env_kwargs:
      observation: default
  iterations: 160
  rollout_steps: 200
  wall_clock_s: 60.1
  selected_timestep: 1024000
  selected_iteration: 160
  best_validation_return: -0.15177028755300778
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
  S: 0.9675972980183565
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.16116390761803362
  S: 0.9690126540183707
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.14169997361618222
  S: 0.9695469048823856
check:
  episodes: 3
  seed: 0
  mean_return: -0.13953720058055807
  S: 0.968859158535815
