# PPO hyperparameters, RL-Zoo format, keyed by env id (yaml.safe_load; see training/config.py).
# On-policy: trained on the native vector env through the SB3 VecEnv adapter.
FracVarOrderOscillator-v0: &ppo_default
  n_timesteps: 200000
  n_envs: 16
  env_kwargs:
    observation: full
  policy: MlpPolicy
  normalize: true
  n_steps: 256
  batch_size: 512
  gae_lambda: 0.95
  gamma: 0.99
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: 1.0e-3
  clip_range: 0.2
  use_sde: true
  sde_sample_freq: 4
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0
FracVarOrderImpulse-v0:
  <<: *ppo_default
FracVarOrderHarmonic-v0:
  <<: *ppo_default
FracVarOrderPrecision-v0:
  <<: *ppo_default
  gamma: 0.995
