# Best of 16 trials of `python -m training.tune --algo ppo --env FracVarOrderOscillator-v0 --trials 16 --out runs/tune_ppo`: S = 0.9956 on the search episodes 20000.. at 200000 steps (trial 1cbd91d5).
# An RL-Zoo entry: python -m training.train --algo ppo --env FracVarOrderOscillator-v0 --conf-file best_ppo_FracVarOrderOscillator-v0.yml
FracVarOrderOscillator-v0:
  n_timesteps: 200000
  n_envs: 16
  env_kwargs:
    observation: default
  policy: MlpPolicy
  normalize: true
  n_steps: 256
  batch_size: 512
  gae_lambda: 0.95
  gamma: 0.99
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: 0.001
  clip_range: 0.2
  use_sde: true
  sde_sample_freq: 4
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -1.0
