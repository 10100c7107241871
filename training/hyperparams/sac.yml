# SAC hyperparameters, RL-Zoo format, keyed by env id. Loaded with yaml.safe_load
# (training/config.py); policy_kwargs is a mapping, never a string to eval.
# Observations and rewards are normalised (VecNormalize).
FracVarOrderOscillator-v0: &sac_default
  n_timesteps: 20000
  env_kwargs:
    observation: full
  normalize: true
  policy: MlpPolicy
  learning_rate: 1.0e-3
  buffer_size: 100000
  batch_size: 256
  gamma: 0.99
  tau: 0.02
  train_freq: 1
  gradient_steps: 1
  learning_starts: 1000
  ent_coef: auto
  policy_kwargs:
    net_arch: [64, 64]
FracVarOrderImpulse-v0:
  <<: *sac_default
FracVarOrderHarmonic-v0:
  <<: *sac_default
FracVarOrderPrecision-v0:
  <<: *sac_default
  gamma: 0.995
