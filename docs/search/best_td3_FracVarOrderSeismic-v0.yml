# Best of 12 trials of `python -m training.tune --algo td3 --env FracVarOrderSeismic-v0 --trials 12 --out /work/tune27/td3_seis`: S = 0.7045 on the search episodes 20000.. at 40000 steps (trial 354305b5).
# An RL-Zoo entry: python -m training.train --algo td3 --env FracVarOrderSeismic-v0 --conf-file best_td3_FracVarOrderSeismic-v0.yml
FracVarOrderSeismic-v0:
  n_timesteps: 40000
  env_kwargs:
    observation: full
  normalize: true
  policy: MlpPolicy
  learning_rate: 0.00032368778288451955
  buffer_size: 100000
  batch_size: 64
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 500
  noise_type: normal
  noise_std: 0.2
  policy_kwargs:
    net_arch:
    - 64
    - 64
