algo: ppo
env_id: FracVarOrderSeismic-v1
seed: 2
residual: null
env_kwargs: &id001
  observation: default
config:
  algo: ppo
  residual: null
  env_id: FracVarOrderSeismic-v1
  env_kwargs: *id001
  seed: 2
  timesteps: 200000
  n_envs: 16
  normalize: true
  frame_stack: null
  hyperparams:
    n_timesteps: 200000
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
    learning_rate: 0.001
    clip_range: 0.2
    use_sde: true
    sde_sample_freq: 4
    policy_kwargs:
      net_arch:
      - 64
      - 64
      log_std_init: -1.0
    eval_freq: 10000
    eval_episodes: 5
  wall_clock_s: 112.7
  selected_timestep: null
  versions:
    stable_baselines3: 2.9.2
    torch: 2.13.0+cpu
    python: 3.11.7
  machine: x86_64, 2 CPU cores
selection: the seed with the best mean S on the validation episodes (seeds 10000..10019)
validation:
  episodes: 20
  seed: 10000
  S: 0.8310848845674348
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.13273763929565485
  S: 0.7438604940132388
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.1345764311109876
  S: 0.718454210896906
