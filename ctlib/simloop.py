# ctlib/simloop.py - the compiled simulation loop (Section 4.3: the role of TRESP)
"""The fixed-step Runge-Kutta loop behind :func:`ctlib.simulate`.

This file is a *template*: :mod:`ctlib.codegen` appends everything below the
marker line to each generated arm module, where the names ``mass_matrix``,
``bias``, ``gravity`` and ``N_JOINTS`` are that arm's compiled dynamics.
Keeping the loop in the same module as the dynamics lets numba compile the
whole simulation into one piece of machine code and cache it on disk.

Read it as the book's TRESP with its subroutines (Figures 4.3.3 and 4.4.2):

* ``rk4_step`` is the Runge-Kutta integrator with period ``dt`` (T_R);
* ``model_terms`` + ``control_law`` are subroutine CTL / DIG: the inner loop
  ``M_hat (qdd_d + Kv e' + Kp e + Ki eps) + N_hat`` (4.4.9, 4.4.36, 4.4.43),
  PD-plus-gravity (4.4.49) or independent joint PD/PID (Table 4.4.1);
* ``arm_rhs`` is subroutine ARM: it solves ``M(q) qdd = tau - N - tau_d``
  (4.3.5) by a Cholesky factorisation of M, never an explicit inverse;
* ``run`` is the driver: continuous control (the controller evaluated at
  every Runge-Kutta stage) or digital control (the controller evaluated every
  ``Ts = m dt`` from sampled measurements, the torque held by a zero-order
  hold in between, Figure 4.3.3).
"""
import math  # noqa: F401  (used by the generated code below)

import numpy as np  # noqa: F401
from numba import njit  # noqa: F401

# Placeholders so this file can be read and imported on its own; the
# generated module defines the real ones above the template.
mass_matrix = coriolis_matrix = bias = mass_bias = gravity = friction = None
potential_energy = fk = task_output = jacobian = jdot_qdot = None
N_JOINTS = 0

# --- template starts here ---
# ==========================================================================
# Simulation loop (copied from ctlib/simloop.py by ctlib.codegen)
# ==========================================================================
CT = 0            # computed torque: M_hat (qdd_d + v) + N_hat        (4.4.14, 4.4.36, 4.4.43)
PD_GRAVITY = 1    # PD(+I) plus gravity: v + G_hat                      (4.4.49)
INDEPENDENT = 2   # independent joint PD/PID: v                         (Table 4.4.1)
CARTESIAN = 3     # Cartesian computed torque: M_hat x + N_hat,
#                   x = J^-1 (yd''  - J' q' + v_y)                         (4.7.7), (4.7.10)

OK, NOT_FINITE, OUT_OF_BOUND, SINGULAR, SINGULAR_JACOBIAN = 0, 1, 2, 3, 4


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
def model_terms(kind, q, qd, p_model, M_hat, N_hat):
    """The inner loop's model: M_hat, N_hat (CT) or G_hat in N_hat (PD-gravity)."""
    if kind == CT or kind == CARTESIAN:
        mass_bias(q, qd, p_model, M_hat, N_hat)
    elif kind == PD_GRAVITY:
        gravity(q, p_model, N_hat)


@njit(cache=True, inline='always')
def control_law(kind, M_hat, N_hat, e, ed, eps, ref, j, kp, kv, ki, tau_max, x, tau, sat):
    """Outer PD/PID loop v = Kv e' + Kp e + Ki eps, the inner loop, saturation.

    ``ref[j, 2]`` is the desired acceleration; ``sat[i]`` tells whether
    joint i's torque was limited to ``tau_max[i]``.  For Cartesian computed
    torque ``x`` is the joint acceleration command of :func:`cartesian_command`.
    """
    n = e.shape[0]
    for i in range(n):
        if kind == CARTESIAN:
            acc = N_hat[i]
            for k in range(n):
                acc += M_hat[i, k] * x[k]
        elif kind == CT:
            acc = N_hat[i]
            for k in range(n):
                acc += M_hat[i, k] * (ref[j, 2, k] + kv[k] * ed[k] + kp[k] * e[k] + ki[k] * eps[k])
        else:
            acc = kv[i] * ed[i] + kp[i] * e[i] + ki[i] * eps[i]
            if kind == PD_GRAVITY:
                acc += N_hat[i]
        sat[i] = abs(acc) > tau_max[i]
        tau[i] = math.copysign(tau_max[i], acc) if sat[i] else acc


@njit(cache=True)
def cartesian_command(q, qd, p, ref, j, kp, kv, ki, eps, damping, e, ed, x):
    """Task-space outer loop of Cartesian computed torque (4.7.7)-(4.7.10).

    With y = h(q) the end-effector output, e_y = y_d - y and
    e_y' = y_d' - J q' (4.7.16), the joint acceleration command is
    ``x = J^-1 (y_d'' - J' q' + Kv e_y' + Kp e_y + Ki eps)``, computed as
    ``J^T (J J^T + damping^2 I)^-1 (...)``: exactly J^-1 when damping = 0,
    the damped least-squares inverse near singularities otherwise.  Writes
    e_y, e_y' into e, ed; returns False when J J^T + damping^2 I is singular.
    """
    n = q.shape[0]
    y = np.empty(n)
    J = np.empty((n, n))
    jdq = np.empty(n)
    A = np.empty((n, n))
    L = np.zeros((n, n))
    w = np.empty(n)
    b = np.empty(n)
    task_output(q, p, y)
    jacobian(q, p, J)
    jdot_qdot(q, qd, p, jdq)
    for r in range(n):
        ydot = 0.0
        for c in range(n):
            ydot += J[r, c] * qd[c]
        e[r] = ref[j, 0, r] - y[r]
        ed[r] = ref[j, 1, r] - ydot
        b[r] = ref[j, 2, r] - jdq[r] + kv[r] * ed[r] + kp[r] * e[r] + ki[r] * eps[r]
    for r in range(n):
        for c in range(n):
            acc = damping * damping if r == c else 0.0
            for k in range(n):
                acc += J[r, k] * J[c, k]
            A[r, c] = acc
    if not cholesky_solve(A, b, L, w):
        return False
    for c in range(n):
        acc = 0.0
        for r in range(n):
            acc += J[r, c] * w[r]
        x[c] = acc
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


@njit(cache=True)
def sampled_control(kind, q, qd, e, ed, eps, update_model, p_model, M_hat, N_hat, ref, j,
                    kp, kv, ki, tau_max, damping, x, tau, sat):
    """The digital controller's computation at one sample instant.

    A separate (not inlined) function: it runs once per sample, and keeping
    it out of ``run`` halves the code numba has to compile there.  Returns
    False when a Cartesian controller meets a singular Jacobian.
    """
    if update_model:                             # multirate inner loop
        model_terms(kind, q, qd, p_model, M_hat, N_hat)
    if kind == CARTESIAN:
        if not cartesian_command(q, qd, p_model, ref, j, kp, kv, ki, eps, damping, e, ed, x):
            return False
    control_law(kind, M_hat, N_hat, e, ed, eps, ref, j, kp, kv, ki, tau_max, x, tau, sat)
    return True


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


@njit(cache=True, nogil=True)
def run(x0, n_steps, dt, m, ref, hold_ref, tau_d, plant_params, plant_switch,
        kind, kp, kv, ki, p_model, tau_max, anti_windup, damping,
        vel_mode, nu, unit_gain, init_filters, quant, inner_every, bound,
        X, TAU):
    """Integrate the closed loop; fill X (q, qd, eps per row) and TAU.

    ``m == 0``: continuous control, controller at every RK4 stage, state
    (q, qd, eps).  ``m >= 1``: digital control every m steps (Ts = m dt)
    with a zero-order hold.  ``ref[j]`` holds (q_d, qd_d, qdd_d) at time
    j dt / 2 (half-step grid); ``hold_ref`` uses the value at the start of
    each step for all four stages (the book's SYSINP).  When the model is
    the plant itself (exact computed torque) the plant's M and N are the
    controller's, computed once per stage.  Returns (status, last row).
    """
    n = N_JOINTS
    M = np.empty((n, n))
    L = np.zeros((n, n))
    M_hat = np.zeros((n, n))
    N_hat = np.zeros(n)
    Nw = np.empty(n)
    q = np.empty(n)          # the state at a Runge-Kutta stage, in three parts
    qd = np.empty(n)
    eps = np.empty(n)
    e = np.empty(n)
    ed = np.empty(n)
    tau = np.zeros(n)
    sat = np.zeros(n, dtype=np.bool_)
    y = np.empty(3 * n)
    k = np.zeros((4, 3 * n))
    qdd = np.empty(n)
    x = np.zeros(n)          # Cartesian: joint acceleration command
    v = np.zeros(n)          # digital: velocity estimate
    ev = np.zeros(n)         # digital: velocity-error estimate
    q_prev = np.zeros(n)
    e_prev = np.zeros(n)
    y[:] = x0
    continuous = m == 0
    Ts = m * dt
    gain = (1.0 - nu) if unit_gain else 1.0
    sample = 0
    for i in range(n_steps + 1):
        row = _row(plant_switch, i)
        same_model = continuous and (kind == CT or kind == CARTESIAN)
        for a in range(p_model.shape[0]):
            same_model = same_model and p_model[a] == plant_params[row, a]
        # ------------- digital controller: sample, compute, hold ------------
        if not continuous and i % m == 0:
            for a in range(n):
                q[a] = y[a]
                if quant > 0.0:                      # encoder resolution
                    q[a] = quant * math.floor(y[a] / quant + 0.5)
                qd[a] = y[n + a]
                eps[a] = y[2 * n + a]
                e[a] = ref[2 * i, 0, a] - q[a]
                ed[a] = ref[2 * i, 1, a] - qd[a]     # measured velocities
            if vel_mode > 0:                         # filtered derivatives (4.5.7)
                for a in range(n):
                    v[a] = nu * v[a] + gain * (q[a] - q_prev[a]) / Ts
                    ev[a] = nu * ev[a] + gain * (e[a] - e_prev[a]) / Ts
                    if sample == 0 and init_filters:
                        v[a] = 0.0
                        ev[a] = 0.0
                    q_prev[a] = q[a]
                    e_prev[a] = e[a]
                    qd[a] = v[a]
                    ed[a] = ev[a] if vel_mode == 1 else ref[2 * i, 1, a] - v[a]
            update_model = sample % inner_every == 0
            if not sampled_control(kind, q, qd, e, ed, eps, update_model, p_model, M_hat, N_hat,
                                   ref, 2 * i, kp, kv, ki, tau_max, damping, x, tau, sat):
                return SINGULAR_JACOBIAN, i
            for a in range(n):                       # discrete integrator
                if not (anti_windup and sat[a]):
                    y[2 * n + a] += Ts * e[a]
            sample += 1
        # ------------- one Runge-Kutta step of length dt --------------------
        # (at i == n_steps only the first stage runs, to record the torque)
        for s in range(4):
            h = 0.0 if s == 0 else (0.5 * dt if s < 3 else dt)
            j = 2 * i + (0 if s == 0 else (1 if s < 3 else 2))
            for a in range(n):
                q[a] = y[a] + h * k[s - 1, a]
                qd[a] = y[n + a] + h * k[s - 1, n + a]
                eps[a] = y[2 * n + a] + h * k[s - 1, 2 * n + a]
                k[s, 2 * n + a] = 0.0
            if continuous:                           # controller at every stage
                jr = 2 * i if hold_ref else j
                for a in range(n):
                    e[a] = ref[jr, 0, a] - q[a]
                    ed[a] = ref[jr, 1, a] - qd[a]
                model_terms(kind, q, qd, p_model, M_hat, N_hat)
                if kind == CARTESIAN:
                    if not cartesian_command(q, qd, p_model, ref, jr, kp, kv, ki, eps, damping,
                                             e, ed, x):
                        return SINGULAR_JACOBIAN, i
                control_law(kind, M_hat, N_hat, e, ed, eps, ref, jr, kp, kv, ki, tau_max, x,
                            tau, sat)
                for a in range(n):
                    if not (anti_windup and sat[a]):
                        k[s, 2 * n + a] = e[a]
            if s == 0:
                for a in range(n):
                    TAU[i, a] = tau[a]
                for a in range(3 * n):
                    X[i, a] = y[a]
                if i == n_steps:
                    return OK, n_steps
            if same_model:                           # plant = model: reuse M, N
                for a in range(n):
                    Nw[a] = tau[a] - N_hat[a] - tau_d[j, a]
                    for b in range(n):
                        M[a, b] = M_hat[a, b]
                ok = cholesky_solve(M, Nw, L, qdd)
            else:
                ok = arm_rhs(q, qd, tau, tau_d, j, plant_params, row, M, Nw, L, qdd)
            if not ok:
                return SINGULAR, i
            for a in range(n):
                k[s, a] = qd[a]
                k[s, n + a] = qdd[a]
        bad = False
        for a in range(3 * n):
            y[a] += dt / 6.0 * (k[0, a] + 2.0 * k[1, a] + 2.0 * k[2, a] + k[3, a])
            if not math.isfinite(y[a]):
                return NOT_FINITE, i
            if abs(y[a]) > bound:
                bad = True
        if bad:
            for a in range(3 * n):
                X[i + 1, a] = y[a]
            return OUT_OF_BOUND, i + 1
    return OK, n_steps
