# Trained in 2026-12 on FracVarOrderOscillator-v0 as it was before the task redesign, whose
# configuration is now FracVarOrderPrecision-v0 (bit-identical episodes).
algo: sac
env_id: FracVarOrderPrecision-v0
seed: 1
residual: &id001
  base: lqr
  scale: 0.3
  repeat: 10
env_kwargs:
  observation: full
config:
  algo: sac
  residual: *id001
  env_id: FracVarOrderPrecision-v0
  env_kwargs:
    observation: full
  seed: 1
  timesteps: 30000
  n_envs: 1
  normalize: true
  hyperparams:
    n_timesteps: 30000
    residual_scale: 0.3
    residual_repeat: 10
    env_kwargs:
      observation: full
    normalize: true
    policy: MlpPolicy
    learning_rate: 0.001
    buffer_size: 100000
    batch_size: 512
    gamma: 0.99
    tau: 0.005
    train_freq: 2
    gradient_steps: 1
    learning_starts: 500
    ent_coef: auto
    policy_kwargs:
      net_arch:
      - 64
      - 64
      optimizer_kwargs:
        fused: true
    eval_freq: 2500
    eval_episodes: 20
    select_best: true
  wall_clock_s: 311.5
  selected_timestep: 5000
  versions:
    stable_baselines3: 2.9.2
    torch: 2.13.0+cpu
    python: 3.11.7
  machine: x86_64, 2 CPU cores
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.09077113883837865
  S: 0.9569862171721487
