# RecurrentPPO (sb3-contrib; RL Zoo's "ppo_lstm": python -m rl_zoo3.train --algo ppo_lstm --conf-file
# training/hyperparams/recurrentppo.yml) hyperparameters, RL-Zoo format, keyed by env id (yaml.safe_load; see
# training/hyperparameters.py). On-policy: trained on the native vector env through the SB3 VecEnv adapter.
# The memory task's ladder (benchmarks/ladder.py): the PPO entry of ppo.yml, not searched, with an LSTM of 64
# cells in front of the same [64, 64] heads (actor and critic each with their own LSTM, sb3-contrib's default),
# so that the rungs differ in what the policy remembers only. The validation during training.train is in
# project.yml.
FracVarOrderMemory-v0:
  n_timesteps: 200000
  n_envs: 16
  env_kwargs:
    observation: default
  policy: MlpLstmPolicy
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
    lstm_hidden_size: 64
