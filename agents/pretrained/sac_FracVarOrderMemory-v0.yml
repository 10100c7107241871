algo: sac
env_id: FracVarOrderMemory-v0
seed: 1
residual: null
env_kwargs: &id001
  observation: full
config:
  algo: sac
  residual: null
  env_id: FracVarOrderMemory-v0
  env_kwargs: *id001
  seed: 1
  timesteps: 20000
  n_envs: 1
  normalize: true
  frame_stack: null
  hyperparams:
    n_timesteps: 20000
    env_kwargs:
      observation: full
    normalize: true
    policy: MlpPolicy
    learning_rate: 0.001410690937355148
    buffer_size: 100000
    batch_size: 128
    gamma: 0.98
    tau: 0.01
    train_freq: 1
    gradient_steps: 1
    learning_starts: 1000
    ent_coef: auto
    policy_kwargs:
      net_arch:
      - 256
      - 256
    eval_freq: 2000
    eval_episodes: 5
  wall_clock_s: 272.3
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
  S: 0.9327342467170976
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.10222262481436387
  S: 0.9200514715386607
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.081198500787342
  S: 0.9472001344492229
