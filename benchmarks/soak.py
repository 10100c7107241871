"""Soak test: a million env-steps across every registered id, single and vector, with random actions,
random resets and occasional bad actions; counts non-finite values, unexpected exceptions and memory growth.

    python -m benchmarks.soak [--steps 1000000] [--num-envs 64] [--seed 0]

For every id it runs a vector env of ``--num-envs`` envs (autoresets) and a single env through
``gym.make`` (resets with random seeds and, now and then, random ``options``), with actions drawn
uniformly from [-1.5, 1.5] (so some are clipped). About one step in 500 is offered a bad action
(NaN, inf, a string, a complex number, a bool or a wrong shape), which must be refused with
ValueError/TypeError and change nothing; the next step then goes on as if it had not been offered.
Every observation, reward and info value is checked to be finite, and the vector env's info masks
to be read-only. RSS (resident memory, from /proc/self/status) is printed after
a warm-up round (compilation, first allocations) and at the end; the steps are split evenly over
the ids, 80 % vector, 20 % single env. Prints one line per id and a summary; exits 1 if a
non-finite value or an unexpected exception was seen.

On top of those steps (another 5 % per id), the SB3 adapter (``SB3VecEnv``, when
stable-baselines3 is installed) is stepped with now and then per-env reset options, each env of
which must start from its own ``x0``, and wrongly shaped actions ((1, N), (N + 1,)), which must be
refused with the state unchanged; and every id's passive, PD and LQR controllers are offered
observations of the wrong shape, which they must refuse. Bad flags (``--steps 0``) are refused by
argparse before any work (exit status 2).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import gymnasium as gym
import numpy as np

import fracdamp_env  # noqa: F401  (registers the ids)
from fracdamp_env.envs import ENV_IDS

BAD_ACTIONS = [np.array([np.nan], np.float32), np.array([np.inf]), "a", np.zeros(3, np.float32),
               # strings, complex numbers and bools are not numbers (issue 29, item 10)
               ["0.3"], np.array(["0.3"]), np.array([0.3 + 5j]), np.array([True])]
VECTOR_BAD = ["nan", "0.3", "complex", "bool"]
"""The kinds of bad vector actions offered now and then: a NaN entry, strings, complex numbers, bools."""


def rss_mib() -> float:
    """Resident set size of this process in MiB (VmRSS of /proc/self/status; max RSS elsewhere)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _finite_info(info: dict) -> bool:
    for k, v in info.items():
        if k.startswith("_") or k == "termination":
            continue
        if not np.all(np.isfinite(np.asarray(v, dtype=np.float64))):
            return False
    return True


class Tally:
    """Counts of one soak run."""

    def __init__(self) -> None:
        self.steps = 0
        self.non_finite = 0
        self.unexpected: list[str] = []
        self.rejected = 0
        self.episodes = 0

    def check(self, obs: object, reward: object, info: dict) -> None:
        if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(reward)) and _finite_info(info)):
            self.non_finite += 1


def soak_single(env_id: str, steps: int, rng: np.random.Generator, tally: Tally) -> None:
    """``steps`` steps of one gym.make env with random resets, options and occasional bad actions."""
    env = gym.make(env_id)
    cfg = env.unwrapped.config
    obs, info = env.reset(seed=int(rng.integers(2**31)))
    tally.check(obs, 0.0, info)
    for _ in range(steps):
        if rng.random() < 0.002:
            before = env.unwrapped.solver.get_state()
            try:
                env.step(BAD_ACTIONS[int(rng.integers(len(BAD_ACTIONS)))])
                tally.unexpected.append(f"{env_id}: a bad action was accepted")
            except (ValueError, TypeError):
                tally.rejected += 1
            except Exception as exc:  # noqa: BLE001  (counted and reported)
                tally.unexpected.append(f"{env_id}: {type(exc).__name__}: {exc}")
            if not np.array_equal(before, env.unwrapped.solver.get_state()):
                tally.unexpected.append(f"{env_id}: a refused action changed the state")
        try:
            obs, r, term, trunc, info = env.step(rng.uniform(-1.5, 1.5, 1).astype(np.float32))
        except Exception as exc:  # noqa: BLE001
            tally.unexpected.append(f"{env_id}: {type(exc).__name__}: {exc}")
            term = trunc = True
        else:
            tally.check(obs, r, info)
        tally.steps += 1
        if term or trunc or rng.random() < 0.003:
            tally.episodes += 1
            opts = None
            if rng.random() < 0.3:
                opts = {"x0": float(rng.uniform(-0.5, 0.5) * cfg.plant.guide_length)}
            try:
                obs, info = env.reset(seed=int(rng.integers(2**31)) if rng.random() < 0.5 else None, options=opts)
            except Exception as exc:  # noqa: BLE001
                tally.unexpected.append(f"{env_id}: reset: {type(exc).__name__}: {exc}")
            else:
                tally.check(obs, 0.0, info)
    env.close()


def soak_vector(env_id: str, steps: int, num_envs: int, rng: np.random.Generator, tally: Tally) -> None:
    """About ``steps`` env-steps of a vector env of ``num_envs`` envs (autoresets, occasional bad actions)."""
    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    obs, info = venv.reset(seed=int(rng.integers(2**31)))
    tally.check(obs, 0.0, info)
    for _ in range(max(1, steps // num_envs)):
        if rng.random() < 0.002:
            kind = VECTOR_BAD[int(rng.integers(len(VECTOR_BAD)))]
            a = rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32)
            if kind == "nan":
                a[int(rng.integers(num_envs)), 0] = np.nan
            else:
                a = {"0.3": a.astype(str), "complex": a + 1j, "bool": a > 0}[kind]
            try:
                venv.step(a)
                tally.unexpected.append(f"{env_id} (vector): a {kind} action was accepted")
            except (ValueError, TypeError):
                tally.rejected += 1
        try:
            obs, r, term, trunc, info = venv.step(rng.uniform(-1.5, 1.5, (num_envs, 1)).astype(np.float32))
        except Exception as exc:  # noqa: BLE001
            tally.unexpected.append(f"{env_id} (vector): {type(exc).__name__}: {exc}")
            obs, info = venv.reset()
            continue
        tally.check(obs, r, info)
        if info["_t"].flags.writeable:  # the masks are read-only: a caller cannot change later steps' (item 5)
            tally.unexpected.append(f"{env_id} (vector): the info masks are writable")
        tally.steps += num_envs
        tally.episodes += int(np.sum(term | trunc))
    venv.close()


def soak_sb3(env_id: str, steps: int, num_envs: int, rng: np.random.Generator, tally: Tally) -> None:
    """About ``steps`` env-steps of ``SB3VecEnv``: per-env reset options and wrongly shaped actions now and then."""
    try:
        from fracdamp_env.envs.sb3 import make_sb3_vec_env

        env = make_sb3_vec_env(env_id, num_envs=num_envs, seed=int(rng.integers(2**31)))
    except ImportError:  # no stable-baselines3: nothing to soak
        return
    solver = env.venv.solver
    cfg = env.venv.config
    obs = env.reset()
    tally.check(obs, 0.0, {})
    bad_shapes = [(1, num_envs), (num_envs + 1,), (num_envs, 2)]
    for _ in range(max(1, steps // num_envs)):
        r = rng.random()
        if r < 0.05:
            x0 = rng.uniform(-0.5, 0.5, num_envs) * cfg.plant.guide_length
            env.set_options([{"x0": float(v)} for v in x0])
            obs = env.reset()
            tally.episodes += num_envs
            if not np.array_equal(solver.x, x0):
                tally.unexpected.append(f"{env_id} (SB3): the per-env reset options were not each env's own")
        elif r < 0.1:
            before = solver.get_state()
            shape = bad_shapes[int(rng.integers(len(bad_shapes)))]
            if shape != (num_envs,):
                try:
                    env.step(np.zeros(shape, np.float32))
                    tally.unexpected.append(f"{env_id} (SB3): actions of shape {shape} were accepted")
                except (ValueError, TypeError):
                    tally.rejected += 1
                if not np.array_equal(before, solver.get_state()):
                    tally.unexpected.append(f"{env_id} (SB3): refused actions changed the state")
        try:
            obs, rew, dones, _ = env.step(rng.uniform(-1.5, 1.5, (num_envs, 1)).astype(np.float32))
        except Exception as exc:  # noqa: BLE001
            tally.unexpected.append(f"{env_id} (SB3): {type(exc).__name__}: {exc}")
            obs = env.reset()
            continue
        tally.check(obs, rew, {})
        tally.steps += num_envs
        tally.episodes += int(np.sum(dones))
    env.close()


def soak_controllers(env_id: str, rng: np.random.Generator, tally: Tally) -> None:
    """The passive, PD and LQR controllers of ``env_id`` act on its observations and refuse other shapes."""
    from agents import make_controller

    env = gym.make(env_id)
    obs, _ = env.reset(seed=int(rng.integers(2**31)))
    d = obs.shape[0]
    for name, kw in (("passive", {}), ("pd", {"kp": 1.0, "kd": 1.0}), ("lqr", {})):
        ctrl = make_controller(name, env, **kw)
        a, _ = ctrl.predict(obs)
        tally.check(a, 0.0, {})
        for bad in (np.zeros(d + 1), np.zeros((d, 1)), np.zeros(max(d - 1, 1)), np.zeros((1, 1, d))):
            try:
                ctrl.predict(bad)
                tally.unexpected.append(f"{env_id}: {name} accepted an observation of shape {bad.shape}")
            except (ValueError, TypeError):
                tally.rejected += 1
    env.close()


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    from training.cli import positive_int, seed_int

    ap = argparse.ArgumentParser(prog="python -m benchmarks.soak", description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=positive_int, default=1_000_000)
    ap.add_argument("--num-envs", type=positive_int, default=64)
    ap.add_argument("--seed", type=seed_int, default=0)
    a = ap.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    warm = Tally()
    for env_id in ENV_IDS:  # compile every path and make the first allocations before measuring
        soak_vector(env_id, 4 * a.num_envs, a.num_envs, rng, warm)
        soak_single(env_id, 300, rng, warm)
        soak_sb3(env_id, 4 * a.num_envs, a.num_envs, rng, warm)
        soak_controllers(env_id, rng, warm)
    rss0 = rss_mib()
    total = Tally()
    t0 = time.perf_counter()
    per_id = a.steps // len(ENV_IDS)
    for env_id in ENV_IDS:
        t = Tally()
        t1 = time.perf_counter()
        soak_vector(env_id, int(0.8 * per_id), a.num_envs, rng, t)
        soak_single(env_id, per_id - int(0.8 * per_id), rng, t)
        soak_sb3(env_id, max(per_id // 20, 1), a.num_envs, rng, t)
        print(f"{env_id}: {t.steps} steps, {t.episodes} episodes, {t.rejected} bad actions refused, "
              f"{t.non_finite} non-finite, {len(t.unexpected)} unexpected exceptions, "
              f"{time.perf_counter() - t1:.1f} s, RSS {rss_mib():.1f} MiB", flush=True)
        for k in ("steps", "non_finite", "rejected", "episodes"):
            setattr(total, k, getattr(total, k) + getattr(t, k))
        total.unexpected += t.unexpected
    rss1 = rss_mib()
    print(f"total: {total.steps} steps, {total.episodes} episodes, {total.rejected} bad actions refused, "
          f"{total.non_finite} non-finite values, {len(total.unexpected) + len(warm.unexpected)} unexpected "
          f"exceptions, {time.perf_counter() - t0:.0f} s")
    print(f"RSS after warm-up {rss0:.1f} MiB, at the end {rss1:.1f} MiB: growth {rss1 - rss0:+.2f} MiB")
    for msg in (warm.unexpected + total.unexpected)[:20]:
        print("  unexpected:", msg)
    ok = total.non_finite == 0 and warm.non_finite == 0 and not total.unexpected and not warm.unexpected
    return 0 if ok and math.isfinite(rss1) else 1


if __name__ == "__main__":
    sys.exit(main())
