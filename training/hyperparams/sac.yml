# SAC hyperparameters, RL-Zoo format, keyed by env id. Loaded with yaml.safe_load
# (training/hyperparameters.py); policy_kwargs is a mapping, never a string to eval.
# Chosen by python -m training.search (docs/search/search_sac_<env>.md, seed 0, S on the search
# episodes 20000..): the observation per task and, on the flagship, the learning rate.
# Observations and rewards are normalised (VecNormalize). Plain rl_zoo3 entries; the validation
# during training.train (every 2000 steps on the 5 episodes 10000..10004, the learning curves of
# docs/benchmark/) is in project.yml.
FracVarOrderOscillator-v0: &sac_default
  n_timesteps: 20000          # S = 0.997 in 160 s (search; lr 3e-4: 0.995; observation="full": 0.987)
  env_kwargs:
    observation: default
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
  <<: *sac_default            # S = 0.993 (search; "full": 0.989)
FracVarOrderHarmonic-v0:
  <<: *sac_default            # S = 0.907 (search; "default": no clock, see ppo.yml; 40k steps: 0.912 in 422 s)
  env_kwargs:
    observation: full
FracVarOrderPrecision-v0:
  <<: *sac_default            # S = 0.005 (search; "default": -1.03)
  gamma: 0.995
  env_kwargs:
    observation: full
FracVarOrderMemory-v0:
  # training.tune, 12 trials (docs/search/tune_sac_FracVarOrderMemory-v0.md): S = 0.951 at seed 0; checked with
  # seeds 0 1 2 on the search episodes: 0.951, 0.919, 0.943 against the grid entry's 0.940, 0.570, 0.815
  # (grid search 2026-12-21: lr 3e-4 0.935; lr 1e-3: 0.881; "default": 0.858, lr 1e-3: 0.487)
  <<: *sac_default
  learning_rate: 1.410690937355148e-3
  batch_size: 128
  gamma: 0.98
  tau: 0.01
  policy_kwargs:
    net_arch: [256, 256]
  env_kwargs:
    observation: full
FracVarOrderSeismic-v0: &sac_seismic
  <<: *sac_default            # S = 0.735 in 464 s (search 2026-12-21; 20k steps: 0.692; lr 3e-4: -0.037; "default": -0.233)
  n_timesteps: 40000
  env_kwargs:
    observation: full         # the pending action of the 1-step delay and the ground filter's state
FracVarOrderSeismic-v1: *sac_seismic   # v0's entry, searched on v0: v1 draws the noise of its full
                                      # observation otherwise, from the same distribution
