algo: apg
env_id: FracVarOrderOscillator-v0
seed: 1
residual: null
env_kwargs: &id001
  observation: default
config:
  algo: apg
  residual: null
  env_id: FracVarOrderOscillator-v0
  env_kwargs: *id001
  seed: 1
  timesteps: 512000
  n_envs: 32
  normalize: false
  hyperparams:
    n_timesteps: 512000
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
    validation_freq: 32000
    validation_episodes: 5
    env_kwargs:
      observation: default
  iterations: 80
  rollout_steps: 200
  wall_clock_s: 37.1
  selected_timestep: 512000
  selected_iteration: 80
  best_validation_return: -0.14142131578529332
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
  mean_return: -0.14063138662635336
  std_return: 0.056362856372444474
  S: 0.9951201072370306
  S_std: 0.0026180494911143878
  S_episodes:
  - 0.9929112026350237
  - 0.9982041892379815
  - 0.9961627059156382
  - 0.9980608325344824
  - 0.9951639835603644
  - 0.9926324352606253
  - 0.9958555704982888
  - 0.9972484308964918
  - 0.9970647997975309
  - 0.9929088669699269
  - 0.988443204032469
  - 0.9953954705940636
  - 0.996682783314287
  - 0.9948304597761236
  - 0.9961832760476836
  - 0.9933523845673655
  - 0.9983505798886254
  - 0.9901048009791791
  - 0.995282291881996
  - 0.9975638763524645
check:
  episodes: 3
  seed: 0
  mean_return: -0.11408505075752838
  std_return: 0.02949535778000313
  S: 0.995759365929548
  S_std: 0.002179593104695928
  S_episodes:
  - 0.9929112026350237
  - 0.9982041892379815
  - 0.9961627059156382
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.10791581930789944
  std_return: 0.05882523593609363
  S: 0.994865675831341
  S_std: 0.0028735143598895953
  S_episodes:
  - 0.9985133491432439
  - 0.9969641464796535
  - 0.9945684173888056
  - 0.9907496401070633
  - 0.9960633555712625
  - 0.9953378678102798
  - 0.9950416140256314
  - 0.9931682762292917
  - 0.9961953223645579
  - 0.9941946819865645
  - 0.9986103706961716
  - 0.996353881874693
  - 0.9951902143459742
  - 0.9920460640993322
  - 0.9876210366897941
  - 0.9976561452598024
  - 0.9893887028533928
  - 0.9971497165149509
  - 0.9962774127430926
  - 0.9962233004432609
