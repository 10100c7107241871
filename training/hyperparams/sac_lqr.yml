# Residual SAC on top of the LQR (agents/residual.py): the applied action is
# clip(a_LQR + residual_scale * a_SAC, -1, 1), the SAC correction held for residual_repeat
# control steps (decision interval 0.1 s, so gamma 0.99 spans the 6 s episode).
# Budget: 60k decisions (~15 min on 2 cores) gave S = 0.941 +- 0.015 over 3 seeds on
# FracVarOrderOscillator-v0; 20k gave 0.745 +- 0.162 (docs/benchmark/).
FracVarOrderOscillator-v0: &sac_lqr_default
  n_timesteps: 60000
  residual_scale: 0.3
  residual_repeat: 10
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
  learning_starts: 500
  ent_coef: auto
  policy_kwargs:
    net_arch: [64, 64]
FracVarOrderImpulse-v0:
  <<: *sac_lqr_default
FracVarOrderHarmonic-v0:
  <<: *sac_lqr_default
