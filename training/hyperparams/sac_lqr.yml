# Residual SAC on top of the LQR (agents/residual.py): the applied action is
# clip(a_LQR + residual_scale * a_SAC, -1, 1), the SAC correction held for residual_repeat
# control steps (decision interval 0.1 s, so gamma 0.99 spans the 6 s episode).
# One gradient step (batch 512, fused Adam) every 2 decisions, slow target networks
# (tau 0.005). Every 2.5k decisions the policy is evaluated on 20 fixed validation episodes
# (eval env reset with seed + 10000; not the harness's 0..19) and the best checkpoint is
# kept (select_best). The residual keys and the validation are in project.yml: rl_zoo3 reads this
# file as plain SAC (it has no residual agents).
# Measured on FracVarOrderOscillator-v0 (20 evaluation episodes, shared 2-core machine):
# 30k decisions in 256-312 s, S = 0.950 +- 0.005 over 3 seeds (0.949, 0.957, 0.945),
# selected checkpoints at 5k, 5k and 7.5k decisions. Tried before on the same episodes:
# tau 0.02 with 5k-step selection over 60k decisions (~477 s) 0.942 +- 0.008;
# tau 0.02, lr 3e-4, 30k: 0.941 +- 0.001; one update per decision, batch 256, last
# checkpoint: 60k (~15 min) 0.941 +- 0.015, 20k 0.745 +- 0.162 (docs/benchmark/).
FracVarOrderOscillator-v0: &sac_lqr_default
  n_timesteps: 30000
  env_kwargs:
    observation: full
  normalize: true
  policy: MlpPolicy
  learning_rate: 1.0e-3
  buffer_size: 100000
  batch_size: 512
  gamma: 0.99
  tau: 0.005
  train_freq: 2
  gradient_steps: 1
  learning_starts: 500
  ent_coef: auto
  policy_kwargs:
    net_arch: [64, 64]
    optimizer_kwargs:
      fused: true
FracVarOrderImpulse-v0:
  <<: *sac_lqr_default
FracVarOrderHarmonic-v0:
  <<: *sac_lqr_default
FracVarOrderPrecision-v0:
  <<: *sac_lqr_default
