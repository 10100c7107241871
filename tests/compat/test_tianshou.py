"""Tianshou (the ``compat`` extra): its collectors over ``DummyVectorEnv`` and ``SubprocVectorEnv`` of the single env.

Tianshou resets each of its envs itself when that env's episode ends, so it uses the single env (no autoreset); the
check is that what its replay buffer holds is what the env did: every stored transition (observation, action,
reward, flags, next observation) equals the single env driven by hand from the same seed with the same actions."""

from __future__ import annotations

import numpy as np
import pytest
from _compat import KW, push, single
from _extras import need

pytestmark = pytest.mark.slow
need("tianshou", "compat")

from tianshou.algorithm.algorithm_base import Policy  # noqa: E402
from tianshou.data import Batch, Collector, VectorReplayBuffer  # noqa: E402
from tianshou.env import DummyVectorEnv, SubprocVectorEnv  # noqa: E402

N, EPISODES = 3, 9


class Push(Policy):
    """:func:`_compat.push` as a Tianshou policy (deterministic; actions already in [-1, 1])."""

    def forward(self, batch, state=None, **kwargs):
        """The actions of :func:`_compat.push` for the batch's observations."""
        return Batch(act=push(batch.obs), state=state)


def _seeded(i: int):
    """A factory of env ``i``: the single env, reset once with seed 100 + i, so Tianshou's resets draw a known
    sequence of starts."""

    def make():
        env = single()
        env.reset(seed=100 + i)
        return env

    return make


def _by_hand(i: int, actions: np.ndarray) -> list[tuple]:
    """Env ``i`` driven by hand with ``actions``: (obs, reward, terminated, truncated, next obs) per step, reset
    without a seed after each end, as Tianshou does."""
    env = single()
    env.reset(seed=100 + i)
    obs, _ = env.reset()
    out = []
    for a in actions:
        nxt, r, term, trunc, _ = env.step(a)
        out.append((obs, r, term, trunc, nxt))
        obs = env.reset()[0] if term or trunc else nxt
    return out


@pytest.mark.parametrize("venv_cls", [DummyVectorEnv, SubprocVectorEnv])
def test_collected_transitions_are_the_envs(venv_cls):
    """A Collector gathers at least 9 episodes (terminations and truncations) from 3 envs; each env's part of the
    buffer, replayed by hand, has the same observations, rewards, flags and next observations (rewards to
    float32's precision where Tianshou stores them so), and the episode returns it reports are the sums of the
    env's rewards."""
    envs = venv_cls([_seeded(i) for i in range(N)])
    try:
        probe = single()
        policy = Push(action_space=probe.action_space, observation_space=probe.observation_space,
                      action_scaling=False, action_bound_method=None)
        buf = VectorReplayBuffer(10_000, N)
        collector = Collector(policy, envs, buf)
        collector.reset()
        stats = collector.collect(n_episode=EPISODES)
    finally:
        envs.close()
    assert stats.n_collected_episodes >= EPISODES
    returns, terms = [], 0
    for i in range(N):
        sub = buf.buffers[i]
        n = len(sub)
        data = sub[np.arange(n)]
        hand = _by_hand(i, data.act)
        ep_return = 0.0
        for k, (obs, r, term, trunc, nxt) in enumerate(hand):
            np.testing.assert_array_equal(data.obs[k], obs)
            np.testing.assert_array_equal(data.obs_next[k], nxt)  # the true last observation at an end
            assert data.rew[k] == pytest.approx(r, rel=1e-6)
            assert (bool(data.terminated[k]), bool(data.truncated[k])) == (term, trunc)
            ep_return += r
            if term or trunc:
                returns.append(ep_return)
                terms += term
                ep_return = 0.0
    assert terms >= 1 and len(returns) >= EPISODES
    assert len(stats.returns) <= len(returns)
    assert all(any(abs(s - r) <= 1e-6 * abs(r) for r in returns) for s in stats.returns)
    assert KW["max_episode_steps"] == 40 and max(stats.lens) <= 40

