# Search space of PPO for python -m training.tune (Optuna via Ray Tune), keyed by env id or default.
# Types: loguniform / uniform / int (low, high), categorical (choices: a list of scalars, or a mapping of
# names to values for lists such as net_arch). The hand-tuned entry of ppo.yml lies in it (trial 0).
default:
  learning_rate: {type: loguniform, low: 1.0e-4, high: 3.0e-3}
  n_steps: {type: categorical, choices: [64, 128, 256, 512]}
  batch_size: {type: categorical, choices: [128, 256, 512, 1024]}
  gamma: {type: categorical, choices: [0.98, 0.99, 0.995]}
  gae_lambda: {type: categorical, choices: [0.9, 0.95, 0.98]}
  n_epochs: {type: categorical, choices: [5, 10, 20]}
  clip_range: {type: categorical, choices: [0.1, 0.2, 0.3]}
  policy_kwargs.log_std_init: {type: uniform, low: -2.0, high: 0.0}
  policy_kwargs.net_arch: {type: categorical, choices: {small: [64, 64], medium: [128, 128], large: [256, 256]}}
