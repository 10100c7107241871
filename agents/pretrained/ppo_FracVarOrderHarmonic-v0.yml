algo: ppo
env_id: FracVarOrderHarmonic-v0
seed: 1
residual: null
env_kwargs: &id001
  observation: full
config:
  algo: ppo
  residual: null
  env_id: FracVarOrderHarmonic-v0
  env_kwargs: *id001
  seed: 1
  timesteps: 400000
  n_envs: 16
  normalize: true
  frame_stack: null
  hyperparams:
    n_timesteps: 400000
    n_envs: 16
    env_kwargs:
      observation: full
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
    eval_freq: 20000
    eval_episodes: 5
  wall_clock_s: 47.4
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
  S: 0.8876036745450605
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.1679156321101703
  S: 0.8827246916392422
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.14792350315843666
  S: 0.8909403006964032
