# Analytic policy gradients (python -m training.train --algo apg; training/apg.py, docs/gradients.md):
# full-episode backpropagation through the plant. Not an RL-Zoo file (rl_zoo3 has no APG); the keys are
# those of training.apg.DEFAULTS. n_timesteps counts the env steps of the training rollouts.
FracVarOrderOscillator-v0: &apg_default
  n_timesteps: 512000         # 80 iterations of 32 episodes x 200 steps
  batch_size: 32
  learning_rate: 1.0e-2
  lr_final: 0.1
  grad_clip: 1.0
  net_arch: [32, 32]
  activation: tanh
  validation_freq: 32000      # every 5 iterations
  validation_episodes: 5
  env_kwargs:
    observation: default
FracVarOrderHarmonic-v0:
  <<: *apg_default
  n_timesteps: 1024000        # 160 iterations
  clock_frequencies: [3.0]    # sin(3 t), cos(3 t): the phase of the known forcing 0.5 sin(3 t) N
FracVarOrderImpulse-v0:
  <<: *apg_default
  n_timesteps: 19200          # 160 iterations of the one deterministic episode (120 steps)
  batch_size: 1
  validation_freq: 600        # every 5 iterations
  validation_episodes: 1
FracVarOrderPrecision-v0:
  <<: *apg_default
  n_timesteps: 1536000        # 80 iterations of 32 episodes x 600 steps (dt = 0.01 s)
  validation_freq: 96000      # every 5 iterations
FracVarOrderMemory-v0:
  <<: *apg_default            # the flagship's entry, not searched: a memoryless policy on (x, v, q)
