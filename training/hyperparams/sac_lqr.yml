# Residual SAC on top of the LQR (agents/residual.py): the applied action is
# clip(a_LQR + residual_scale * a_SAC, -1, 1), the SAC correction held for residual_repeat
# control steps (decision interval 0.1 s, so gamma 0.99 spans the 6 s episode).
# One gradient step (batch 512, fused Adam) every 2 decisions: 60k decisions train in
# ~475-480 s on the shared 2-core machine. Every 5k decisions the policy is evaluated on
# 10 fixed validation episodes (eval env reset with seed + 10000; not the harness's 0..19)
# and the best checkpoint is kept (select_best). Measured on FracVarOrderOscillator-v0
# (20 evaluation episodes): S = 0.942 +- 0.008 over 3 seeds (0.942, 0.952, 0.933), every
# seed's selected checkpoint being the first one (5k decisions, ~40 s into training); the
# last checkpoints (60k) scored lower (seed 0: 0.909). Earlier budgets with train_freq 1,
# batch 256, no selection: 60k decisions (~15 min, two trainings sharing the cores)
# S = 0.941 +- 0.015; 20k gave 0.745 +- 0.162 (docs/benchmark/).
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
  batch_size: 512
  gamma: 0.99
  tau: 0.02
  train_freq: 2
  gradient_steps: 1
  learning_starts: 500
  ent_coef: auto
  policy_kwargs:
    net_arch: [64, 64]
    optimizer_kwargs:
      fused: true
  eval_freq: 5000
  eval_episodes: 10
  select_best: true
FracVarOrderImpulse-v0:
  <<: *sac_lqr_default
FracVarOrderHarmonic-v0:
  <<: *sac_lqr_default
