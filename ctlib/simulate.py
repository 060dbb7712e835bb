# ctlib/simulate.py - closed-loop simulation (Section 4.3), the result object
"""Simulate an arm under a controller, continuously or digitally (Section 4.3).

:func:`simulate` plays the role of the book's program TRESP:

* **continuous control** -- fixed-step Runge-Kutta (RK4) with step ``dt``
  (the book's T_R), the controller evaluated at every stage; or an adaptive
  scipy integrator (``method="adaptive"``);
* **digital control** (``Ts`` given) -- the controller runs every ``Ts`` from
  sampled measurements, a zero-order hold keeps the torque constant, and RK4
  with step ``dt`` integrates the arm in between (Figure 4.3.3).  ``dt`` must
  divide ``Ts``; results are on the ``dt`` grid, so the behaviour *between*
  samples shows.

Built-in controllers (:mod:`ctlib.controllers`) run in compiled code; a plain
Python function ``tau = f(t, q, qd, ref)`` runs on a slower path.  A run
that diverges stops and says when and why in ``result.status``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .controllers import Controller, gains_array

__all__ = ["simulate", "simulate_many", "SimulationResult", "Reference"]


@dataclass(frozen=True)
class Reference:
    """Desired trajectory at one instant: ``q``, ``qd``, ``qdd`` (each (n,))."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    def __iter__(self):
        return iter((self.q, self.qd, self.qdd))


@dataclass
class SimulationResult:
    """What :func:`simulate` returns; arrays have time along axis 0.

    Attributes
    ----------
    t : (K,) times in s
    q, qd : (K, n) joint positions (rad or m) and velocities
    tau : (K, n) torque actually applied (after saturation), N m
    e, ed : (K, n) tracking error q_d - q and its derivative
    q_desired, qd_desired, qdd_desired : (K, n) the reference (in task space,
        y_d, y_d', y_d'', for a Cartesian controller)
    y, yd : (K, m) or None
        End-effector output h(q) and its velocity J q' (Cartesian controllers)
    eps : (K, n) integral of the error (PID), zeros otherwise
    status : str
        ``"ok"`` or why the run stopped (e.g. "diverged at t = 1.23 s: ...").
    sample_times : (S,) instants of the digital controller (empty if continuous)
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    q_desired: np.ndarray
    qd_desired: np.ndarray
    qdd_desired: np.ndarray
    eps: np.ndarray
    status: str = "ok"
    sample_times: np.ndarray = field(default_factory=lambda: np.empty(0))
    dt: float = 0.0
    Ts: float | None = None
    y: np.ndarray | None = None
    yd: np.ndarray | None = None

    @property
    def e(self):
        """Tracking error: q_d - q, or y_d - y for a Cartesian controller."""
        return self.q_desired - (self.q if self.y is None else self.y)

    @property
    def ed(self):
        return self.qd_desired - (self.qd if self.yd is None else self.yd)

    @property
    def ok(self):
        return self.status == "ok"

    def max_error(self, after=0.0):
        """Largest |e| over all joints for t >= after (rad)."""
        sel = self.t >= after
        return float(np.abs(self.e[sel]).max()) if sel.any() else math.nan

    def rms_error(self, after=0.0):
        """RMS of e over time and joints for t >= after (rad)."""
        sel = self.t >= after
        return float(np.sqrt(np.mean(self.e[sel] ** 2))) if sel.any() else math.nan

    def peak_torque(self):
        return float(np.abs(self.tau).max())

    def summary(self):
        """One line: status, max/RMS error and peak torque."""
        return (f"{self.status}; max |e| = {self.max_error():.3g} rad, "
                f"RMS e = {self.rms_error():.3g} rad, peak |tau| = {self.peak_torque():.3g} N m")


# --------------------------------------------------------------------------
# Input checking and preparation
# --------------------------------------------------------------------------
def _grid(t_final, dt, Ts):
    if not (isinstance(dt, (int, float)) and dt > 0 and math.isfinite(dt)):
        raise ValueError(f"the step dt must be a positive number of seconds, got {dt!r}")
    if not (t_final > 0 and math.isfinite(t_final)):
        raise ValueError(f"t_final must be a positive number of seconds, got {t_final!r}")
    if dt > t_final:
        raise ValueError(f"the step dt = {dt} s is longer than the run t_final = {t_final} s")
    n_steps = int(round(t_final / dt))
    m = 0
    if Ts is not None:
        if not (Ts > 0 and math.isfinite(Ts)):
            raise ValueError(f"the sample period Ts must be positive, got {Ts!r}")
        ratio = Ts / dt
        m = int(round(ratio))
        if m < 1 or abs(ratio - m) > 1e-9 * max(1.0, ratio):
            hint = ", ".join(f"{Ts / k:g}" for k in (1, 2, 5, 10))
            raise ValueError(f"the Runge-Kutta step dt = {dt:g} s does not divide the sample "
                             f"period Ts = {Ts:g} s (Ts/dt = {ratio:.4g}); choose dt = Ts/k, "
                             f"e.g. {hint} s")
    return n_steps, m


_REFERENCE_CACHE = []          # (reference, n, n_steps, dt, t_half, table), newest last


def _reference_table(reference, n, n_steps, dt):
    """(2 n_steps + 1, 3, n) table of q_d, qd_d, qdd_d on the half-step grid.

    The last few tables are remembered (paths are immutable), so a dashboard
    that re-simulates with the same reference does not evaluate it again.
    """
    for entry in _REFERENCE_CACHE:
        if entry[0] is reference and entry[1:4] == (n, n_steps, dt):
            return entry[4], entry[5]
    t_half, table = _evaluate_reference(reference, n, n_steps, dt)
    if reference is not None:
        _REFERENCE_CACHE.append((reference, n, n_steps, dt, t_half, table))
        del _REFERENCE_CACHE[:-8]
    return t_half, table


def _evaluate_reference(reference, n, n_steps, dt):
    t_half = np.arange(2 * n_steps + 1) * (dt / 2)
    table = np.zeros((t_half.size, 3, n))
    if reference is None:
        return t_half, table
    if not callable(reference):
        raise TypeError("reference must be a path (callable t -> (q, qd, qdd)) or None")
    parts = reference(t_half)
    if len(parts) != 3:
        raise ValueError("a reference must return three arrays (q, qd, qdd)")
    for k, part in enumerate(parts):
        part = np.asarray(part, dtype=float)
        if part.shape == (t_half.size,) and n == 1:
            part = part[:, None]
        if part.shape != (t_half.size, n):
            raise ValueError(f"the reference gives arrays of shape {part.shape} for "
                             f"{t_half.size} times; expected ({t_half.size}, {n}) for a "
                             f"{n}-joint arm")
        table[:, k, :] = part
    if not np.all(np.isfinite(table)):
        raise ValueError("the reference is not finite everywhere on [0, t_final]")
    return t_half, table


def _disturbance_table(tau_d, n, t_half):
    if tau_d is None:
        return np.zeros((t_half.size, n))
    if callable(tau_d):
        try:
            table = np.asarray(tau_d(t_half), dtype=float)
            if table.shape != (t_half.size, n):
                raise ValueError
        except (ValueError, TypeError):
            table = np.array([np.broadcast_to(np.asarray(tau_d(t), float), (n,)) for t in t_half])
    else:
        table = np.broadcast_to(np.asarray(tau_d, dtype=float), (t_half.size, n)).copy()
    if not np.all(np.isfinite(table)):
        raise ValueError("the disturbance tau_d is not finite")
    return np.ascontiguousarray(table)


def _plant_schedule(arm, plant_changes, dt):
    rows, steps = [arm.p], [0]
    for t_change, changes in sorted(plant_changes or [], key=lambda c: c[0]):
        rows.append(arm.with_params(**dict(changes)).p if isinstance(changes, dict) else changes.p)
        steps.append(int(round(t_change / dt)))
    return np.ascontiguousarray(np.array(rows)), np.array(steps, dtype=np.int64)


_STATUS = {1: "the state became infinite or NaN", 2: "the state exceeded the bound {bound:g}",
           3: "the mass matrix stopped being positive definite",
           4: "the Jacobian became singular (use damping > 0 near the workspace boundary)"}


# --------------------------------------------------------------------------
# The simulator
# --------------------------------------------------------------------------
def simulate(arm, controller, reference, t_final, dt=1e-3, Ts=None, x0=None, tau_d=None,
             tau_max=None, hold_reference=False, method="rk4", plant_changes=None,
             bound=1e6, rtol=1e-9, atol=1e-11):
    """Simulate ``arm`` (the plant) under ``controller`` following ``reference``.

    Parameters
    ----------
    arm : ctlib.arms.Arm
        The plant.  The controller's model may be another arm (mismatch).
    controller : Controller or callable
        A controller of :mod:`ctlib.controllers`, or ``tau = f(t, q, qd, ref)``
        where ``ref`` is a :class:`Reference`.  A plain function is called at
        every Runge-Kutta stage in continuous control (so it should keep no
        state), and exactly once per sample when ``Ts`` is given (so a
        digital controller written as a function may keep its own memory).
    reference : path or None
        ``reference(t) -> (q_d, qd_d, qdd_d)`` (see :mod:`ctlib.paths`);
        None means regulation to zero.
    t_final : float
        Length of the run in s.
    dt : float
        Runge-Kutta step T_R (also the output grid).
    Ts : float or None
        Sample period for digital control; must be a multiple of ``dt``.
    x0 : array (2n,) or None
        Initial state [q, qd]; default zero.
    tau_d : array (n,) or callable t -> (n,)
        Disturbance torque of (4.4.1).
    tau_max : float, array (n,) or None
        Torque limits |tau_i| <= tau_max_i (saturation).
    hold_reference : bool
        Hold the reference at its value at the start of each RK step, as the
        book's SYSINP does (this causes the ripple of Figure 4.4.4); the
        default evaluates it at every stage.
    method : {"rk4", "adaptive"}
        ``adaptive`` uses scipy's ``solve_ivp`` (LSODA) with ``rtol``,
        ``atol``; continuous control only.
    plant_changes : list of (t, dict) or None
        Parameter changes of the plant during the run, e.g.
        ``[(5.0, {"m2": 2.0})]`` for a payload picked up at t = 5 s
        (Problem 4.4-4).  The controller does not know about them.
    bound : float
        The run stops when any state component exceeds this in magnitude.

    Returns
    -------
    SimulationResult
    """
    n = arm.n
    n_steps, m = _grid(t_final, dt, Ts)
    is_builtin = isinstance(controller, Controller)
    if not is_builtin and not callable(controller):
        raise TypeError("controller must be a ctlib controller or a function "
                        "tau = f(t, q, qd, ref)")
    if is_builtin and controller.digital and Ts is None:
        raise ValueError(f"{controller.name or 'this controller'} is digital: give the "
                         "sample period Ts (e.g. Ts=0.005)")
    if method not in ("rk4", "adaptive"):
        raise ValueError(f"method must be 'rk4' or 'adaptive', not {method!r}")
    if method == "adaptive" and Ts is not None:
        raise ValueError("method='adaptive' is for continuous control; digital control "
                         "integrates with RK4 between samples")
    cartesian = is_builtin and controller.kind == "cartesian_computed_torque"
    if cartesian and (controller.model._module.TASK_DIM != n
                      or controller.model._module.FK_SHAPE[1] != 1):
        raise ValueError("Cartesian computed torque needs a square task: y = (x, y) for two "
                         "joints or (x, y, phi) for three planar joints")
    x0 = np.zeros(2 * n) if x0 is None else np.asarray(x0, dtype=float).ravel()
    if x0.shape != (2 * n,):
        raise ValueError(f"x0 must be the flat state [q, qd] of length {2 * n}, got {x0.shape}")
    t_half, ref = _reference_table(reference, n, n_steps, dt)
    tau_d_table = _disturbance_table(tau_d, n, t_half)
    tau_lim = np.full(n, np.inf) if tau_max is None else gains_array(tau_max, n, "tau_max")
    if np.any(tau_lim <= 0):
        raise ValueError(f"torque limits must be positive, got {tau_lim}")
    plant_p, plant_steps = _plant_schedule(arm, plant_changes, dt)

    t = np.arange(n_steps + 1) * dt
    X = np.zeros((n_steps + 1, 3 * n))
    TAU = np.zeros((n_steps + 1, n))
    fast = (is_builtin and method == "rk4"
            and (controller.model is None or arm.same_structure(controller.model)))
    with np.errstate(all="ignore"):
        if fast:
            code, last = _run_compiled(arm, controller, x0, n_steps, dt, m, ref, hold_reference,
                                       tau_d_table, plant_p, plant_steps, tau_lim, bound, X, TAU)
        elif method == "rk4":
            code, last = _run_python(arm, controller, x0, n_steps, dt, m, ref, hold_reference,
                                     tau_d_table, plant_p, plant_steps, tau_lim, bound, X, TAU)
        else:
            code, last = _run_adaptive(arm, controller, reference, x0, t, tau_d, plant_p,
                                       plant_steps, tau_lim, bound, rtol, atol, X, TAU)
    status = "ok"
    if code != 0:
        status = (f"diverged at t = {last * dt:.4g} s: "
                  + _STATUS[code].format(bound=bound))
    keep = slice(0, last + 1)
    sample_times = t[::m][: (last // m) + 1] if m else np.empty(0)
    y = yd = None
    if cartesian:
        q, qd = X[keep, :n], X[keep, n:2 * n]
        y = controller.model.fk(q)
        yd = np.einsum("kij,kj->ki", controller.model.jacobian(q), qd)
    return SimulationResult(
        t=t[keep], q=X[keep, :n], qd=X[keep, n:2 * n], tau=TAU[keep], eps=X[keep, 2 * n:],
        q_desired=ref[0:2 * last + 1:2, 0].copy(), qd_desired=ref[0:2 * last + 1:2, 1].copy(),
        qdd_desired=ref[0:2 * last + 1:2, 2].copy(), status=status,
        sample_times=sample_times, dt=dt, Ts=Ts, y=y, yd=yd)


def simulate_many(jobs, workers=None):
    """Run several simulations, in parallel threads, for sweeps and stability maps.

    Parameters
    ----------
    jobs : iterable of dict
        Keyword arguments of :func:`simulate`, one dict per run.
    workers : int or None
        Number of threads (default: the number of CPUs).  The compiled loop
        releases the GIL, so built-in controllers run truly in parallel.

    Returns
    -------
    list of SimulationResult, in the order of ``jobs``.
    """
    import os
    from concurrent.futures import ThreadPoolExecutor

    jobs = list(jobs)
    workers = workers or os.cpu_count() or 1
    if workers == 1 or len(jobs) < 2:
        return [simulate(**job) for job in jobs]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(lambda job: simulate(**job), jobs))


_KIND = {"computed_torque": 0, "pd_gravity": 1, "independent_joint": 2,
         "cartesian_computed_torque": 3}


def _run_compiled(arm, ctl, x0, n_steps, dt, m, ref, hold, tau_d, plant_p, plant_steps,
                  tau_lim, bound, X, TAU):
    kp, kv, ki = ctl.gains(arm.n)
    p_model = (ctl.model.p if ctl.model is not None else arm.p)
    vf = ctl.velocity_filter
    vel_mode = 0 if vf is None else (1 if vf.error_filter else 2)
    y0 = np.concatenate([x0, np.zeros(arm.n)])
    code, last = arm._module.run(
        y0, n_steps, float(dt), int(m), ref, bool(hold), tau_d, plant_p, plant_steps,
        _KIND[ctl.kind], kp, kv, ki, np.ascontiguousarray(p_model, dtype=float), tau_lim,
        bool(ctl.anti_windup), float(ctl.damping), vel_mode, float(vf.nu if vf else 0.0),
        bool(vf.unit_gain if vf else False), bool(vf.initialise if vf else True),
        float(vf.quantum if vf else 0.0), int(ctl.inner_every), float(bound), X, TAU)
    return int(code), int(last)


def _python_law(arm, ctl):
    """f(t, q, qd, ref, eps) -> tau for built-in controllers and plain functions."""
    if isinstance(ctl, Controller):
        return lambda t, q, qd, ref, eps: ctl.torque(t, q, qd, ref, eps)
    return lambda t, q, qd, ref, eps: np.broadcast_to(
        np.asarray(ctl(t, q, qd, ref), dtype=float), (arm.n,))


def _run_python(arm, ctl, x0, n_steps, dt, m, ref, hold, tau_d, plant_p, plant_steps,
                tau_lim, bound, X, TAU):
    """The same algorithm as ctlib.simloop.run, in plain numpy (slower)."""
    n = arm.n
    law = _python_law(arm, ctl)
    integrate = isinstance(ctl, Controller) and ctl.has_integrator
    anti_windup = isinstance(ctl, Controller) and ctl.anti_windup
    y = np.concatenate([x0, np.zeros(n)])
    tau = np.zeros(n)

    def control(j, ys):
        r = Reference(ref[j, 0], ref[j, 1], ref[j, 2])
        tq = np.clip(law(j * dt / 2, ys[:n], ys[n:2 * n], r, ys[2 * n:]), -tau_lim, tau_lim)
        return tq, np.abs(tq) >= tau_lim

    def rhs(j, ys, tq, p_row):
        qdd = arm.forward_dynamics(ys[:n], ys[n:2 * n], tq, tau_d[j], p=p_row)
        return np.concatenate([ys[n:2 * n], qdd])

    for i in range(n_steps + 1):
        p_row = plant_p[np.searchsorted(plant_steps, i, side="right") - 1]
        try:
            if m and i % m == 0:
                tau, sat = control(2 * i, y)
                if integrate:
                    y[2 * n:] += m * dt * np.where(anti_windup & sat, 0.0, ref[2 * i, 0] - y[:n])
            elif not m:
                tau, _ = control(2 * i, y)
        except np.linalg.LinAlgError:
            return 4, i
        TAU[i], X[i] = tau, y
        if i == n_steps:
            break
        ks = []
        for stage, (frac, j) in enumerate(((0.0, 2 * i), (0.5, 2 * i + 1), (0.5, 2 * i + 1),
                                           (1.0, 2 * i + 2))):
            ys = y if stage == 0 else y + frac * dt * ks[-1]
            jr = 2 * i if hold else j
            try:
                if m:
                    tq, deps = tau, np.zeros(n)
                else:
                    tq, sat = control(jr, ys)
                    deps = (np.where(anti_windup & sat, 0.0, ref[jr, 0] - ys[:n]) if integrate
                            else np.zeros(n))
            except np.linalg.LinAlgError:
                return 4, i
            try:
                ks.append(np.concatenate([rhs(j, ys, tq, p_row), deps]))
            except np.linalg.LinAlgError:
                return 3, i
        y = y + dt / 6 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
        if not np.all(np.isfinite(y)):
            return 1, i
        if np.any(np.abs(y) > bound):
            X[i + 1] = y
            return 2, i + 1
    return 0, n_steps


def _run_adaptive(arm, ctl, reference, x0, t, tau_d, plant_p, plant_steps, tau_lim, bound,
                  rtol, atol, X, TAU):
    """Continuous control with scipy's LSODA (reference evaluated exactly)."""
    from scipy.integrate import solve_ivp

    n = arm.n
    law = _python_law(arm, ctl)
    integrate = isinstance(ctl, Controller) and ctl.has_integrator
    dt = t[1] - t[0]

    def ref_at(tt):
        if reference is None:
            z = np.zeros(n)
            return Reference(z, z, z)
        qd_, qdd_, qddd_ = (np.broadcast_to(np.asarray(a, float), (n,)) for a in reference(tt))
        return Reference(qd_, qdd_, qddd_)

    def dist(tt):
        if tau_d is None:
            return np.zeros(n)
        return np.broadcast_to(np.asarray(tau_d(tt) if callable(tau_d) else tau_d, float), (n,))

    def torque(tt, y):
        r = ref_at(tt)
        return np.clip(law(tt, y[:n], y[n:2 * n], r, y[2 * n:]), -tau_lim, tau_lim), r

    def f(tt, y):
        p_row = plant_p[np.searchsorted(plant_steps, int(round(tt / dt)), side="right") - 1]
        tq, r = torque(tt, y)
        qdd = arm.forward_dynamics(y[:n], y[n:2 * n], tq, dist(tt), p=p_row)
        return np.concatenate([y[n:2 * n], qdd, (r.q - y[:n]) if integrate else np.zeros(n)])

    def blow_up(tt, y):
        return bound - np.max(np.abs(y))
    blow_up.terminal = True

    sol = solve_ivp(f, (t[0], t[-1]), np.concatenate([x0, np.zeros(n)]), method="LSODA",
                    t_eval=t, rtol=rtol, atol=atol, events=blow_up)
    k = sol.y.shape[1]
    X[:k] = sol.y.T
    for i in range(k):
        TAU[i] = torque(t[i], X[i])[0]
    if sol.status == 1:
        return 2, k - 1
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):
        return 1, max(k - 1, 0)
    return 0, len(t) - 1
