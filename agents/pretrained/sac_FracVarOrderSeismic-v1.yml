algo: sac
env_id: FracVarOrderSeismic-v1
seed: 0
residual: null
env_kwargs: &id001
  observation: full
config:
  algo: sac
  residual: null
  env_id: FracVarOrderSeismic-v1
  env_kwargs: *id001
  seed: 0
  timesteps: 40000
  n_envs: 1
  normalize: true
  frame_stack: null
  hyperparams:
    n_timesteps: 40000
    env_kwargs:
      observation: full
    normalize: true
    policy: MlpPolicy
    learning_rate: 0.001
    buffer_size: 100000
    batch_size: 256
    gamma: 0.99
    tau: 0.02
    train_freq: 1
    gradient_steps: 1
    learning_starts: 1000
    ent_coef: auto
    policy_kwargs:
      net_arch:
      - 64
      - 64
    eval_freq: 2000
    eval_episodes: 5
  wall_clock_s: 274.4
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
  S: 0.8123666526210025
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.13926205048663978
  S: 0.7277909431599496
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.1404788438026418
  S: 0.6824716809045845
