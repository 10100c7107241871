# Search space of TD3 for python -m training.tune, keyed by env id or default (format: spaces/ppo.yml).
# The hand-tuned entry of td3.yml lies in it (trial 0).
default:
  learning_rate: {type: loguniform, low: 1.0e-4, high: 3.0e-3}
  batch_size: {type: categorical, choices: [64, 128, 256, 512]}
  gamma: {type: categorical, choices: [0.98, 0.99, 0.995]}
  tau: {type: categorical, choices: [0.005, 0.01, 0.02, 0.05]}
  learning_starts: {type: categorical, choices: [500, 1000, 2000]}
  noise_std: {type: categorical, choices: [0.05, 0.1, 0.2, 0.3]}
  policy_kwargs.net_arch: {type: categorical, choices: {small: [64, 64], medium: [128, 128], large: [256, 256]}}
