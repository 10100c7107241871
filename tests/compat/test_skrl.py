"""skrl (the ``compat`` extra): its Gymnasium wrapper of the native vector env stores no fake transition.

skrl's trainers step a vector env and take the returned observation as the next state, with no reset between
(vector envs autoreset). Under SAME_STEP every stored transition is a real step of the env; under NEXT_STEP the step
after each episode end would be stored as a transition whose action the env ignored (reward 0, both flags False):
the count below finds those, so the check can fail."""

from __future__ import annotations

import numpy as np
import pytest
from _compat import N, native, push
from _extras import need

pytestmark = pytest.mark.slow
torch = need("torch", "compat")
need("skrl", "compat")

from skrl.envs.wrappers.torch import wrap_env  # noqa: E402

STEPS = 200


def _transitions(mode) -> tuple[list[dict], int]:
    """The transitions a skrl trainer stores from the wrapped native vector env in ``mode`` over :data:`STEPS`
    steps of :func:`_compat.push`, and the number of episode ends."""
    env = wrap_env(native(mode), wrapper="gymnasium")
    assert env.num_envs == N
    states, _ = env.reset()
    out, ends = [], 0
    for _ in range(STEPS):
        actions = torch.as_tensor(push(states.numpy()))
        next_states, rewards, terminated, truncated, _ = env.step(actions)
        out.append({"states": states.numpy().copy(), "actions": actions.numpy(), "rewards": rewards.numpy()[:, 0],
                    "next_states": next_states.numpy().copy(), "terminated": terminated.numpy()[:, 0],
                    "truncated": truncated.numpy()[:, 0]})
        ends += int((terminated | truncated).sum())
        states = next_states  # skrl's trainers: a vector env reset itself
    return out, ends


def _fake(transitions: list[dict]) -> int:
    """Transitions stored for a step whose action the env ignored: the step right after an episode ended, with reward
    exactly 0 and neither flag set (NEXT_STEP's reset step). Real steps have a nonzero cost."""
    count = 0
    for prev, cur in zip(transitions, transitions[1:], strict=False):
        ended = prev["terminated"] | prev["truncated"]
        count += int((ended & (cur["rewards"] == 0.0) & ~cur["terminated"] & ~cur["truncated"]).sum())
    return count


def test_same_step_stores_no_fake_transition_and_next_step_would():
    """Under SAME_STEP skrl stores 0 fake transitions over at least 10 episode ends (terminations and truncations at
    staggered steps); under NEXT_STEP the same loop stores one after each episode end (all but at most one per env,
    whose reset step may fall after the last step), so the count detects them."""
    same, ends = _transitions("same_step")
    assert ends >= 10 and _fake(same) == 0, (ends, _fake(same))
    assert all(np.all(t["rewards"] != 0.0) for t in same)  # every stored step was a real step of the plant
    nxt, ends_next = _transitions("next_step")
    assert _fake(nxt) >= ends_next - N and _fake(nxt) > 0, (_fake(nxt), ends_next)


def test_skrl_rewards_and_states_are_the_envs():
    """The wrapper's states and rewards equal those of the same vector env driven by hand with the same actions
    (SAME_STEP; rewards as skrl's float32)."""
    stored, _ = _transitions("same_step")
    from skrl import config

    hand = native("same_step")
    obs, _ = hand.reset(seed=config.torch.key)  # the seed skrl's wrapper resets with
    for t in stored:
        np.testing.assert_array_equal(t["states"], obs)
        obs, r, term, trunc, _ = hand.step(t["actions"])
        np.testing.assert_allclose(t["rewards"], r, rtol=1e-6)
        np.testing.assert_array_equal(t["terminated"], term)
        np.testing.assert_array_equal(t["truncated"], trunc)
