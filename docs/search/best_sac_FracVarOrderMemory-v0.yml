# Best of 12 trials of `python -m training.tune --algo sac --env FracVarOrderMemory-v0 --trials 12 --out /work/tune27/sac_mem`: S = 0.9505 on the search episodes 20000.. at 20000 steps (trial 0234fe7a).
# An RL-Zoo entry: python -m training.train --algo sac --env FracVarOrderMemory-v0 --conf-file best_sac_FracVarOrderMemory-v0.yml
FracVarOrderMemory-v0:
  n_timesteps: 20000
  env_kwargs:
    observation: full
  normalize: true
  policy: MlpPolicy
  learning_rate: 0.001410690937355148
  buffer_size: 100000
  batch_size: 128
  gamma: 0.98
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  learning_starts: 1000
  ent_coef: auto
  policy_kwargs:
    net_arch:
    - 256
    - 256
