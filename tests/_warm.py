"""The test session's warm-up (tests/conftest.py): the kernels of :mod:`fracdamp_env.util.warm` and the
controllers' (PD and FOPID tuning, the LQR, the optimal control and the MPC), one process per scheme.

    python tests/_warm.py trapezoid|am3
"""

from __future__ import annotations

import sys

import gymnasium as gym

from fracdamp_env.util.warm import warm


def warm_part(scheme: str) -> None:
    """:func:`fracdamp_env.util.warm.warm` of ``scheme``, then the controllers that part carries: the row-kernel
    tunings and the LQR with the trapezoid, the optimal control's adjoint (one compiled function for both schemes)
    and the MPC with am3, so that the two processes share as little compiled code as they can."""
    from agents import make_controller
    from agents.classical import PDController

    warm(scheme)
    short = {"max_episode_steps": 3}
    env = gym.make("FracVarOrderOscillator-v0", **short)
    obs, _ = env.reset(seed=0)
    if scheme == "trapezoid":
        PDController(env, n_train=2).predict(obs)
        PDController(gym.make("FracVarOrderOscillator-v0", action_delay=1, **short), n_train=2)
        make_controller("lqr", env).predict(obs)
        make_controller("fopid", env).predict(obs)
    else:
        for kw in ({}, {"scheme": "am3"}):
            e = gym.make("FracVarOrderOscillator-v0", **short, **kw)
            o, _ = e.reset(seed=0)
            make_controller("optimal", e).predict(o)
            make_controller("mpc", e).predict(o)
    env.close()


if __name__ == "__main__":
    warm_part(sys.argv[1])
    print(f"warmed the {sys.argv[1]} kernels", flush=True)
