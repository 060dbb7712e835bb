# ctlib/laws.py - every control law of the chapter, written once as a plain function
"""The control laws of Sections 4.4-4.7, as a student would write them.

Each law is a plain function ``tau = law(t, q, qd, q_d, qd_d, qdd_d, p)``
(with ``z, dz`` after ``p`` when it has a state) of the measured state, the
reference and the parameter vector ``p``; the factories of
:mod:`ctlib.controllers` and :mod:`ctlib.cartesian` fill ``p`` with the gains
and the model's parameter values ``theta`` and say what ``p`` holds.

Inside a law, ``M``, ``C``, ``G``, ``N``, ``fk``, ``J``, ``Jdot_qd`` and
``inverse_dynamics`` (= M qdd + N) are the arm's compiled dynamics, called
with the model's parameters ``theta`` as their last argument, exactly as
``arm.jit.M(q, theta)`` in a law of your own.  They are blank here:
:func:`ctlib.jit.library_law` compiles each law for each arm structure with
those names bound to that arm's functions, and keeps the machine code on
disk, so the same text below is what runs.
"""
import numpy as np

# The arm's compiled dynamics, bound for each arm by ctlib.jit.library_law.
M = C = G = F = N = fk = J = Jdot_qd = inverse_dynamics = None


# --------------------------------------------------------------------------
# Table 4.4.1: joint-space laws.  p = [kp (n), kv (n), ki (n), theta].
# They loop over the joints: for vectors of two or three entries numba
# runs a loop much faster than numpy-style vector expressions (each of
# those allocates a temporary), and these laws run 40,000 times a second.
# --------------------------------------------------------------------------
def pd_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p):
    """PD computed torque (4.4.14): tau = M(q)(qdd_d + Kv e' + Kp e) + N(q, qd)."""
    n = q.shape[0]
    a = np.empty(n)                          # the outer loop's acceleration command
    for i in range(n):                       # kp = p[:n], kv = p[n:2n]
        a[i] = qdd_d[i] + p[n + i] * (qd_d[i] - qd[i]) + p[i] * (q_d[i] - q[i])
    return inverse_dynamics(q, qd, a, p[3 * n:])


def pid_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p, eps, deps):
    """PID computed torque (4.4.36): tau = M(qdd_d + Kv e' + Kp e + Ki eps) + N, eps' = e."""
    n = q.shape[0]
    a = np.empty(n)
    for i in range(n):                       # kp, kv, ki = p[:n], p[n:2n], p[2n:3n]
        deps[i] = q_d[i] - q[i]
        a[i] = (qdd_d[i] + p[n + i] * (qd_d[i] - qd[i]) + p[i] * (q_d[i] - q[i])
                + p[2 * n + i] * eps[i])
    return inverse_dynamics(q, qd, a, p[3 * n:])


def pd_plus_gravity(t, q, qd, q_d, qd_d, qdd_d, p, eps, deps):
    """PD(+I) plus gravity (4.4.49): tau = Kv e' + Kp e + Ki eps + G(q), eps' = e."""
    n = q.shape[0]
    tau = G(q, p[3 * n:])
    for i in range(n):
        deps[i] = q_d[i] - q[i]
        tau[i] += p[n + i] * (qd_d[i] - qd[i]) + p[i] * (q_d[i] - q[i]) + p[2 * n + i] * eps[i]
    return tau


def independent_joint_pid(t, q, qd, q_d, qd_d, qdd_d, p, eps, deps):
    """Independent joint PD/PID (Table 4.4.1): tau = Kv e' + Kp e + Ki eps, eps' = e."""
    n = q.shape[0]
    tau = np.empty(n)
    for i in range(n):
        deps[i] = q_d[i] - q[i]
        tau[i] = p[n + i] * (qd_d[i] - qd[i]) + p[i] * (q_d[i] - q[i]) + p[2 * n + i] * eps[i]
    return tau


def no_torque(t, q, qd, q_d, qd_d, qdd_d, p):
    """tau = 0: the arm moves freely."""
    return np.zeros(q.shape[0])


# --------------------------------------------------------------------------
# Section 4.5: the digital controller, run once per sample (Figs. 4.5.4, 4.5.7)
# --------------------------------------------------------------------------
def digital_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p, z, dz):
    """Digital PD(+I) computed torque (4.5.3) with the velocity filter (4.5.7).

    p = [kp, kv, ki, Ts, nu, g, velocity, quantum, initialise, every, theta]:
    ``velocity`` 0 uses the measured qd, 1 filters q and e, 2 filters q only;
    ``quantum`` > 0 rounds q to the encoder's step; M and N are computed
    every ``every`` samples (multirate).  The memory is
    z = [eps, v, ev, q_prev, e_prev, k, M_hat (n*n), N_hat (n)].
    """
    n = q.shape[0]
    kp, kv, ki = p[:n], p[n:2 * n], p[2 * n:3 * n]
    Ts, nu, g, velocity, quantum, initialise, every = p[3 * n:3 * n + 7]
    theta = p[3 * n + 7:]
    eps, v, ev, q_prev, e_prev = z[:n], z[n:2 * n], z[2 * n:3 * n], z[3 * n:4 * n], z[4 * n:5 * n]
    k = z[5 * n]                                   # samples so far
    M_hat = z[5 * n + 1:5 * n + 1 + n * n].reshape((n, n))
    N_hat = z[5 * n + 1 + n * n:]
    if quantum > 0.0:                              # the encoder: the nearest count
        q = quantum * np.floor(q / quantum + 0.5)
    e, ed = q_d - q, qd_d - qd                     # ed from measured velocities ...
    if velocity > 0.0:                             # ... or from filtered differences
        v[:] = nu * v + g * (q - q_prev) / Ts
        ev[:] = nu * ev + g * (e - e_prev) / Ts
        if k == 0.0 and initialise > 0.0:
            v[:] = 0.0
            ev[:] = 0.0
        q_prev[:] = q
        e_prev[:] = e
        qd = v.copy()
        ed = ev.copy() if velocity == 1.0 else qd_d - v
    if k % every == 0.0:                           # the inner loop, every `every` samples
        M_hat[:, :] = M(q, theta)
        N_hat[:] = N(q, qd, theta)
    z[5 * n] = k + 1.0
    tau = N_hat + M_hat @ (qdd_d + kv * ed + kp * e + ki * eps)
    eps += Ts * e                                  # the discrete integrator
    return tau


# --------------------------------------------------------------------------
# Section 4.7: Cartesian laws on the task error e = y_d - h(q).  The
# reference is the task-space path (y_d, y_d', y_d''); ``orientation`` says
# how the third output of an (x, y, phi) task is compared: 0 not at all,
# 1 e_o = sin(phi_d - phi) (4.7.19), 2 the angle wrapped to (-pi, pi].
# --------------------------------------------------------------------------
def task_error(y_d, y, orientation):
    """e = y_d - y, with the orientation entry as ``orientation`` says."""
    e = y_d - y
    if orientation == 1.0:
        e[2] = np.sin(e[2])
    elif orientation == 2.0:
        e[2] = (e[2] + np.pi) % (2 * np.pi) - np.pi
    return e


def cartesian_computed_torque(t, q, qd, y_d, yd_d, ydd_d, p, eps, deps):
    """(4.7.10): tau = M J^-1 (y_d'' - J' q' + Kv e' + Kp e + Ki eps) + N, e = y_d - h(q).

    p = [kp, kv, ki, damping, orientation, theta]; with damping > 0 the
    damped least-squares inverse J^T (J J^T + damping^2 I)^-1 replaces J^-1.
    """
    m = y_d.shape[0]
    kp, kv, ki = p[:m], p[m:2 * m], p[2 * m:3 * m]
    damping, orientation, theta = p[3 * m], p[3 * m + 1], p[3 * m + 2:]
    Jq = J(q, theta)
    e = task_error(y_d, fk(q, theta), orientation)     # (4.7.2)
    ed = yd_d - Jq @ qd                                 # (4.7.16)
    deps[:] = e
    a = ydd_d - Jdot_qd(q, qd, theta) + kv * ed + kp * e + ki * eps
    if damping == 0.0:
        x = np.linalg.solve(Jq, a)                      # J^-1 a
    else:
        x = Jq.T @ np.linalg.solve(Jq @ Jq.T + damping**2 * np.eye(m), a)
    return inverse_dynamics(q, qd, x, theta)            # M x + N


def approximate_cartesian_computed_torque(t, q, qd, y_d, yd_d, ydd_d, p, eps, deps):
    """(4.7.11) with C_hat = M_hat(q) J(q_frozen)^-1: J is inverted once, off line.

    p = [kp, kv, J(q_frozen)^-1 (n*m, row by row), orientation, theta].
    """
    m, n = y_d.shape[0], q.shape[0]
    kp, kv = p[:m], p[m:2 * m]
    J_inv = p[2 * m:2 * m + n * m].reshape((n, m))
    orientation, theta = p[2 * m + n * m], p[2 * m + n * m + 1:]
    e = task_error(y_d, fk(q, theta), orientation)
    ed = yd_d - J(q, theta) @ qd
    deps[:] = e
    a = ydd_d - Jdot_qd(q, qd, theta) + kv * ed + kp * e
    return inverse_dynamics(q, qd, J_inv @ a, theta)


def cartesian_pd_gravity(t, q, qd, y_d, yd_d, ydd_d, p, eps, deps):
    """(4.7.13): tau = J^T (Kv e' + Kp e) + G(q), or Kv e' + Kp e + G with C_hat = I.

    p = [kp, kv, transpose (1) or identity (0), orientation, theta].
    """
    m = y_d.shape[0]
    kp, kv = p[:m], p[m:2 * m]
    transpose, orientation, theta = p[2 * m], p[2 * m + 1], p[2 * m + 2:]
    Jq = J(q, theta)
    e = task_error(y_d, fk(q, theta), orientation)
    deps[:] = e
    force = kv * (yd_d - Jq @ qd) + kp * e            # a Cartesian force
    if transpose == 1.0:
        return Jq.T @ force + G(q, theta)
    return force + G(q, theta)
