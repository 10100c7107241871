algo: apg
env_id: FracVarOrderOscillator-v0
seed: 1
residual: null
env_kwargs: &id001
  observation: default
config:
  algo: apg
  residual: null
  env_id: FracVarOrderOscillator-v0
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
  wall_clock_s: 56.2
  selected_timestep: 512000
  selected_iteration: 80
  best_validation_return: -0.14142131578529332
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
selected_by: best mean validation return over the seeds (episodes 10000..)
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.14063138662635336
  std_return: 0.056362856372444474
  S: 0.9951201072370306
  S_std: 0.0026180494911143878
check:
  episodes: 3
  seed: 0
  mean_return: -0.11408505075752838
  std_return: 0.02949535778000313
  S: 0.995759365929548
  S_std: 0.002179593104695928
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.10791581930789944
  std_return: 0.05882523593609363
  S: 0.994865675831341
  S_std: 0.0028735143598895953
