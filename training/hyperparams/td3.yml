# TD3 hyperparameters, RL-Zoo format, keyed by env id (yaml.safe_load; see training/hyperparameters.py).
# Chosen by python -m training.search (docs/search/search_td3_<env>.md, seed 0, S on the search
# episodes 20000..). Plain rl_zoo3 entries; the validation during training.train is in project.yml.
FracVarOrderOscillator-v0: &td3_default
  n_timesteps: 20000          # S = 0.994 in 117 s (search; observation="full": 0.986)
  env_kwargs:
    observation: default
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
  <<: *td3_default            # S = 0.986 (search; "full": 0.977)
FracVarOrderHarmonic-v0:
  <<: *td3_default            # S = 0.907 in 302 s (search; 20k steps: 0.885 in 91 s)
  n_timesteps: 40000
  env_kwargs:
    observation: full
FracVarOrderPrecision-v0:
  <<: *td3_default            # S = 0.215 (search; "full": -3.38)
FracVarOrderMemory-v0:
  <<: *td3_default            # S = 0.899 (search 2026-12-21; lr 3e-4: 0.828; "default": 0.704, lr 3e-4: 0.801)
  env_kwargs:
    observation: full
FracVarOrderSeismic-v0: &td3_seismic
  # training.tune, 12 trials (docs/search/tune_td3_FracVarOrderSeismic-v0.md): S = 0.704 at seed 0; checked with
  # seeds 0 1 2 on the search episodes: 0.704, 0.666, -2.257 against the grid entry's 0.467, 0.623, -3.137
  # (lr 1e-3, batch 256, gamma 0.99, learning_starts 1000, noise 0.1; training seed 2 diverges with both)
  <<: *td3_default
  n_timesteps: 40000
  env_kwargs:
    observation: full         # the pending action of the 1-step delay and the ground filter's state
  learning_rate: 3.2368778288451955e-4
  batch_size: 64
  gamma: 0.98
  learning_starts: 500
  noise_std: 0.2
FracVarOrderSeismic-v1: *td3_seismic   # v0's entry, searched on v0: v1 draws the noise of its full
                                      # observation otherwise, from the same distribution
