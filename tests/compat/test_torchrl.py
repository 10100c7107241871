"""TorchRL (the ``compat`` extra) on the single env and the native vector env, checked against the envs driven by
hand: ``GymEnv`` + ``check_env_specs``, ``GymWrapper`` in SAME_STEP and DISABLED over staggered episode ends."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _compat import ENV, N, native, push
from _extras import need

pytestmark = pytest.mark.slow
torch = need("torch", "compat")
need("torchrl", "compat")

from tensordict import TensorDict  # noqa: E402
from torchrl.envs import GymEnv, GymWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

STEPS = 200


def _policy(td: TensorDict) -> TensorDict:
    """:func:`_compat.push` as a TorchRL policy."""
    td["action"] = torch.as_tensor(push(td["observation"].reshape(-1, td["observation"].shape[-1]).numpy())
                                   ).reshape(td["action"].shape if "action" in td.keys() else (*td.batch_size, 1))
    return td


def test_gym_env_on_the_single_env_passes_check_env_specs_and_equals_the_env_by_hand():
    """``GymEnv("FracVarOrderOscillator-v0")`` passes ``check_env_specs``; a 450-step rollout (two truncations at
    200 steps) has the observations and rewards of the single env driven by hand with the same actions and the
    same seed, true final observations at each end and a fresh start after it."""
    env = GymEnv("FracVarOrderOscillator-v0")
    check_env_specs(env)
    env.set_seed(5)
    td = env.rollout(450, break_when_any_done=False)
    hand = gym.make("FracVarOrderOscillator-v0")
    hand.reset(seed=5)  # TorchRL's set_seed resets with the seed; the rollout's reset draws the next start
    obs, _ = hand.reset()
    np.testing.assert_array_equal(td["observation"][0].numpy(), obs)
    ends = 0
    for t in range(450):
        obs, r, term, trunc, _ = hand.step(td["action"][t].numpy())
        np.testing.assert_array_equal(td["next", "observation"][t].numpy(), obs)  # the true final one at an end
        assert td["next", "reward"][t, 0].item() == pytest.approx(r, rel=1e-6)  # float32 in TorchRL
        assert (bool(td["next", "terminated"][t, 0]), bool(td["next", "truncated"][t, 0])) == (term, trunc)
        if term or trunc:
            ends += 1
            obs, _ = hand.reset()
        if t + 1 < 450:
            np.testing.assert_array_equal(td["observation"][t + 1].numpy(), obs)
    assert ends == 2


@pytest.mark.parametrize("mode", ["same_step", "disabled"])
def test_gym_wrapper_of_the_native_vector_env_equals_the_env_by_hand(mode):
    """``GymWrapper(make_vec(..., autoreset_mode=mode))`` passes ``check_env_specs``. Over 200 steps of a policy
    that makes the four envs end at staggered steps (terminations and truncations), TorchRL's rollout holds the true
    final observation in ``("next", "observation")`` at every end and a fresh start in the next step's
    ``"observation"``, identical to the same vector env driven by hand with the same actions (rewards to float32's
    precision; TorchRL resets every env itself when all end in one step, as the hand loop does); the info's
    ``termination_code`` is read as a spec and equals the env's. At least 5 steps end some but not all envs, with
    at least 2 terminations, at 8 or more distinct steps."""
    w = GymWrapper(native(mode))
    if mode == "disabled":  # in SAME_STEP TorchRL registers the info reader itself
        w.auto_register_info_dict()
    check_env_specs(w)
    w.set_seed(11)
    td = w.rollout(STEPS, policy=_policy, break_when_any_done=False)
    hand = native(mode)
    hand.reset(seed=11)
    obs, _ = hand.reset()
    np.testing.assert_array_equal(td["observation"][:, 0].numpy(), obs)
    partial = terms = 0
    end_steps = set()
    for t in range(STEPS):
        obs, r, term, trunc, info = hand.step(td["action"][:, t].numpy())
        done = term | trunc
        final = obs.copy()
        if mode == "same_step" and done.any():
            final[done] = np.stack(info["final_obs"][done])
            codes = info["final_info"]["termination_code"]
        else:
            codes = info["termination_code"]
        np.testing.assert_array_equal(td["next", "observation"][:, t].numpy(), final)
        np.testing.assert_allclose(td["next", "reward"][:, t, 0].numpy(), r, rtol=1e-6)
        np.testing.assert_array_equal(td["next", "terminated"][:, t, 0].numpy(), term)
        np.testing.assert_array_equal(td["next", "truncated"][:, t, 0].numpy(), trunc)
        np.testing.assert_array_equal(td["next", "termination_code"][:, t].numpy().reshape(N), codes)
        if done.all():
            obs, _ = hand.reset()
        elif done.any():
            partial += 1
            if mode == "disabled":
                obs, _ = hand.reset(options={"reset_mask": done})
        if done.any():
            end_steps.add(t)
        terms += int(term.sum())
        if t + 1 < STEPS:
            np.testing.assert_array_equal(td["observation"][:, t + 1].numpy(), obs)
    assert partial >= 5 and terms >= 2 and len(end_steps) >= 8, (partial, terms, sorted(end_steps))


def test_the_same_step_recipe_needs_no_info_workaround():
    """The recipe of docs/vector-env.md (``GymWrapper`` of ``make_vec(..., autoreset_mode="same_step")``) builds and
    rolls out on the flagship and the seismic task, whose info has one more key (``ground_acceleration``)."""
    for env_id in (ENV.replace("Precision", "Oscillator"), "FracVarOrderSeismic-v1"):
        venv = gym.make_vec(env_id, num_envs=8, vectorization_mode="vector_entry_point", autoreset_mode="same_step")
        env = GymWrapper(venv)
        check_env_specs(env)
        td = env.rollout(3)
        assert td.batch_size == torch.Size([8, 3]) and ("next", "termination_code") in td.keys(True)
