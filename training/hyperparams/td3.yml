# TD3 hyperparameters, RL-Zoo format, keyed by env id (yaml.safe_load; see training/config.py).
FracVarOrderOscillator-v0: &td3_default
  n_timesteps: 20000
  env_kwargs:
    observation: full
  normalize: true
  policy: MlpPolicy
  learning_rate: 1.0e-3
  buffer_size: 100000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 1000
  noise_type: normal
  noise_std: 0.1
  policy_kwargs:
    net_arch: [64, 64]
FracVarOrderImpulse-v0:
  <<: *td3_default
FracVarOrderHarmonic-v0:
  <<: *td3_default
FracVarOrderPrecision-v0:
  <<: *td3_default
