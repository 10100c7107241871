algo: sac
env_id: FracVarOrderSeismic-v0
seed: 0
residual: null
env_kwargs: &id001
  observation: full
config:
  algo: sac
  residual: null
  env_id: FracVarOrderSeismic-v0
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
  wall_clock_s: 359.3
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
  S: 0.7883590176458872
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.14670540663613318
  S: 0.6911228508779346
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.15027117092999792
  S: 0.6289059080284879
