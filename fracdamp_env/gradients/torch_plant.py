"""torch interface of the plant's gradients: a control interval as a ``torch.autograd.Function`` (needs torch).

:func:`plant_step` advances a batch of solver rows by one control interval of a
:class:`fracdamp_env.BatchSolver` (its law, memory nodes, dt and sub-steps) and is differentiable in the
rows' differentiable columns, the forces and the parameter columns, with the exact reverse mode of
:func:`fracdamp_env.gradients.vjp.step_vjp` (float64 throughout, on the CPU: the tensors are moved to numpy for
the compiled kernel). The rows are split as in :mod:`fracdamp_env.model.layout`: ``z`` holds the differentiable
columns :data:`DIFF_COLUMNS` (x, v, the last y, the regular part, the order and every memory mode), ``consts``
the others (:func:`const_columns`: the clock, x0, v0, ...), which are constants of an episode and come back
updated but not differentiated. Importing this module needs torch; the
core package does not import it.

The design leaves room for another backend: the Function only calls
:func:`fracdamp_env.gradients.vjp.forward_arrays` and ``vjp_arrays`` on numpy arrays.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.layout import PHI0
from ..util.extras import require_extra
from .vjp import DIFFERENTIABLE, DIFFERENTIABLE_AM3, check_differentiable, forward_arrays, vjp_arrays

require_extra("train", "fracdamp_env.gradients.torch_plant (torch)")
import torch  # noqa: E402  (after the check, which names the extra if torch is missing)


def diff_columns(ncols: int, scheme: str = "trapezoid") -> list[int]:
    """The differentiable state columns of a solver with ``ncols`` columns and ``scheme`` (:data:`fracdamp_env.
    gradients.DIFFERENTIABLE` or ``DIFFERENTIABLE_AM3``, and the memory modes after PHI0): ``z`` of
    :func:`plant_step`."""
    return [*(DIFFERENTIABLE_AM3 if scheme == "am3" else DIFFERENTIABLE), *range(PHI0 + 1, ncols)]


def const_columns(ncols: int, scheme: str = "trapezoid") -> list[int]:
    """The other columns (the clock, x0, v0, the iteration's slope; for the trapezoid the am3 columns, for am3 its
    step count): ``consts``, not differentiated."""
    diff = set(diff_columns(ncols, scheme))
    return [c for c in range(ncols) if c not in diff]


def _rows(z: np.ndarray, consts: np.ndarray, ncols: int, scheme: str) -> np.ndarray:
    rows = np.empty((z.shape[0], ncols))
    rows[:, diff_columns(ncols, scheme)] = z
    rows[:, const_columns(ncols, scheme)] = consts
    return rows


class PlantStep(torch.autograd.Function):
    """One control interval: (z, force, params) -> (z, consts) after it, with the plant's exact vector-Jacobian
    product for z (consts are not differentiable)."""

    @staticmethod
    def forward(ctx: Any, z: torch.Tensor, force: torch.Tensor, params: torch.Tensor, consts: torch.Tensor,
                solver: Any) -> torch.Tensor:
        """z, force (N,), params (N, 5), consts float64 (:func:`plant_step`); ``solver`` a
        :class:`fracdamp_env.BatchSolver` of N rows whose law, nodes, dt and sub-steps are used (not changed)."""
        ncols = solver.state.shape[1]
        rows = _rows(z.detach().cpu().numpy(), consts.detach().cpu().numpy(), ncols, solver.scheme)
        after, status = forward_arrays(solver, rows, force.detach().cpu().numpy(), params.detach().cpu().numpy())
        if np.any(status != 0):
            raise ValueError(f"the plant failed in rows {np.flatnonzero(status).tolist()} (status "
                             f"{status[status != 0].tolist()}): the order law left its domain")
        ctx.solver = solver
        ctx.save_for_backward(z, force, params, consts)
        c1 = torch.from_numpy(after[:, const_columns(ncols, solver.scheme)].copy())
        ctx.mark_non_differentiable(c1)
        return torch.from_numpy(after[:, diff_columns(ncols, solver.scheme)].copy()), c1

    @staticmethod
    def backward(ctx: Any, grad_z: torch.Tensor, grad_consts: torch.Tensor) -> tuple:
        """The cotangents of (z, force, params) from that of the output z."""
        z, force, params, consts = ctx.saved_tensors
        solver = ctx.solver
        ncols = solver.state.shape[1]
        rows = _rows(z.detach().cpu().numpy(), consts.detach().cpu().numpy(), ncols, solver.scheme)
        cot = np.zeros_like(rows)
        cot[:, diff_columns(ncols, solver.scheme)] = grad_z.detach().cpu().numpy()
        out, _ = vjp_arrays(solver, rows, force.detach().cpu().numpy(), cot, params.detach().cpu().numpy())
        gz = torch.from_numpy(out.state[:, diff_columns(ncols, solver.scheme)].copy())
        return gz, torch.from_numpy(out.force.copy()), torch.from_numpy(out.params.copy()), None, None


def plant_step(solver: Any, z: torch.Tensor, force: torch.Tensor, params: torch.Tensor | None = None,
               consts: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """(z, consts) after one control interval of ``solver`` under ``force`` (N,) N; z is differentiable in z,
    force and params.

    Args:
        solver: a :class:`fracdamp_env.BatchSolver` (either scheme, a named law or a constant order).
        z: float64, the differentiable columns (:func:`diff_columns`) of the rows before it.
        force: (N,) float64 forces.
        params: (N, 5) float64 parameter columns (default: the solver's, as a constant).
        consts: float64, the other columns (:func:`const_columns`; default: the solver's current ones); a
            rollout passes the returned ones to the next call.
    """
    check_differentiable(solver)
    if params is None:
        params = torch.from_numpy(solver.params.copy())
    ncols = solver.state.shape[1]
    if consts is None:
        consts = torch.from_numpy(solver.state[:, const_columns(ncols, solver.scheme)].copy())
    for name, t in (("z", z), ("force", force), ("params", params), ("consts", consts)):
        if not isinstance(t, torch.Tensor) or t.dtype != torch.float64:
            raise TypeError(f"'{name}' must be a float64 torch.Tensor, got {type(t).__name__}"
                            f"{'' if not isinstance(t, torch.Tensor) else ' of dtype ' + str(t.dtype)}")
    n = solver.num
    want = {"z": (n, len(diff_columns(ncols, solver.scheme))), "force": (n,), "params": (n, 5),
            "consts": (n, len(const_columns(ncols, solver.scheme)))}
    for name, t in (("z", z), ("force", force), ("params", params), ("consts", consts)):
        if tuple(t.shape) != want[name]:
            raise ValueError(f"'{name}' must have shape {want[name]}, got {tuple(t.shape)}")
    return PlantStep.apply(z, force, params, consts, solver)


def split_state(solver: Any) -> tuple[torch.Tensor, torch.Tensor]:
    """(z, consts) of the solver's current rows, as float64 tensors (:func:`plant_step`'s inputs)."""
    rows = solver.get_state()
    return (torch.from_numpy(rows[:, diff_columns(rows.shape[1], solver.scheme)].copy()),
            torch.from_numpy(rows[:, const_columns(rows.shape[1], solver.scheme)].copy()))


def rollout_unsupported(cfg: Any) -> str | None:
    """Why :func:`env_rollout` cannot differentiate the task of the env config ``cfg``, or None: it applies each
    action at once (an ``action_delay`` would need the pending actions in the rollout) and computes F0 from the
    forcing's formula (a ``"seismic"`` record is drawn per episode by the env)."""
    if cfg.actuator.delay:
        return (f"has action_delay={cfg.actuator.delay}: env_rollout applies each action at once; a delayed "
                "actuator is not differentiated (use action_delay=0)")
    if cfg.forcing.kind == "seismic":
        return ("has forcing='seismic': env_rollout computes F0 from the forcing's formula, and a seismic record "
                "is drawn per episode by the env; it is not differentiated")
    return None


def env_rollout(venv: Any, policy: Any, steps: int, *, seed: int | None = None,
                options: dict | None = None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """A differentiable rollout of the native vector env ``venv`` under a torch ``policy``: the env's own step
    and reward, with gradients through the plant.

    ``venv.reset(seed=seed, options=options)`` draws the N starts (and parameters) as the env does; then for
    ``steps`` decisions the policy maps the observation (x, v, q) (N, 3) to actions (N, 1), clipped to
    [-1, 1] as the env clips them (``torch.clamp``: zero gradient where clipped), the force is the env's
    F_n = F0(t_n + dt/2) + max_force a_n (as :func:`fracdamp_env.envs.step_compiled.forces_into`), the plant steps
    (:func:`plant_step`) and the reward is the env's -c_n = -(w_x x^2 + w_v (v/omega_n)^2 + rho a^2) dt
    (:func:`fracdamp_env.envs.reward.stage_cost`). Returns (the return of each env, shape (N,), and the
    per-step tensors ``x``, ``v``, ``q``, ``a``, ``reward``, each (steps, N)).

    Differences from stepping the env: no observation noise, no termination (an episode that would leave
    the bounds goes on; its penalty is not differentiable), no autoreset; the env itself is not stepped.
    """
    from ..envs.config import external_force
    from ..model.layout import Q, V, X
    from ..util.validation import positive_int

    steps = positive_int("steps", steps)
    env = getattr(venv, "unwrapped", venv)
    solver, cfg = getattr(env, "solver", None), getattr(env, "config", None)
    if solver is None or cfg is None or not hasattr(solver, "num"):
        raise TypeError(f"'venv' must be a fracdamp_env vector env (gym.make_vec(..., "
                        f"vectorization_mode='vector_entry_point')), got {type(venv).__name__}")
    if cfg.sensors.observation != "default":
        raise ValueError(f"'venv' has observation={cfg.sensors.observation!r}: env_rollout observes (x, v, q), the "
                         "default observation")
    why = rollout_unsupported(cfg)
    if why:
        raise ValueError(f"'venv' {why}")
    venv.reset(seed=seed, options=options)
    cols = diff_columns(solver.state.shape[1], solver.scheme)
    ix, iv, iq = cols.index(X), cols.index(V), cols.index(Q)
    z, consts = split_state(solver)
    wx, wv, rho = cfg.reward.position_weight, cfg.reward.velocity_weight, cfg.reward.action_cost
    dt, om = cfg.stepping.dt, cfg.plant.omega_n
    record: dict[str, list[torch.Tensor]] = {k: [] for k in ("x", "v", "q", "a", "reward")}
    total = torch.zeros(solver.num, dtype=torch.float64)
    for n in range(steps):
        obs = torch.stack([z[:, ix], z[:, iv], z[:, iq]], dim=1)
        a = torch.clamp(policy(obs).reshape(solver.num).to(torch.float64), -1.0, 1.0)
        f0 = torch.from_numpy(np.asarray(external_force(cfg.forcing, np.full(solver.num, (n + 0.5) * dt)),
                                         dtype=np.float64))
        z, consts = plant_step(solver, z, f0 + cfg.actuator.max_force * a, None, consts)
        x1, v1 = z[:, ix], z[:, iv]
        reward = -(wx * x1 * x1 + wv * (v1 / om) ** 2 + rho * a * a) * dt
        total = total + reward
        for k, val in (("x", x1), ("v", v1), ("q", z[:, iq]), ("a", a), ("reward", reward)):
            record[k].append(val)
    return total, {k: torch.stack(v) for k, v in record.items()}
