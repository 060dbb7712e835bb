# ctlib/simloop.py - the compiled simulation loop (Section 4.3: the role of TRESP)
"""The fixed-step Runge-Kutta loop behind :func:`ctlib.simulate`.

This file is a *template*: :mod:`ctlib.codegen` appends everything below the
marker line to each generated arm module, where the names ``mass_matrix``,
``bias``, ``gravity`` and ``N_JOINTS`` are that arm's compiled dynamics.

Read it as the book's TRESP with its subroutines (Figures 4.3.3 and 4.4.2):

* the control law -- subroutine CTL / DIG -- is *not* here: it is a plain
  Python function ``law(t, q, qd, q_d, qd_d, qdd_d, p, z, dz)`` (see
  :mod:`ctlib.controllers`), compiled on its own and passed to ``run`` as a
  function value, so a new law never recompiles the loop;
* ``arm_rhs`` is subroutine ARM: it solves ``M(q) qdd = tau - N - tau_d``
  (4.3.5) by a Cholesky factorisation of M, never an explicit inverse;
* ``run`` is the driver with its Runge-Kutta step of length ``dt`` (T_R):
  continuous control (the law evaluated at every Runge-Kutta stage) or
  digital control (the law evaluated every ``Ts = m dt`` from sampled
  measurements, the torque held by a zero-order hold in between, Figure
  4.3.3);
* the ``jit_*`` functions are the arm's dynamics as functions that return
  arrays, the building blocks of compiled laws (``arm.jit``).
"""
import math  # noqa: F401  (used by the generated code below)

import numpy as np  # noqa: F401
from numba import njit  # noqa: F401

# Placeholders so this file can be read and imported on its own; the
# generated module defines the real ones above the template.
mass_matrix = coriolis_matrix = bias = mass_bias = gravity = friction = None
potential_energy = fk = task_output = jacobian = jdot_qdot = inverse_dynamics_into = None
N_JOINTS = 0
FK_OUT = (0,)
TASK_DIM = 0

# --- template starts here ---
# ==========================================================================
# Simulation loop (copied from ctlib/simloop.py by ctlib.codegen)
# ==========================================================================
OK, NOT_FINITE, OUT_OF_BOUND, SINGULAR, LAW_SHAPE, LAW_NOT_FINITE = 0, 1, 2, 3, 4, 5


@njit(cache=True, inline='always')
def cholesky_solve(A, b, L, x):
    """Solve A x = b for a symmetric positive definite A; False if A is not."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    for i in range(n):                      # L y = b
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):          # L^T x = y
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return True


@njit(cache=True, inline='always')
def arm_rhs(q, qd, tau, tau_d, j, p_plant, row, M, N, L, qdd):
    """Subroutine ARM: solve M(q) qdd = tau - N(q, qd) - tau_d (4.3.5).

    Plant parameters are ``p_plant[row]``, the disturbance ``tau_d[j]``.
    """
    mass_bias(q, qd, p_plant[row], M, N)
    for i in range(q.shape[0]):
        N[i] = tau[i] - N[i] - tau_d[j, i]
    return cholesky_solve(M, N, L, qdd)


# ---- batch versions: loop over a leading batch axis (parameter sweeps) ----
@njit(cache=True)
def mass_matrix_batch(Q, P, OUT):
    for b in range(Q.shape[0]):
        mass_matrix(Q[b], P[b], OUT[b])


@njit(cache=True)
def coriolis_matrix_batch(Q, QD, P, OUT):
    for b in range(Q.shape[0]):
        coriolis_matrix(Q[b], QD[b], P[b], OUT[b])


@njit(cache=True)
def gravity_batch(Q, P, OUT):
    for b in range(Q.shape[0]):
        gravity(Q[b], P[b], OUT[b])


@njit(cache=True)
def friction_batch(QD, P, OUT):
    for b in range(QD.shape[0]):
        friction(QD[b], P[b], OUT[b])


@njit(cache=True)
def bias_batch(Q, QD, P, OUT):
    for b in range(Q.shape[0]):
        bias(Q[b], QD[b], P[b], OUT[b])


@njit(cache=True)
def potential_energy_batch(Q, P, OUT):
    for b in range(Q.shape[0]):
        potential_energy(Q[b], P[b], OUT[b])


@njit(cache=True)
def fk_batch(Q, P, OUT):
    for b in range(Q.shape[0]):
        fk(Q[b], P[b], OUT[b])


@njit(cache=True)
def jacobian_batch(Q, P, OUT):
    for b in range(Q.shape[0]):
        jacobian(Q[b], P[b], OUT[b])


@njit(cache=True)
def jdot_qdot_batch(Q, QD, P, OUT):
    for b in range(Q.shape[0]):
        jdot_qdot(Q[b], QD[b], P[b], OUT[b])


@njit(cache=True)
def forward_dynamics_batch(Q, QD, TAU, TAUD, P, OUT):
    """qdd from M(q) qdd = tau - N - tau_d for each batch row; NaN if M is singular."""
    n = Q.shape[1]
    M = np.empty((n, n))
    L = np.zeros((n, n))
    N = np.empty(n)
    for b in range(Q.shape[0]):
        if not arm_rhs(Q[b], QD[b], TAU[b], TAUD, b, P, b, M, N, L, OUT[b]):
            OUT[b, :] = np.nan


@njit(cache=True)
def inverse_dynamics_batch(Q, QD, QDD, P, OUT):
    """tau = M(q) qdd + N(q, qd) for each batch row (4.4.2 with tau_d = 0)."""
    n = Q.shape[1]
    M = np.empty((n, n))
    for b in range(Q.shape[0]):
        mass_matrix(Q[b], P[b], M)
        bias(Q[b], QD[b], P[b], OUT[b])
        for i in range(n):
            for j in range(n):
                OUT[b, i] += M[i, j] * QDD[b, j]


@njit(cache=True, inline='always')
def _row(switch_steps, step):
    r = 0
    for j in range(switch_steps.shape[0]):
        if step >= switch_steps[j]:
            r = j
    return r


def run(law, y0, z0, n_steps, dt, m, ref, hold_ref, tau_d, plant_params, plant_switch,
        p, tau_max, anti_windup, bound, X, Z, TAU, where):
    """Integrate the closed loop under ``law``; fill X (q, qd), Z (law state), TAU.

    ``law(t, q, qd, q_d, qd_d, qdd_d, p, z, dz)`` returns the torque.

    * ``m == 0``: continuous control.  The law runs at every Runge-Kutta
      stage; ``z`` is its state (e.g. the integral of the error) at that
      stage and the law writes dz/dt into ``dz``; RK4 integrates it with q, qd.
    * ``m >= 1``: digital control every ``m`` steps (Ts = m dt).  The law
      runs once per sample on the sampled q, qd and may update its memory
      ``z`` in place (integrator, filters); the torque is held in between
      (zero-order hold, Figure 4.3.3).

    ``ref[j]`` holds (q_d, qd_d, qdd_d) at time j dt / 2 (half-step grid);
    ``hold_ref`` uses the value at the start of each step for all four
    stages (the book's SYSINP).  The torque is limited to ``tau_max``; with
    ``anti_windup`` the first n entries of ``z`` (the integrators) stop for
    a joint whose torque is limited (conditional integration).
    The run stops when a state leaves ``|y[a]| <= bound[a]``.
    ``where`` holds the step being computed and the time of the last law
    call (read when the law raises).
    Returns (status, last step).

    This function is compiled with numba for every arm (and run as plain
    Python when a law cannot be compiled): the same code either way.
    """
    n = N_JOINTS
    nz = z0.shape[0]
    M = np.empty((n, n))
    L = np.zeros((n, n))
    Nw = np.empty(n)
    y = np.empty(2 * n)      # the state q, qd at the start of a step
    q = np.empty(n)          # ... and at a Runge-Kutta stage
    qd = np.empty(n)
    z = np.empty(nz)         # the law's state: at a stage (continuous) or its memory (digital)
    zs = np.empty(nz)
    dz = np.zeros(nz)
    kz = np.zeros((4, nz))
    k = np.zeros((4, 2 * n))
    tau = np.zeros(n)
    sat = np.zeros(n, dtype=np.bool_)
    qdd = np.empty(n)
    for a in range(2 * n):
        y[a] = y0[a]
    for a in range(nz):
        z[a] = z0[a]
    continuous = m == 0
    for i in range(n_steps + 1):
        where[0] = i
        row = _row(plant_switch, i)
        # ------------- digital controller: sample, compute, hold ------------
        if not continuous and i % m == 0:
            for a in range(n):
                q[a] = y[a]
                qd[a] = y[n + a]
            for a in range(nz):
                zs[a] = z[a]
            where[1] = i * dt
            out = law(i * dt, q, qd, ref[2 * i, 0], ref[2 * i, 1], ref[2 * i, 2], p, z, dz)
            if out.shape[0] != n:
                return LAW_SHAPE, i
            for a in range(n):
                if not math.isfinite(out[a]):
                    return LAW_NOT_FINITE, i
                sat[a] = abs(out[a]) > tau_max[a]
                tau[a] = math.copysign(tau_max[a], out[a]) if sat[a] else out[a]
                if anti_windup and sat[a] and a < nz:
                    z[a] = zs[a]                     # conditional integration
        for a in range(nz):
            Z[i, a] = z[a]
        # ------------- one Runge-Kutta step of length dt --------------------
        # (at i == n_steps only the first stage runs, to record the torque)
        for s in range(4):
            h = 0.0 if s == 0 else (0.5 * dt if s < 3 else dt)
            j = 2 * i + (0 if s == 0 else (1 if s < 3 else 2))
            for a in range(n):
                q[a] = y[a] + h * k[s - 1, a]
                qd[a] = y[n + a] + h * k[s - 1, n + a]
            if continuous:                           # the law at every stage
                jr = 2 * i if hold_ref else j
                for a in range(nz):
                    zs[a] = z[a] + h * kz[s - 1, a]
                    dz[a] = 0.0
                where[1] = i * dt + h
                out = law(i * dt + h, q, qd, ref[jr, 0], ref[jr, 1], ref[jr, 2], p, zs, dz)
                if out.shape[0] != n:
                    return LAW_SHAPE, i
                for a in range(n):
                    if not math.isfinite(out[a]):
                        return LAW_NOT_FINITE, i
                    sat[a] = abs(out[a]) > tau_max[a]
                    tau[a] = math.copysign(tau_max[a], out[a]) if sat[a] else out[a]
                    if anti_windup and sat[a] and a < nz:
                        dz[a] = 0.0                  # conditional integration
                for a in range(nz):
                    kz[s, a] = dz[a]
            if s == 0:
                for a in range(n):
                    TAU[i, a] = tau[a]
                for a in range(2 * n):
                    X[i, a] = y[a]
                if i == n_steps:
                    return OK, n_steps
            if not arm_rhs(q, qd, tau, tau_d, j, plant_params, row, M, Nw, L, qdd):
                return SINGULAR, i
            for a in range(n):
                k[s, a] = qd[a]
                k[s, n + a] = qdd[a]
        bad = False
        for a in range(2 * n):
            y[a] += dt / 6.0 * (k[0, a] + 2.0 * k[1, a] + 2.0 * k[2, a] + k[3, a])
            if not math.isfinite(y[a]):
                return NOT_FINITE, i
            if abs(y[a]) > bound[a]:
                bad = True
        if continuous:
            for a in range(nz):
                z[a] += dt / 6.0 * (kz[0, a] + 2.0 * kz[1, a] + 2.0 * kz[2, a] + kz[3, a])
        if bad:
            for a in range(2 * n):
                X[i + 1, a] = y[a]
            for a in range(nz):
                Z[i + 1, a] = z[a]
            return OUT_OF_BOUND, i + 1
    return OK, n_steps


# ---- the arm's dynamics as functions returning arrays (for laws: arm.jit) ----
@njit(cache=True)
def jit_M(q, p):
    out = np.empty((N_JOINTS, N_JOINTS))
    mass_matrix(q, p, out)
    return out


@njit(cache=True)
def jit_C(q, qd, p):
    out = np.empty((N_JOINTS, N_JOINTS))
    coriolis_matrix(q, qd, p, out)
    return out


@njit(cache=True)
def jit_G(q, p):
    out = np.empty(N_JOINTS)
    gravity(q, p, out)
    return out


@njit(cache=True)
def jit_F(qd, p):
    out = np.empty(N_JOINTS)
    friction(qd, p, out)
    return out


@njit(cache=True)
def jit_N(q, qd, p):
    out = np.empty(N_JOINTS)
    bias(q, qd, p, out)
    return out


@njit(cache=True)
def jit_fk(q, p):
    out = np.empty(FK_OUT)
    fk(q, p, out)
    return out


@njit(cache=True)
def jit_J(q, p):
    out = np.empty((TASK_DIM, N_JOINTS))
    jacobian(q, p, out)
    return out


@njit(cache=True)
def jit_Jdot_qd(q, qd, p):
    out = np.empty(TASK_DIM)
    jdot_qdot(q, qd, p, out)
    return out


@njit(cache=True)
def jit_inverse_dynamics(q, qd, qdd, p):
    """tau = M(q) qdd + N(q, qd) in one pass (no matrix product call)."""
    out = np.empty(N_JOINTS)
    inverse_dynamics_into(q, qd, qdd, p, out)
    return out
