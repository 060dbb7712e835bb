# benchmarks/rk4.py - the textbook Runge-Kutta loop the Python contenders share
"""Fixed-step RK4 closed loops, written the way a student writes them.

The numpy, Robotics Toolbox, Modern Robotics and Pinocchio contenders differ
only in the two functions they plug in here -- the controller's torque and
the arm's forward dynamics -- so the differences in their times are the
costs of those calls, not of different loops.  The loops do what
``ctlib.simulate`` does (``ctlib/simloop.py``): classical RK4 with step
``dt``, the controller at every stage with the reference at that stage's
time (continuous), or once per sample with the torque held (digital, ZOH).
"""
from __future__ import annotations

import numpy as np

from . import problem as P
from .problem import Trajectory


def continuous(control, accel, t_final=P.T_FINAL, kp=P.KP, kv=P.KV, n=2):
    """RK4 with the controller at every stage.

    ``control(t, q, qd, kp, kv) -> tau`` (it calls ``P.desired(t)`` itself);
    ``accel(q, qd, tau) -> qdd`` is the arm.
    """
    dt = P.DT
    steps = int(round(t_final / dt))
    t = np.arange(steps + 1) * dt
    X, TAU = np.zeros((steps + 1, 2 * n)), np.zeros((steps + 1, n))
    x = np.zeros(2 * n)

    def f(ti, x):
        q, qd = x[:n], x[n:]
        tau = control(ti, q, qd, kp, kv)
        return np.concatenate([qd, accel(q, qd, tau)]), tau

    for i in range(steps):
        X[i] = x
        k1, TAU[i] = f(t[i], x)
        k2, _ = f(t[i] + dt / 2, x + dt / 2 * k1)
        k3, _ = f(t[i] + dt / 2, x + dt / 2 * k2)
        k4, _ = f(t[i] + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    X[steps] = x
    TAU[steps] = control(t[steps], x[:n], x[n:], kp, kv)
    return Trajectory(t, X[:, :n], TAU)


def digital(control, accel, Ts, kp, kv, t_final=P.T_FINAL, bound=P.BOUND, n=2):
    """Sample every ``Ts`` (a multiple of dt), hold the torque, RK4 on the arm in between.

    Stops when a state component leaves ``[-bound, bound]`` or is NaN (the run
    diverged), keeping that row -- the rule of ``ctlib.simulate(bound=...)``.
    """
    dt = P.DT
    steps, m = int(round(t_final / dt)), int(round(Ts / dt))
    t = np.arange(steps + 1) * dt
    X, TAU = np.zeros((steps + 1, 2 * n)), np.zeros((steps + 1, n))
    x = np.zeros(2 * n)

    def f(x, tau):
        q, qd = x[:n], x[n:]
        return np.concatenate([qd, accel(q, qd, tau)])

    for i in range(steps):
        if i % m == 0:
            tau = control(t[i], x[:n], x[n:], kp, kv)
        X[i], TAU[i] = x, tau
        k1 = f(x, tau)
        k2 = f(x + dt / 2 * k1, tau)
        k3 = f(x + dt / 2 * k2, tau)
        k4 = f(x + dt * k3, tau)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.abs(x) <= bound):
            X[i + 1], TAU[i + 1] = x, tau
            return Trajectory(t[:i + 2], X[:i + 2, :n], TAU[:i + 2])
    X[steps] = x
    TAU[steps] = control(t[steps], x[:n], x[n:], kp, kv) if steps % m == 0 else tau
    return Trajectory(t, X[:, :n], TAU)
