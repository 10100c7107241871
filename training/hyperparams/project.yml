# What training.train adds on top of the RL-Zoo entries of <algo>.yml: rl_zoo3 passes every key it
# does not know to the model constructor, so these live here (training/hyperparameters.py merges them).
# Keyed by the hyperparameter file's stem, then env id; "default" applies to every env id of the file.
#   eval_freq, eval_episodes: validation every eval_freq steps on the episodes 10000.. (learning curves);
#   select_best: keep the checkpoint with the best validation return instead of the last;
#   residual_scale, residual_repeat: the residual agents of <algo>_<base>.yml (agents/residual.py).
sac:
  default:
    eval_freq: 2000
    eval_episodes: 5
  FracVarOrderImpulse-v0:
    eval_episodes: 1            # one deterministic episode
td3:
  default:
    eval_freq: 2000
    eval_episodes: 5
  FracVarOrderImpulse-v0:
    eval_episodes: 1
  FracVarOrderHarmonic-v0:
    eval_freq: 4000
ppo:
  default:
    eval_freq: 10000
    eval_episodes: 5
  FracVarOrderImpulse-v0:
    eval_episodes: 1
  FracVarOrderHarmonic-v0:
    eval_freq: 20000
recurrentppo:
  default:
    eval_freq: 10000
    eval_episodes: 5
sac_lqr:
  default:
    residual_scale: 0.3
    residual_repeat: 10
    eval_freq: 2500
    eval_episodes: 20
    select_best: true
