# PPO hyperparameters, RL-Zoo format, keyed by env id (yaml.safe_load; see training/hyperparameters.py).
# On-policy: trained on the native vector env through the SB3 VecEnv adapter. Chosen by
# python -m training.search (docs/search/search_ppo_<env>.md, seed 0, S on the search episodes
# 20000..). Plain rl_zoo3 entries (python -m rl_zoo3.train --conf-file training/hyperparams/ppo.yml);
# the validation during training.train (every 10000 steps on the episodes 10000..10004) is in project.yml.
FracVarOrderOscillator-v0: &ppo_default
  n_timesteps: 200000         # S = 0.992 in 58 s (search; observation="full": 0.958)
  n_envs: 16
  env_kwargs:
    observation: default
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
  <<: *ppo_default            # S = 0.978 (search; "full": 0.974)
FracVarOrderHarmonic-v0:
  <<: *ppo_default            # S = 0.897 in 93 s (search; 200k steps: 0.857; "default", without the clock: 0.820)
  n_timesteps: 400000
  env_kwargs:
    observation: full
FracVarOrderPrecision-v0:
  <<: *ppo_default            # S = 0.725 (search; "full": -1.40)
  gamma: 0.995
FracVarOrderMemory-v0:
  <<: *ppo_default            # the memory task: the flagship's entry (not searched); the ladder's first rung
FracVarOrderSeismic-v0: &ppo_seismic
  <<: *ppo_default            # S = 0.770 (search 2026-12-21, the flagship's entry kept; lr 3e-4: 0.731; "full": 0.353, lr 3e-4: 0.517)
FracVarOrderSeismic-v1: *ppo_seismic   # v0's entry, searched on v0: v1 draws the noise of its full
                                      # observation otherwise, from the same distribution
