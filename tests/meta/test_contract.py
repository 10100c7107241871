"""The bad-input contract: every public entry answers bad input with a ValueError / TypeError naming the
argument, and a rejected call leaves the state byte for byte as it was.

Each table below is (entry, argument name, bad value); every value kind is tried where it is bad:
NaN, +-inf, huge, zero, negative, wrong type, wrong shape, wrong length, an index out of range, an
unknown string.

"The state" is everything reachable from the object: a deep snapshot (``tests/_snapshot.py``) of the
unwrapped single env, of the whole vector env, the SB3 adapter, the batch solver and the solver,
compared bit for bit before and after the rejected call; ``test_the_snapshot_sees_*`` plant writes into a
step that then raises and check that the comparison names them.
"""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest
from _extras import need
from _snapshot import changes, snapshot

import fracdamp_env as fe
from agents import load_pretrained, make_controller
from fracdamp_env.envs.oscillator import FracVarOrderOscillatorEnv

NAN, INF = math.nan, math.inf
NONFINITE = [NAN, INF, -INF]
WRONG_TYPE = ["a", {}, [1.0, 2.0], object()]


def _r(v):
    """A repr that is the same in every process (test ids must be, for pytest-xdist)."""
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k!r}: {_r(x)}" for k, x in v.items()) + "}"
    return "object()" if type(v) is object else repr(v)


def _ids(pairs):
    return [f"{k}={_r(v)}" for k, v in pairs]


def _expect(fn, name):
    """Call ``fn``; it must raise ValueError/TypeError whose message names ``name`` (quoted)."""
    with pytest.raises((ValueError, TypeError)) as exc:
        fn()
    assert re.search(rf"'{re.escape(name)}'", str(exc.value)), (name, str(exc.value))


# ---------------------------------------------------------------- gym.make kwargs
_POS = NONFINITE + WRONG_TYPE + [0.0, -1.0]
MAKE = (
    [("eta", v) for v in NONFINITE + WRONG_TYPE + [-0.1]]
    + [(k, v) for k in ("omega_n", "mass", "guide_length", "dt", "max_force", "velocity_limit", "horizon")
       for v in _POS]
    + [(k, v) for k in ("action_cost", "position_weight", "velocity_weight", "obs_noise_std")
       for v in NONFINITE + WRONG_TYPE + [-1.0]]
    + [("omega_n", 1e200), ("dt", 1e308), ("max_force", 1e200), ("position_weight", 1e308), ("substeps", 0),
       ("substeps", -2), ("substeps", 1.5), ("substeps", "4"), ("substeps", 10**9)]
    + [(k, v) for k in ("order_law", "observation", "forcing", "accuracy", "scheme") for v in ("unknown", 3.5j)]
    + [("order_law", v) for v in (0.0, 1.5, -0.5, NAN)]
    + [(k, v) for k in ("eta_range", "omega_n_range", "amplitude_range", "x0_range", "v0_range")
       for v in ((1.0, 0.0), (NAN, 1.0), "ab", (0.0, INF), (1, 2, 3))]
    + [("omega_n_range", (0.0, 2.0)), ("eta_range", (-1.0, 0.5)), ("amplitude_range", (0.1, 5.0)),
       ("x0_range", (-2.0, 0.0)), ("v0_range", (0.0, 9.0))]
    + [("render_mode", "ascii")]
)
MAKE_FORCING = (
    [("forcing_amplitude", v) for v in NONFINITE + WRONG_TYPE + [1e308]]
    + [("forcing_frequency", v) for v in NONFINITE + WRONG_TYPE + [0.0, -2.0]]
    + [("forcing_phase", v) for v in NONFINITE + WRONG_TYPE]
)
MAKE_IMPULSE = [("impulse", v) for v in NONFINITE + WRONG_TYPE + [1e9]]


@pytest.mark.parametrize(("name", "value"), MAKE, ids=_ids(MAKE))
def test_make_kwargs(name, value):
    """``gym.make("FracVarOrderOscillator-v0", name=value)`` refuses each bad keyword of ``MAKE`` with a
    ValueError/TypeError naming it (x0_range, v0_range with amplitude_range=None)."""
    kw = {name: value}
    if name in ("x0_range", "v0_range"):
        kw["amplitude_range"] = None  # the flagship starts by amplitude; these are exclusive with it
    _expect(lambda: gym.make("FracVarOrderOscillator-v0", **kw), name)


@pytest.mark.parametrize(("name", "value"), MAKE_FORCING + MAKE_IMPULSE,
                         ids=_ids(MAKE_FORCING + MAKE_IMPULSE))
def test_make_forcing_kwargs(name, value):
    """``gym.make`` of the harmonic env (the impulse env for ``impulse``) refuses each bad forcing or impulse keyword
    with a ValueError/TypeError naming it."""
    env_id = "FracVarOrderImpulse-v0" if name == "impulse" else "FracVarOrderHarmonic-v0"
    _expect(lambda: gym.make(env_id, **{name: value}), name)


def test_make_and_make_vec_validate_through_one_make_config(monkeypatch):
    """The single and the vector env build their configuration with the same ``task_config.make_config`` (so
    ``test_make_kwargs`` covers both entries' keywords): a recording wrapper sees one call from each."""
    from fracdamp_env.envs import task_config

    calls = []
    real = task_config.make_config
    monkeypatch.setattr(task_config, "make_config", lambda **kw: calls.append(kw) or real(**kw))
    gym.make("FracVarOrderOscillator-v0", eta=0.3).close()
    gym.make_vec("FracVarOrderOscillator-v0", num_envs=2, vectorization_mode="vector_entry_point", eta=0.3).close()
    assert [c["eta"] for c in calls] == [0.3, 0.3]


# make_vec's own keywords, and one make_config case to show the refusal reaches the caller unchanged
MAKE_VEC = [MAKE[0], ("num_envs", 0), ("num_envs", 2.5), ("max_episode_steps", 0)]


@pytest.mark.parametrize(("name", "value"), MAKE_VEC, ids=_ids(MAKE_VEC))
def test_make_vec_kwargs(name, value):
    """``gym.make_vec(..., vectorization_mode="vector_entry_point")`` refuses a bad keyword naming it."""
    kw = {name: value}
    n = kw.pop("num_envs", 2)
    _expect(lambda: gym.make_vec("FracVarOrderOscillator-v0", num_envs=n, vectorization_mode="vector_entry_point",
                                 **kw), name)


# Second round (issue 29): ranges whose corners leave the floating-point range, a velocity limit whose cost
# overflows, denormal orders, and plants the memory cannot compute to the documented accuracy, refused at make.
MAKE_ROUND2 = [("omega_n_range", (1.0, 1e300)), ("eta_range", (0.0, 1e300)), ("omega_n_range", (1.0, 1e160)),
               ("velocity_limit", 1e200), ("velocity_limit", 1e150), ("order_law", 5e-324), ("order_law", 1e-7)]


@pytest.mark.parametrize(("name", "value"), MAKE_ROUND2, ids=_ids(MAKE_ROUND2))
def test_make_refuses_what_reset_or_step_could_not_do(name, value):
    """A plant whose reset or step would leave the floating-point range, or the documented accuracy, is refused
    at ``gym.make`` naming the keyword (``make_vec`` goes through the same ``make_config``)."""
    kw = {name: value, "amplitude_range": None}
    _expect(lambda: gym.make("FracVarOrderOscillator-v0", **kw), name)


def test_a_vector_step_whose_autoreset_raises_changes_nothing():
    """A callable law undefined at a drawn start: the autoreset's draws come before the step, and a refused
    draw puts the generators back, so the step raises with the env exactly as it was. (The refused step's
    actions differ from the last step's, so a write of them into the env is seen.)"""
    def law(x, v):
        return 2.0 if (v == 0.0 and x > 0.3) else 0.5  # invalid only at a resting start beyond 0.3 m

    venv = gym.make_vec("FracVarOrderOscillator-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        order_law=law, amplitude_range=None, x0_range=(0.35, 0.45), v0_range=0.0,
                        max_episode_steps=1)
    venv.reset(seed=0, options={"x0": 0.0})
    venv.step(np.zeros((2, 1), np.float32))  # both episodes truncate: the next step autoresets them
    before = _vector_state(venv)
    with pytest.raises(fe.OrderRangeError, match="'law'"):
        venv.step(np.full((2, 1), 0.5, np.float32))
    _assert_unchanged(before, venv)


NOT_NUMBERS = [["0.3"], np.array(["0.3"]), np.array([0.3 + 5j]), np.array([True]), [True], [0.3 + 0j]]


@pytest.mark.parametrize("value", NOT_NUMBERS, ids=[_r(v) for v in NOT_NUMBERS])
def test_strings_complex_and_bools_are_not_numbers(value):
    """String, complex and bool actions raise a TypeError naming 'action' (single env), 'actions' (vector env) or
    'force' (BatchSolver), each leaving its state unchanged."""
    env = gym.make("FracVarOrderOscillator-v0")
    env.reset(seed=1)
    before = _single_state(env)
    with pytest.raises(TypeError, match="'action'"):
        env.step(value)
    _assert_unchanged(before, env)
    venv = _venv()
    before = _vector_state(venv)
    with pytest.raises(TypeError, match="'actions'"):
        venv.step(np.repeat(np.asarray(value)[None, :], 3, axis=0))
    _assert_unchanged(before, venv)
    bs = _batch()
    before = snapshot(bs)
    with pytest.raises(TypeError, match="'force'"):
        bs.step(np.repeat(np.asarray(value), 4))
    _assert_unchanged(before, bs)


@pytest.mark.parametrize("value", [["0.1", "0.2", "0.3"], [True, False, True], np.array([0.1j] * 3)])
def test_vector_reset_options_must_be_numbers(value):
    """A vector reset with x0 options of strings, bools or complex numbers raises a TypeError naming options['x0'] and
    leaves the vector env unchanged."""
    venv = _venv()
    before = _vector_state(venv)
    with pytest.raises(TypeError, match=r"'options\['x0'\]'"):
        venv.reset(options={"x0": value})
    _assert_unchanged(before, venv)


def test_vector_info_masks_cannot_be_changed_by_a_caller():
    """The vector step's info masks _t, _q, _penalty and _cost are read-only (a write raises ValueError), and the next
    step's masks are all True."""
    venv = _venv()
    _, _, _, _, info = venv.step(np.zeros((3, 1), np.float32))
    for key in ("_t", "_q", "_penalty", "_cost"):
        with pytest.raises(ValueError, match="read-only"):
            info[key][0] = False
    _, _, _, _, info = venv.step(np.zeros((3, 1), np.float32))
    assert all(info[k].all() for k in ("_t", "_q", "_penalty", "_cost"))


# ---------------------------------------------------------------- env state snapshots
def _single_state(env):
    """The whole state of a single env: every attribute of the unwrapped env, recursively.

    (Not gymnasium's wrappers: TimeLimit zeroes its step count before it passes a reset on, and the
    passive checker marks its first step checked before the env has seen the action, refused or not.)
    """
    return snapshot(env.unwrapped)


def _vector_state(venv):
    """The whole state of a vector env (or of the SB3 adapter and the vector env it holds)."""
    return snapshot(venv)


def _assert_unchanged(before, obj):
    """Every leaf of ``obj``'s snapshot (of the unwrapped env for a gymnasium env) is as in ``before``; the
    message names the paths that changed."""
    diff = changes(before, snapshot(obj.unwrapped if isinstance(obj, gym.Env) else obj))
    assert not diff, f"the rejected call changed {diff}"


def _plant(monkeypatch, cls, write):
    """Make ``cls.step`` call ``write(env)`` first: a step that writes before it validates its argument."""
    step = cls.step

    def planted(self, action):
        write(self)
        return step(self, action)

    monkeypatch.setattr(cls, "step", planted)


SINGLE_PLANTS = [
    ("._last_u", lambda u: setattr(u, "_last_u", 0.75)),  # the attribute of issue 28
    (".step_function.u", lambda u: u.step_function.u.__setitem__(0, -0.25)),  # the last control, in place
    ("._np_random.bit_generator.state", lambda u: u.np_random.normal()),  # a draw
    (".solver.", lambda u: u.solver.state.__setitem__((0, 1), np.nan)),  # a NaN deep in the solver (a view)
    ("._scratch", lambda u: setattr(u, "_scratch", None)),  # a new attribute
]


@pytest.mark.parametrize(("path", "write"), SINGLE_PLANTS, ids=[p for p, _ in SINGLE_PLANTS])
def test_the_snapshot_sees_a_single_env_write_before_a_refusal(monkeypatch, path, write):
    """A step that writes ``path`` and then refuses a NaN action fails the comparison, which names ``path``
    (the same refusal without the write changes nothing)."""
    env = gym.make("FracVarOrderOscillator-v0")
    env.reset(seed=1)
    env.step(np.array([0.2], np.float32))
    before = _single_state(env)
    _expect(lambda: env.step(np.array([NAN], np.float32)), "action")
    assert changes(before, _single_state(env)) == []
    _plant(monkeypatch, FracVarOrderOscillatorEnv, write)
    _expect(lambda: env.step(np.array([NAN], np.float32)), "action")
    diff = changes(before, _single_state(env))
    assert diff and all(p.startswith(path) for p in diff), diff
    with pytest.raises(AssertionError, match=re.escape(path)):
        _assert_unchanged(before, env)


VECTOR_PLANTS = [
    (".step_function.u", lambda v: v.step_function.u.__setitem__(0, 0.5)),  # what was '_u' in issue 28
    ("._rngs[1].bit_generator.state", lambda v: v.np_randoms[1].uniform()),  # one env's generator
    (".params[2]", lambda v: v.params.__setitem__(2, fe.OscillatorParams(eta=0.3))),  # a list entry
    (".solver.", lambda v: v.solver.state.__setitem__((1, 9), -0.0)),  # XP, 0.0 in a trapezoid: one bit
]


@pytest.mark.parametrize(("path", "write"), VECTOR_PLANTS, ids=[p for p, _ in VECTOR_PLANTS])
def test_the_snapshot_sees_a_vector_env_write_before_a_refusal(monkeypatch, path, write):
    """As for the single env: a write into the vector env before it refuses actions of the wrong shape."""
    venv = _venv()
    before = _vector_state(venv)
    _expect(lambda: venv.step(np.zeros((2, 1))), "actions")
    assert changes(before, _vector_state(venv)) == []
    _plant(monkeypatch, type(venv), write)
    _expect(lambda: venv.step(np.zeros((2, 1))), "actions")
    diff = changes(before, _vector_state(venv))
    assert diff and all(p.startswith(path) for p in diff), diff


def test_the_snapshot_compares_arrays_bit_for_bit():
    """NaN in the same places is no change; a NaN moved, a sign of zero, a dtype, a rebinding to a copy of a
    shared array and a reordered list are."""
    a = np.array([1.0, NAN, 0.0])
    shared = np.arange(3.0)
    base = {"a": a, "b": shared, "c": shared, "l": [1, 2.0]}
    snap = snapshot(base)
    assert changes(snap, snapshot({"a": a.copy(), "b": shared, "c": shared, "l": [1, 2.0]})) == []
    assert changes(snap, snapshot({**base, "a": np.array([NAN, 1.0, 0.0])})) == ["['a']"]
    assert changes(snap, snapshot({**base, "a": np.array([1.0, NAN, -0.0])})) == ["['a']"]
    assert changes(snap, snapshot({**base, "a": a.astype(np.float32)})) == ["['a']"]
    assert changes(snap, snapshot({**base, "c": shared.copy()})) == ["['c']"]
    assert changes(snap, snapshot({**base, "l": [2.0, 1]})) == ["['l'][0]", "['l'][1]"]


RESET = (
    [("options", v) for v in ("notadict", 3, [("x0", 0.1)])]
    + [("options", {"y": 1.0}), ("options", {"x0": 0.1, "z": 0.0})]
    + [(k, {k: v}) for k in ("x0", "v0") for v in NONFINITE + WRONG_TYPE + [1e9, -1e9, np.zeros(2)]]
    + [("seed", v) for v in (-1, 1.5, "a", [1, 2])]
)


@pytest.mark.parametrize(("name", "value"), RESET, ids=_ids(RESET))
def test_single_reset_keeps_state(name, value):
    """A bad ``seed`` or ``options`` to a single env's reset mid-episode raises naming the argument and leaves the
    unwrapped env's snapshot unchanged."""
    env = gym.make("FracVarOrderOscillator-v0")
    env.reset(seed=3)
    env.step(np.array([0.4], np.float32))
    before = _single_state(env)
    if name == "seed":
        _expect(lambda: env.reset(seed=value), name)
    else:
        _expect(lambda: env.reset(options=value), name)
    _assert_unchanged(before, env)


STEP = [("action", v) for v in [*WRONG_TYPE, None, np.array([NAN], np.float32), np.array([INF]), np.array([-INF]),
                                np.zeros(2, np.float32), np.zeros((1, 1)), np.float32(0.1), np.array(["a"])]]


@pytest.mark.parametrize(("name", "value"), STEP, ids=_ids(STEP))
def test_single_step_keeps_state(name, value):
    """A bad action to ``step`` (through ``gym.make`` and on the bare env class) raises naming 'action' and leaves the
    unwrapped env's snapshot unchanged."""
    for env in (gym.make("FracVarOrderOscillator-v0"), FracVarOrderOscillatorEnv()):
        env.reset(seed=1)
        env.step(np.array([0.2], np.float32))
        before = _single_state(env)
        _expect(lambda env=env: env.step(value), name)
        _assert_unchanged(before, env)


def _venv(n=3, **kw):
    venv = gym.make_vec("FracVarOrderOscillator-v0", num_envs=n, vectorization_mode="vector_entry_point", **kw)
    venv.reset(seed=5)
    venv.step(np.full((n, 1), 0.3, np.float32))
    return venv


VSTEP = [("actions", v) for v in [np.zeros((2, 1)), np.zeros((3, 2)), np.zeros(4), "abc", None, {},
                                  np.full((3, 1), NAN), np.array([[0.1], [INF], [0.0]]), np.array([["a"]] * 3)]]
VRESET = ([("options", {"x0": v}) for v in (np.zeros(2), np.zeros((3, 3)), np.full(3, NAN), "a", np.full(3, 5.0))]
          + [("options", "notadict"), ("options", {"w": 0.0})]
          + [("seed", v) for v in ([1, 2], [1, 2, "a"], -3, 2.5, "s")])


VECTOR_CASES = [pytest.param(k, v, id=i)
                for (k, v), i in zip(VSTEP + VRESET, _ids(VSTEP + VRESET), strict=True)]


@pytest.mark.parametrize(("name", "value"), VECTOR_CASES)
def test_vector_entries_keep_state(name, value):
    """Bad ``actions``, ``seed`` or ``options`` to the vector env raise naming them (options['x0'] for a bad x0) and
    leave the vector env's snapshot unchanged."""
    venv = _venv()
    before = _vector_state(venv)
    if name == "actions":
        _expect(lambda: venv.step(value), "actions")
    elif name == "seed":
        _expect(lambda: venv.reset(seed=value), "seed")
    else:
        key = next(iter(value)) if isinstance(value, dict) and value else None
        names = {"x0": "options['x0']"}
        _expect(lambda: venv.reset(options=value), names.get(key, "options") if key != "w" else "options")
    _assert_unchanged(before, venv)


def test_vector_step_before_reset_is_refused():
    """Stepping the vector env or the bare single env before any reset raises ``gym.error.ResetNeeded``."""
    venv = gym.make_vec("FracVarOrderOscillator-v0", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(gym.error.ResetNeeded):
        venv.step(np.zeros((2, 1), np.float32))
    env = FracVarOrderOscillatorEnv()
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(1, np.float32))


# ---------------------------------------------------------------- simulate, exact_constant_order
SIMULATE = (
    [(k, v) for k in ("eta", "x0", "v0") for v in NONFINITE + WRONG_TYPE]
    + [(k, v) for k in ("omega_n", "mass", "guide_length", "t_final", "dt") for v in NONFINITE + WRONG_TYPE + [0.0,
                                                                                                       -1.0]]
    + [("t_final", 1e308), ("t_final", 6.005), ("omega_n", 1e200), ("eta", -0.5)]
    + [(k, "unknown") for k in ("method", "accuracy", "scheme", "law")]
    + [("substeps", v) for v in (0, -1, 1.5, "2", 10**9)]
    + [("control", v) for v in (np.zeros(3), np.full(600, NAN), "a")]
)


@pytest.mark.parametrize(("name", "value"), SIMULATE, ids=_ids(SIMULATE))
@pytest.mark.parametrize("method", ["fast", "direct"])
def test_simulate(name, value, method):
    """``fe.simulate`` (by the fast and the direct method) with each bad keyword of ``SIMULATE`` raises a
    ValueError/TypeError naming it."""
    if name == "method":
        method = value
    kw = {} if name in ("method", "law") else {name: value}
    law = value if name == "law" else "viscoelastic"
    _expect(lambda: fe.simulate(law, method=method, t_final=0.05 if name not in ("t_final", "control") else 6.0,
                                **kw), name)


EXACT = ([("t", v) for v in (np.array([NAN]), np.array([-1.0]), "a")] + [("q", v) for v in NONFINITE + [0.0, 1.5, "a"]]
         + [(k, v) for k in ("eta", "x0", "v0") for v in NONFINITE + ["a"]]
         + [("dps", v) for v in (0, -5, 10, "a", 20.5)] + [("omega_n", 0.0), ("mass", -1.0)])


@pytest.mark.parametrize(("name", "value"), EXACT, ids=_ids(EXACT))
def test_exact_constant_order(name, value):
    """``fe.exact_constant_order`` with each bad t, q, plant, start or dps of ``EXACT`` raises naming that argument."""
    kw = {"t": [0.5], "q": 0.5, name: value}
    _expect(lambda: fe.exact_constant_order(kw.pop("t"), kw.pop("q"), **kw), name)


# ---------------------------------------------------------------- BatchSolver, Solver
def _batch(scheme="trapezoid"):
    bs = fe.BatchSolver("viscoelastic", 4, scheme=scheme)
    bs.reset([0.1, -0.2, 0.3, 0.0], 0.5)
    bs.step(np.full(4, 0.2))
    return bs


BATCH_CALLS = (
    [("idx", lambda bs, v=v: bs.reset(0.3, 0.0, idx=v)) for v in ([16], [4], [-1], [100000000], [0.5], [True],
                                                                     [[0, 1]], [1, 1], "a")]
    + [("x0", lambda bs, v=v: bs.reset(v, 0.0)) for v in (np.zeros(3), np.full(4, NAN), "a", np.zeros((2, 2)))]
    + [("v0", lambda bs, v=v: bs.reset(0.0, v, idx=[0, 1])) for v in (np.zeros(3), INF, "a")]
    + [("force", lambda bs, v=v: bs.step(v)) for v in (np.zeros(3), np.full(4, NAN), INF, "a", np.zeros((4, 2)))]
    + [("state", lambda bs, v=v: bs.set_state(v)) for v in (np.zeros((3, 5)), "a", None)]
    + [("state", lambda bs: bs.set_state(np.full_like(bs.get_state(), NAN)))]
    + [("params", lambda bs, v=v: bs.set_params(v)) for v in ([fe.OscillatorParams()] * 3, ["a"] * 4, "abcd", None)]
    + [("idx", lambda bs: bs.set_params([fe.OscillatorParams()], idx=[7]))]
)


@pytest.mark.parametrize(("name", "call"), BATCH_CALLS, ids=[f"{k}-{i}" for i, (k, _) in enumerate(BATCH_CALLS)])
def test_batch_solver_keeps_state(name, call):
    """Each bad call of ``BATCH_CALLS`` on a stepped BatchSolver (reset, step, set_state, set_params) raises naming its
    argument and leaves the solver's snapshot unchanged."""
    bs = _batch()
    before = snapshot(bs)
    _expect(lambda: call(bs), name)
    _assert_unchanged(before, bs)


BATCH_MAKE = ([("num", v) for v in (0, -1, 2.5, "a")] + [("dt", v) for v in NONFINITE + [0.0, "a"]]
              + [("substeps", v) for v in (0, 2.5, 10**9)] + [("horizon", v) for v in NONFINITE + [0.0]]
              + [("accuracy", "coarse"), ("scheme", "rk4"), ("law", "elastic"),
                 ("params", [fe.OscillatorParams()] * 2)])


@pytest.mark.parametrize(("name", "value"), BATCH_MAKE, ids=_ids(BATCH_MAKE))
def test_batch_solver_construction(name, value):
    """``fe.BatchSolver`` with a bad num, dt, substeps, horizon, accuracy, scheme, law or params raises naming it."""
    kw = {"num": 4, name: value}
    law = kw.pop("law", "viscoelastic")
    _expect(lambda: fe.BatchSolver(law, **kw), name)


def test_am3_refuses_steps_it_does_not_resolve():
    """The am3 scheme refuses a stiff plant (it returned velocities off by 0.3 m/s at omega_n = 80)."""
    for kw in ({"omega_n": 80.0}, {"omega_n": 500.0}, {"omega_n": 20.0, "eta": 0.0}):
        _expect(lambda kw=kw: fe.simulate("viscoelastic", scheme="am3", **kw), "substeps")
    fe.simulate("viscoelastic", scheme="am3", omega_n=20.0, substeps=8, t_final=0.05)  # resolved: accepted
    _expect(lambda: gym.make("FracVarOrderPrecision-v0", scheme="am3", omega_n_range=(1.0, 60.0)), "substeps")
    bs = fe.BatchSolver("viscoelastic", 2, scheme="am3")
    bs.reset(0.1, 0.0)
    before = snapshot(bs)
    _expect(lambda: bs.set_params([fe.OscillatorParams(omega_n=80.0)] * 2), "substeps")
    _assert_unchanged(before, bs)


SOLVER = ([("x0", lambda s, v=v: s.reset(v, 0.0)) for v in NONFINITE + ["a"]]
          + [("force", lambda s, v=v: s.step(v)) for v in NONFINITE + ["a", [1.0, 2.0]]])


@pytest.mark.parametrize(("name", "call"), SOLVER, ids=[f"{k}-{i}" for i, (k, _) in enumerate(SOLVER)])
def test_solver_keeps_state(name, call):
    """A bad x0 to ``reset`` or force to ``step`` of a stepped ``fe.Solver`` raises naming it and leaves its snapshot
    unchanged."""
    s = fe.Solver("viscoelastic")
    s.reset(0.1, 0.4)
    s.step(0.3)
    before = snapshot(s)
    _expect(lambda: call(s), name)
    _assert_unchanged(before, s)


@pytest.mark.parametrize("q", [2.0, NAN, -0.5, "s"])
def test_callable_law_out_of_range_at_reset_names_law_and_q(q):
    """A callable law returning 2.0, NaN, -0.5 or a string raises OrderRangeError at the env's reset naming 'law' and
    the value returned, and at ``Solver.reset`` naming 'law'."""
    env = gym.make("FracVarOrderOscillator-v0", order_law=lambda x, v: q)
    with pytest.raises(fe.OrderRangeError, match=r"'law' \(.*callable.*\) (gave q = |returned )" + re.escape(repr(q))):
        env.reset(seed=0)
    with pytest.raises(fe.OrderRangeError, match=r"'law'"):
        fe.Solver(lambda x, v: q).reset(0.0, 0.0)


# ---------------------------------------------------------------- controllers, pretrained
def _controller_cases():
    single = lambda: gym.make("FracVarOrderOscillator-v0")  # noqa: E731
    vector = lambda: gym.make_vec("FracVarOrderOscillator-v0", num_envs=2,  # noqa: E731
                                  vectorization_mode="vector_entry_point")
    cases = [("name=None", lambda: make_controller(None, single()), "name"),
             ("name=3", lambda: make_controller(3, single()), "name"),
             ("name=unknown", lambda: make_controller("no-such-controller", single()), "no-such-controller")]
    for name in ("passive", "pd", "fopid", "lqr", "mpc", "optimal", "sac"):
        cases += [(f"{name}-vector", lambda name=name: make_controller(name, vector()), name),
                  (f"{name}-object", lambda name=name: make_controller(name, object()), "env"),
                  (f"{name}-None", lambda name=name: make_controller(name, None), "env")]
    cases += [("sac-no-spec", lambda: make_controller("sac", FracVarOrderOscillatorEnv(observation="full")), "sac"),
              ("pd-kp-nan", lambda: make_controller("pd", single(), kp=NAN, kd=1.0), "kp"),
              ("pretrained-ddpg", lambda: load_pretrained("ddpg", "FracVarOrderHarmonic-v0"), "algo"),
              ("pretrained-env", lambda: load_pretrained("sac", "NoSuchEnv-v0"), "env_id"),
              ("pretrained-algo-3", lambda: load_pretrained(3, "FracVarOrderOscillator-v0"), "algo")]
    return cases


CONTROLLER_CASES = _controller_cases()


@pytest.mark.parametrize(("fn", "name"), [c[1:] for c in CONTROLLER_CASES], ids=[c[0] for c in CONTROLLER_CASES])
def test_make_controller_and_load_pretrained(fn, name):
    """Each bad ``make_controller`` or ``load_pretrained`` call of ``CONTROLLER_CASES`` (bad name, vector or missing
    env, no spec, NaN gain, unknown algo or env id) raises naming the argument."""
    _expect(fn, name)


OBS = [np.array([NAN, 0.0, 0.5]), np.array([0.0, INF, 0.5]), "abc", np.zeros(0), None]


@pytest.mark.parametrize("obs", OBS, ids=[repr(o) for o in OBS])
@pytest.mark.parametrize("name", ["passive", "pd", "lqr"])
def test_controllers_refuse_bad_observations(name, obs):
    """The passive, PD and LQR controllers' ``predict`` refuses a NaN or inf, string, empty or None observation naming
    'observation'."""
    env = gym.make("FracVarOrderOscillator-v0")
    env.reset(seed=0)
    ctrl = make_controller(name, env, **({"kp": 1.0, "kd": 1.0} if name == "pd" else {}))
    _expect(lambda: ctrl.predict(obs), "observation")


def test_residual_agents_are_made_by_name():
    """The shipped residual agent ("sac+lqr") is a registered controller name, bound to its env."""
    env = gym.make("FracVarOrderPrecision-v0", observation="full")
    agent = make_controller("sac+lqr", env)
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs)
    assert action.shape == (1,) and np.all(np.isfinite(action))


SHAPES = [np.zeros(4), np.zeros(48), np.zeros(2), np.zeros((3, 1)), np.zeros((2, 4)), np.zeros((0, 3)),
          np.zeros((1, 1, 3)), np.float64(0.0)]


@pytest.mark.parametrize("obs", SHAPES, ids=[f"shape{np.shape(o)}" for o in SHAPES])
@pytest.mark.parametrize("name", ["passive", "pd", "lqr", "optimal", "ppo"])
def test_controllers_refuse_wrong_observation_shapes(name, obs):
    """Every controller checks the observation's shape against its env's (the model's for an SB3 agent):
    a (4,) or (48,) observation of a 3-entry env is refused, not broadcast, and (3, 1) is not three
    observations."""
    env = gym.make("FracVarOrderOscillator-v0")
    good, _ = env.reset(seed=0)
    ctrl = make_controller(name, env, **({"kp": 1.0, "kd": 1.0} if name == "pd" else {}))
    _expect(lambda: ctrl.predict(obs), "observation")
    if name != "optimal":  # (the optimal control would plan a whole episode here)
        assert ctrl.predict(good)[0].shape == (1,)
        assert ctrl.predict(good[None])[0].shape == (1, 1)


@pytest.mark.parametrize("obs", [np.zeros(3), np.zeros((1, 48)), np.zeros((48, 1))], ids=["(3,)", "(1,48)", "(48,1)"])
def test_residual_agent_refuses_wrong_observation_shapes(obs):
    """The "sac+lqr" agent refuses observations of shape (3,), (1, 48) and (48, 1) naming 'observation', and acts with
    shape (1,) on a good one."""
    env = gym.make("FracVarOrderPrecision-v0", observation="full")
    good, _ = env.reset(seed=0)
    agent = make_controller("sac+lqr", env)
    _expect(lambda: agent.predict(obs), "observation")
    assert agent.predict(good)[0].shape == (1,)


def test_pretrained_agent_refuses_wrong_observation_shapes():
    """The pretrained PPO agent refuses (4,), (3, 1) and (2, 2) observations naming 'observation'; a (3,) observation
    gives a (1,) action and a (2, 3) batch (2, 1)."""
    agent = load_pretrained("ppo", "FracVarOrderOscillator-v0")
    for obs in (np.zeros(4), np.zeros((3, 1)), np.zeros((2, 2))):
        _expect(lambda obs=obs: agent.predict(obs), "observation")
    assert agent.predict(np.zeros(3))[0].shape == (1,)
    assert agent.predict(np.zeros((2, 3)))[0].shape == (2, 1)


# ---------------------------------------------------------------- the SB3 adapter
def _sb3_env(n=3):
    need("stable_baselines3", "train")
    from fracdamp_env.envs.sb3 import make_sb3_vec_env

    env = make_sb3_vec_env("FracVarOrderOscillator-v0", num_envs=n, seed=5)
    env.reset()
    env.step(np.full((n, 1), 0.3, np.float32))
    return env


SB3_ACTIONS = [np.zeros((1, 3)), np.zeros((3, 2)), np.zeros(4), np.zeros((1, 1, 3)), np.zeros(1), "abc", None, {},
               [[0.1], [0.2, 0.3], [0.0]], np.full((3, 1), NAN), np.array([0.1, INF, 0.0])]


@pytest.mark.parametrize("value", [pytest.param(v, id=f"{i}-{_r(v)[:20]}") for i, v in enumerate(SB3_ACTIONS)])
def test_sb3_vec_env_refuses_bad_actions(value):
    """SB3VecEnv takes actions of shape (N, 1) or (N,) only (it reshaped (1, 3) into three actions)."""
    env = _sb3_env()
    before = _vector_state(env)
    _expect(lambda: env.step(value), "actions")
    _assert_unchanged(before, env)
    env.step(np.zeros(3))  # both shapes it accepts still step
    env.step(np.zeros((3, 1)))


SB3_OPTIONS = [("options", [{"x0": 0.1}, {}, {"x0": 0.3}]), ("options", [{"x0": 0.1}, None, None]),
               ("options", [{"x0": 0.1}]), ("options", [3, 4, 5]), ("options", "x0"), ("options", [{"w": 0.0}] * 3),
               ("options['x0']", [{"x0": "a"}] * 3), ("options['x0']", [{"x0": 9.0}] * 3),
               ("options['v0']", [{"v0": NAN}] * 3)]


@pytest.mark.parametrize(("name", "value"), SB3_OPTIONS, ids=[f"{i}-{n}" for i, (n, _) in enumerate(SB3_OPTIONS)])
def test_sb3_vec_env_refuses_bad_options_and_keeps_the_set_ones(name, value):
    """``SB3VecEnv.set_options`` refuses each bad value naming it and leaves the adapter unchanged: the next reset still
    starts at the x0 = 0.1, 0.2, 0.3 set before."""
    env = _sb3_env()
    env.set_options([{"x0": 0.1}, {"x0": 0.2}, {"x0": 0.3}])
    before = _vector_state(env)
    _expect(lambda: env.set_options(value), name)
    _assert_unchanged(before, env)
    np.testing.assert_array_equal(env.reset()[:, 0], np.array([0.1, 0.2, 0.3], np.float32))


def test_sb3_vec_env_passes_each_env_its_own_options():
    """set_options([{x0: .1}, {x0: .2}, {x0: .3}]) started all three envs at 0.1 (only env 0's were read)."""
    env = _sb3_env()
    env.set_options([{"x0": 0.1, "v0": 0.0}, {"x0": 0.2, "v0": -0.1}, {"x0": 0.3, "v0": 0.2}])
    obs = env.reset()
    np.testing.assert_array_equal(obs[:, 0], np.array([0.1, 0.2, 0.3], np.float32))
    np.testing.assert_array_equal(obs[:, 1], np.array([0.0, -0.1, 0.2], np.float32))
    env.set_options({"x0": -0.25})  # one dict: the same for every env
    np.testing.assert_array_equal(env.reset()[:, 0], np.full(3, -0.25, np.float32))
    assert not np.allclose(env.reset()[:, 0], -0.25)  # options hold for one reset, as in SB3
