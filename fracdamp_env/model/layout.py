"""The solver's state and parameter layout: what each column of a state row means (public API).

A :class:`fracdamp_env.BatchSolver` keeps one row per oscillator (``solver.state``, shape
(N, N_SCALARS + J)), and one parameter row (``solver.params``, shape (N, N_PARAMS)). Code that
reads the plant beyond (x, v, q) — the LQR controller (the memory), the optimal controller (the
whole state), evaluation — indexes them with the names below, never with numbers.

State columns (float64; t_n the current time, h the solver step, y = v - v0 the velocity
relative to the initial one, w = x - x0 - v0 t the regular part of the motion):

=========  ==================================================================================
``T``      t, time since the reset (s)
``X``      x, position (m)
``V``      v, velocity (m/s)
``XI``     x0, the initial position (m)
``VI``     v0, the initial velocity (m/s)
``YP``     y_{n-1}, y one solver step ago (m/s)
``R``      the regular part R = D^q w of the fractional derivative at t (m/s^q)
``Q``      q, the order in use at t
``QS``     the slope of the order iteration measured on the last step (speeds up the next)
``XP``     x_{n-1} (am3 only)
``RP``     R_{n-1} (am3 only)
``YPP``    y_{n-2} (am3 only)
``SP``     S_{n-1} = S(t_{n-1}, q_{n-1}), the singular part v0 t^(1-q)/Gamma(2-q) (am3 only)
``EP``     E_{n-1} = S(t_{n-1}, q_{n-1}) - S(t_{n-1}, q_n) (am3 only)
``FP``     F_{n-1}, the force of the last step (N, am3 only)
``FPP``    F_{n-2} (N, am3 only)
``NS``     n, the number of solver steps taken (am3 only)
``PHI0``   Phi_0 = int_0^{t-h} y ds, the lumped zero-frequency memory mode (m)
``PHI``    the first of the J exponential memory modes Phi_j = int_0^{t-h} e^{-omega_j (t-s)} y ds (m)
=========  ==================================================================================

The trapezoidal scheme reads and writes only the columns before ``XP``, ``PHI0`` and the
modes. Parameter columns: ``M`` mass (kg), ``K`` stiffness (N/m), ``C`` damping coefficient
(N s^q/m), ``L`` guide half-length (m), ``QC`` the constant order of a constant law.

Status codes of a step (``BatchSolver.step``): ``OK``, ``LEFT_GUIDE`` (a position law left its
guide), ``ORDER_RANGE`` (the law gave q outside (0, 1]), ``NON_FINITE`` (the state became
non-finite), ``NO_CONVERGENCE`` (the order iteration did not converge); a failed row keeps its
state from before the step.
"""

from __future__ import annotations

T, X, V, XI, VI, YP, R, Q, QS, XP, RP, YPP, SP, EP, FP, FPP, NS, PHI0, PHI = range(19)
N_SCALARS = PHI
"""Columns before the exponential memory modes."""
M, K, C, L, QC = range(5)
N_PARAMS = 5

NODE_DECAY, NODE_NEW, NODE_OLD, NODE_QUAD0, NODE_QUAD1, NODE_QUAD2, NODE_QPAR, NODE_OMEGA = range(8)
"""Rows of the memory nodes' bundle (:attr:`fracdamp_env.solver.memory.MemoryNodes.arrays`, an (8, J) array):
the mode decay e^{-omega_j h}, the trapezoid's weights of the new and the old value, the am3 scheme's three
weights, (du, u0, log h) in the first three entries of a row (``qpar``, the rest zeros), and the node frequencies
omega_j (1/s)."""

OK = 0
LEFT_GUIDE = 1
ORDER_RANGE = 2
NON_FINITE = 3
NO_CONVERGENCE = 4

STATUS_MESSAGES = {
    LEFT_GUIDE: "left_guide",
    ORDER_RANGE: "order_out_of_range",
    NON_FINITE: "non_finite_state",
    NO_CONVERGENCE: "order_iteration_diverged",
}
"""A short name of each failure status (the envs' ``info["termination"]``)."""
