algo: apg
env_id: FracVarOrderPrecision-v0
seed: 0
residual: null
env_kwargs: &id001
  observation: default
config:
  algo: apg
  residual: null
  env_id: FracVarOrderPrecision-v0
  env_kwargs: *id001
  seed: 0
  timesteps: 1536000
  n_envs: 32
  normalize: false
  hyperparams:
    n_timesteps: 1536000
    batch_size: 32
    horizon: null
    learning_rate: 0.01
    lr_final: 0.1
    grad_clip: 1.0
    net_arch:
    - 32
    - 32
    activation: tanh
    clock_frequencies: []
    validation_freq: 96000
    validation_episodes: 5
    env_kwargs:
      observation: default
  iterations: 80
  rollout_steps: 600
  wall_clock_s: 157.9
  selected_timestep: 1152000
  selected_iteration: 60
  best_validation_return: -0.04632151164744452
  validation_seeds:
  - 10000
  - 10001
  - 10002
  - 10003
  - 10004
  versions:
    torch: 2.13.0+cpu
    python: 3.11.7
  machine: x86_64, 2 CPU cores
selected_by: best mean validation return over the seeds (episodes 10000..)
evaluation:
  episodes: 20
  seed: 0
  mean_return: -0.0911961175308779
  std_return: 0.05720816333560375
  S: 0.9216293119696758
  S_std: 0.02014882148378325
  S_episodes:
  - 0.9224586518137562
  - 0.9157082090978237
  - 0.9580637547390789
  - 0.9210464748780288
  - 0.9162322404280846
  - 0.9527479796676976
  - 0.9070214526487065
  - 0.9439689314703574
  - 0.8837441463552095
  - 0.9204553742199852
  - 0.9069172132515178
  - 0.9311717394831799
  - 0.8930233023370362
  - 0.9294995580745392
  - 0.9260994599304101
  - 0.9613717944627785
  - 0.9148765299780502
  - 0.9215678827576625
  - 0.9105524640445158
  - 0.896059079755093
check:
  episodes: 3
  seed: 0
  mean_return: -0.060334965087392195
  std_return: 0.026638746644462967
  S: 0.9320768718835529
  S_std: 0.01858100606579012
  S_episodes:
  - 0.9224586518137562
  - 0.9157082090978237
  - 0.9580637547390789
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.10277679974589571
  std_return: 0.06971090991425079
  S: 0.9150595149751186
  S_std: 0.02445218126634851
  S_episodes:
  - 0.88350523539013
  - 0.9012390400022909
  - 0.9187227001007106
  - 0.9627450305926719
  - 0.924108580084102
  - 0.9073575434354371
  - 0.9176525176178808
  - 0.8943829858945808
  - 0.942532196673286
  - 0.9097401860531972
  - 0.926739592060231
  - 0.8999669506762015
  - 0.9090876610203277
  - 0.9294389311825194
  - 0.9072672498660884
  - 0.9037725536365974
  - 0.9507816111971479
  - 0.8555946058645162
  - 0.9040974737152015
  - 0.9524576544392548
