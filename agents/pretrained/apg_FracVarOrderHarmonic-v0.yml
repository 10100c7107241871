algo: apg
env_id: FracVarOrderHarmonic-v0
seed: 2
residual: null
env_kwargs: &id001
  observation: default
config:
  algo: apg
  residual: null
  env_id: FracVarOrderHarmonic-v0
  env_kwargs: *id001
  seed: 2
  timesteps: 1024000
  n_envs: 32
  normalize: false
  hyperparams:
    n_timesteps: 1024000
    batch_size: 32
    horizon: null
    learning_rate: 0.01
    lr_final: 0.1
    grad_clip: 1.0
    net_arch:
    - 32
    - 32
    activation: tanh
    clock_frequencies:
    - 3.0
    validation_freq: 32000
    validation_episodes: 5
    env_kwargs:
      observation: default
  iterations: 160
  rollout_steps: 200
  wall_clock_s: 136.8
  selected_timestep: 1024000
  selected_iteration: 160
  best_validation_return: -0.15177028755300778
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
  mean_return: -0.16116390761803362
  std_return: 0.0444560031465161
  S: 0.9690126540183707
  S_std: 0.008904004931578762
  S_episodes:
  - 0.9606823890554022
  - 0.9805606244468755
  - 0.9653344621051675
  - 0.9656000924063246
  - 0.9547189437262562
  - 0.9756947322781031
  - 0.9658279520249348
  - 0.9790946074441372
  - 0.9787119867514242
  - 0.9590344573790641
  - 0.9544428690552523
  - 0.970673587428288
  - 0.9806283342346085
  - 0.9732876622278838
  - 0.9621441254453241
  - 0.9776905253544476
  - 0.966126495847068
  - 0.957205276870093
  - 0.9711152725305303
  - 0.9816786837562322
check:
  episodes: 3
  seed: 0
  mean_return: -0.13953720058055807
  std_return: 0.028785297297678085
  S: 0.968859158535815
  S_std: 0.008489353107112891
  S_episodes:
  - 0.9606823890554022
  - 0.9805606244468755
  - 0.9653344621051675
heldout:
  episodes: 20
  seed: 500000
  mean_return: -0.14169997361618222
  std_return: 0.030299557506453908
  S: 0.9695469048823856
  S_std: 0.00561138779802135
  S_episodes:
  - 0.9675643692062431
  - 0.9697444815558155
  - 0.9636537670488757
  - 0.9667174851010326
  - 0.9722989489102891
  - 0.9730957677891278
  - 0.9702283492714897
  - 0.9574444287100647
  - 0.9746743770480618
  - 0.9610524446487183
  - 0.9698622552440956
  - 0.9758759975581971
  - 0.9724901741932249
  - 0.9699813600812652
  - 0.9649322372599198
  - 0.9814962947754953
  - 0.9650597859202913
  - 0.967863597528902
  - 0.9784986101319182
  - 0.9684033656646853
