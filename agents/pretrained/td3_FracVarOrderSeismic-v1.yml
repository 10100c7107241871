algo: td3
env_id: FracVarOrderSeismic-v1
seed: 0
residual: null
env_kwargs: &id001
  observation: full
config:
  algo: td3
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
    learning_rate: 0.00032368778288451955
    buffer_size: 100000
    batch_size: 64
    gamma: 0.98
    tau: 0.005
    train_freq: 1
    gradient_steps: 1
    learning_starts: 500
    noise_type: normal
    noise_std: 0.2
    policy_kwargs:
      net_arch:
      - 64
      - 64
    eval_freq: 2000
    eval_episodes: 5
  wall_clock_s: 119.4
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
  S: 0.7707068382528683
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.15157003658821866
  S: 0.6660930727252472
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.15690278360705928
  S: 0.6236274497543328
