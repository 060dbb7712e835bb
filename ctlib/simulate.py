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

The controller is a *law*, a plain Python function
``tau = law(t, q, qd, q_d, qd_d, qdd_d, p)`` (:mod:`ctlib.controllers` has the
book's, written the same way).  It is compiled with numba on first use and
passed to the arm's compiled loop (:mod:`ctlib.simloop`) as a function, so
the law a student writes runs at the same speed as the built-in ones.  A run
that diverges stops and says when and why in ``result.status``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import numbers
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from .codegen import compiled_loop
from .controllers import Controller, gains_array
from .jit import LawError
from .paths import DesiredPath

#: Status codes of the loop (ctlib/simloop.py)
LAW_SHAPE, LAW_NOT_FINITE = 4, 5

__all__ = ["simulate", "simulate_many", "SimulationResult", "SimulationBatchError", "Reference",
           "MAX_RUN_BYTES"]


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
    z : (K, nz) the law's state (its integrators first; empty for laws without state)
    status : str
        ``"ok"`` or why the run stopped (e.g. "diverged at t = 1.23 s: ...").
    sample_times : (S,) instants of the digital controller (empty if continuous)
    cond : (K,) or None
        Condition number of the Jacobian J(q) (Cartesian controllers)
    warnings : list of str
        Things the run noticed (e.g. a nearly singular Jacobian)
    controller : str
        The controller's name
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
    z: np.ndarray | None = None
    cond: np.ndarray | None = None
    warnings: list = field(default_factory=list)
    controller: str = ""
    task_error: np.ndarray | None = None
    compiled: bool = True

    @property
    def e(self):
        """Tracking error: q_d - q, or y_d - y for a Cartesian controller (4.7.2)."""
        return self._error_from(0)

    def _error_from(self, k):
        """The tracking error from sample ``k`` on (only those rows are computed)."""
        if self.task_error is not None:
            return self.task_error[k:]
        return self.q_desired[k:] - (self.q if self.y is None else self.y)[k:]

    def _first_at(self, after):
        """Index of the first sample at t >= after (t increases; len(t) if none)."""
        return int(np.searchsorted(self.t, _number(after, "after"), side="left"))

    @property
    def label(self):
        """The controller's name (for legends)."""
        return self.controller

    @property
    def y_desired(self):
        """The desired output y_d (the reference, for a Cartesian controller)."""
        return self.q_desired

    def position_error(self):
        """|p_d - p| in m at each time (the (x, y) part of y_d - y; Cartesian runs)."""
        d = self.q_desired[:, :2] - self.y[:, :2]
        return np.hypot(d[:, 0], d[:, 1])

    def max_position_error(self, after=0.0):
        """Largest |p_d - p| (m) for t >= after (Cartesian runs)."""
        err = self.position_error()[self._first_at(after):]
        return float(err.max()) if len(err) else math.nan

    def orientation_angle_error(self):
        """phi_d - phi wrapped to (-pi, pi] (rad); for (x, y, phi) outputs."""
        if self.y is None or self.y.shape[1] < 3:
            raise ValueError("this run has no orientation output")
        return (self.q_desired[:, 2] - self.y[:, 2] + np.pi) % (2 * np.pi) - np.pi

    def message(self):
        """Status and warnings as one line (empty when all is well)."""
        return "; ".join(([] if self.ok else [self.status]) + list(self.warnings))

    @property
    def ed(self):
        return self.qd_desired - (self.qd if self.yd is None else self.yd)

    @property
    def ok(self):
        return self.status == "ok"

    def max_error(self, after=0.0):
        """Largest |e| over all joints for t >= after (rad)."""
        e = self._error_from(self._first_at(after))
        return float(np.abs(e).max()) if len(e) else math.nan

    def rms_error(self, after=0.0):
        """RMS of e over time and joints for t >= after (rad)."""
        e = self._error_from(self._first_at(after))
        return float(np.sqrt(np.mean(e ** 2))) if len(e) else math.nan

    def peak_torque(self):
        """Largest |tau| over joints and time (N m)."""
        finite = self.tau[np.isfinite(self.tau)]
        return float(np.abs(finite).max()) if finite.size else math.nan

    def summary(self):
        """One line: status, max/RMS error and peak torque."""
        return (f"{self.status}; max |e| = {self.max_error():.3g} rad, "
                f"RMS e = {self.rms_error():.3g} rad, peak |tau| = {self.peak_torque():.3g} N m")


# --------------------------------------------------------------------------
# Input checking and preparation
# --------------------------------------------------------------------------
MAX_RUN_BYTES = 2 * 2**30
"""Largest memory (bytes) one :func:`simulate` run may ask for; longer runs are refused."""

_REFERENCE_CACHE_BYTES = 64 * 2**20     # memory budget of the reference-table cache
_END_TOLERANCE = 5e-3                   # largest |n_steps dt - t_final| / t_final accepted


def _number(value, name):
    """``value`` as a float, or a TypeError naming ``name`` (bools and strings refused).

    Python and NumPy reals are accepted; a float32/float16 is read through its
    shortest decimal form, so ``np.float32(0.001)`` means 0.001, not 0.0010000000475.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    if isinstance(value, np.floating) and value.dtype.itemsize < 8:
        return float(str(value))
    return float(value)


def _check_arguments(t_final, dt, Ts, x0, bound):
    """Check the scalar arguments of :func:`simulate` and ``x0``; return them as floats.

    Returns
    -------
    t_final, dt, Ts, bound : float (Ts may be None; bound may be None or an array)

    Raises
    ------
    TypeError
        A time or the bound is not a real number (a string, a bool, ...), or
        ``x0`` is not numeric.
    ValueError
        ``bound`` is not positive, or ``x0`` is not finite.
    """
    t_final = _number(t_final, "t_final (the length of the run in s)")
    dt = _number(dt, "the step dt (in s)")
    Ts = None if Ts is None else _number(Ts, "the sample period Ts (in s)")
    if bound is not None and np.ndim(bound) == 0:            # limits: see _bound_vector
        bound = _number(bound, "bound (the largest allowed |state|)")
        if not bound > 0:                                    # also refuses NaN
            raise ValueError(f"bound must be positive (the run stops when |state| exceeds "
                             f"it), got {bound!r}")
    if x0 is not None:
        try:
            state = np.asarray(x0, dtype=float).ravel()
        except (TypeError, ValueError) as err:
            raise TypeError(f"x0 must be the flat state [q, qd] of numbers, got {x0!r}") from err
        bad = np.flatnonzero(~np.isfinite(state))
        if bad.size:
            raise ValueError(f"x0 must be finite, but x0[{bad[0]}] = {state[bad[0]]}; give the "
                             "initial state [q, qd] in rad and rad/s")
    return t_final, dt, Ts, bound


def _grid(t_final, dt, Ts):
    """Number of RK4 steps and of steps per sample (0 if continuous).

    Raises
    ------
    TypeError
        A time is not a number.
    ValueError
        A time is not positive and finite, ``dt`` does not divide ``Ts``,
        ``Ts > t_final``, or the run, ``n_steps = round(t_final / dt)`` steps,
        would end more than 0.5 % away from ``t_final`` (e.g. 1.3 s with
        dt = 0.2 s).  Closer than that, ``t_final`` is rounded to the grid
        as it always was (a circle period 2 pi with dt = 1e-3 ends at 6.283 s;
        sweeps such as the stability map of notebook 4.5 use dt = Ts / k for any Ts).
    """
    dt = _number(dt, "the step dt (in s)")
    t_final = _number(t_final, "t_final (the length of the run in s)")
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"the step dt must be a positive number of seconds, got {dt!r}")
    if not (t_final > 0 and math.isfinite(t_final)):
        raise ValueError(f"t_final must be a positive number of seconds, got {t_final!r}")
    if dt > t_final:
        raise ValueError(f"the step dt = {dt} s is longer than the run t_final = {t_final} s")
    m = 0
    if Ts is not None:
        Ts = _number(Ts, "the sample period Ts (in s)")
        if not (Ts > 0 and math.isfinite(Ts)):
            raise ValueError(f"the sample period Ts must be positive, got {Ts!r}")
        ratio = Ts / dt
        m = int(round(ratio))
        if m < 1 or abs(ratio - m) > 1e-9 * max(1.0, ratio):
            hint = ", ".join(f"{Ts / k:g}" for k in (1, 2, 5, 10))
            raise ValueError(f"the Runge-Kutta step dt = {dt:g} s does not divide the sample "
                             f"period Ts = {Ts:g} s (Ts/dt = {ratio:.4g}); choose dt = Ts/k, "
                             f"e.g. {hint} s")
        if Ts > t_final * (1 + 1e-9):
            raise ValueError(f"the sample period Ts = {Ts:g} s is longer than the run t_final = "
                             f"{t_final:g} s, so the controller would act only once, at t = 0; "
                             "choose Ts <= t_final")
    ratio = t_final / dt
    n_steps = int(round(ratio))
    if abs(n_steps * dt - t_final) > _END_TOLERANCE * t_final:
        lo, hi = math.floor(ratio), math.ceil(ratio)
        raise ValueError(f"t_final = {t_final:g} s is not a whole number of steps dt = {dt:g} s "
                         f"(t_final/dt = {ratio:.6g}), so the run would not end at t_final; use "
                         f"t_final = {lo * dt:.10g} or {hi * dt:.10g} s, or a dt that divides "
                         "t_final")
    return n_steps, m


def _run_bytes(n, n_steps):
    """Estimated peak memory (bytes) of a run of ``n_steps`` RK4 steps of an ``n``-joint arm.

    Half-step grid (2 n_steps + 1 rows): reference table 3n, the arrays the
    reference returns 3n, disturbance n, times 1.  Output grid (n_steps + 1
    rows): X 3n, TAU n, times 1, the result's copies of the reference 3n.
    """
    return 8 * ((2 * n_steps + 1) * (7 * n + 1) + (n_steps + 1) * (7 * n + 1))


def _size(n_bytes):
    """``n_bytes`` in readable units, e.g. "3.27 TiB"."""
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes} bytes"


def _check_memory(n, n_steps, dt):
    """Refuse, before allocating anything, a run needing more than :data:`MAX_RUN_BYTES`.

    Raises
    ------
    ValueError
        Saying how much memory the run needs, the longest ``t_final`` at this
        ``dt`` and the smallest ``dt`` for this ``t_final`` that fit.
    """
    need = _run_bytes(n, n_steps)
    if need <= MAX_RUN_BYTES:
        return
    max_steps = max(1, int(MAX_RUN_BYTES // (need / n_steps)))
    raise ValueError(
        f"this run needs about {_size(need)} of memory ({n_steps:,} steps of dt = {dt:g} s for "
        f"a {n}-joint arm), more than the limit of {_size(MAX_RUN_BYTES)} (MAX_RUN_BYTES in "
        f"ctlib/simulate.py): shorten the run to t_final <= {max_steps * dt:.4g} s or use a "
        f"larger step dt >= {n_steps * dt / max_steps:.3g} s")


# Reference tables of ctlib.paths objects, keyed by a hash of the path's state (so a path
# changed in place, or a new but equal path, is looked up by what it is now), n, n_steps
# and dt.  Plain functions are never cached: they may read globals that change between
# runs.  Bounded by _REFERENCE_CACHE_BYTES; least recently used first out.
_REFERENCE_CACHE = OrderedDict()
_REFERENCE_CACHE_LOCK = threading.Lock()


def _state_bytes(value, out):
    """Append a byte description of ``value`` to ``out``; False if it is not plain data."""
    if value is None or isinstance(value, (bool, int, float, complex, str, np.generic)):
        out.append(f"{type(value).__name__}:{value!r};".encode())
    elif isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            return False
        out.append(f"ndarray:{value.dtype.str}:{value.shape};".encode())
        out.append(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, (tuple, list)):
        out.append(f"{type(value).__name__}:{len(value)}(".encode())
        if not all(_state_bytes(v, out) for v in value):
            return False
        out.append(b")")
    elif isinstance(value, DesiredPath) and type(value).__module__ == DesiredPath.__module__:
        out.append(f"path:{type(value).__qualname__}{{".encode())
        for name, v in sorted(vars(value).items()):
            out.append(f"{name}=".encode())
            if not _state_bytes(v, out):
                return False
        out.append(b"}")
    else:
        return False
    return True


def _reference_key(reference):
    """Hash of a ctlib.paths object's state, or None for anything else (never cached).

    A path of :mod:`ctlib.paths` is a pure function of its attributes (numbers
    and arrays), so equal attributes give equal tables.  Subclasses defined
    elsewhere and plain functions may depend on anything, so they get None.
    """
    if not (isinstance(reference, DesiredPath)
            and type(reference).__module__ == DesiredPath.__module__):
        return None
    out = []
    if not _state_bytes(reference, out):
        return None
    digest = hashlib.blake2b(digest_size=20)
    for chunk in out:
        digest.update(chunk)
    return digest.digest()


def _reference_table(reference, n, n_steps, dt):
    """(2 n_steps + 1, 3, n) table of q_d, qd_d, qdd_d on the half-step grid.

    Tables of :mod:`ctlib.paths` objects are remembered by the value of the
    path (see :func:`_reference_key`), so a dashboard that re-simulates with
    the same path does not evaluate it again, while a path changed in place
    or a plain function (which may read globals) is always evaluated anew.
    """
    key = _reference_key(reference)
    if key is not None:
        key = (key, n, n_steps, dt)
        with _REFERENCE_CACHE_LOCK:
            hit = _REFERENCE_CACHE.get(key)
            if hit is not None:
                _REFERENCE_CACHE.move_to_end(key)
                return hit
    t_half, table = _evaluate_reference(reference, n, n_steps, dt)
    size = t_half.nbytes + table.nbytes
    if key is not None and size <= _REFERENCE_CACHE_BYTES:
        with _REFERENCE_CACHE_LOCK:
            _REFERENCE_CACHE[key] = (t_half, table)
            total = sum(a.nbytes + b.nbytes for a, b in _REFERENCE_CACHE.values())
            while total > _REFERENCE_CACHE_BYTES:
                _, (a, b) = _REFERENCE_CACHE.popitem(last=False)
                total -= a.nbytes + b.nbytes
    return t_half, table


_PARTS = ("q_d", "qd_d", "qdd_d")


def _reference_parts(parts, n, rows):
    """Check what a reference returned for ``rows`` times; return (arrays, None) or (None, why)."""
    if parts is None:
        return None, ("the reference returned None; it must return three arrays (q_d, qd_d, "
                      "qdd_d) -- is a `return` missing?")
    try:
        count = len(parts)
    except TypeError:
        count = None
    if count != 3:
        got = (type(parts).__name__ if count is None
               else f"a {type(parts).__name__} of length {count}")
        return None, f"the reference must return three arrays (q_d, qd_d, qdd_d), got {got}"
    expected = (rows, n) if rows is not None else (n,)
    arrays = []
    for name, part in zip(_PARTS, parts):
        try:
            part = np.asarray(part, dtype=float)
        except (TypeError, ValueError):
            return None, f"the reference's {name} is not an array of numbers: {part!r}"
        if n == 1 and part.shape == expected[:-1]:
            part = part.reshape(expected)
        if part.shape != expected:
            where = f"for {rows} times" if rows is not None else "for one time t"
            return None, (f"the reference gives {name} of shape {part.shape} {where}; "
                          f"expected {expected} for a {n}-joint arm")
        arrays.append(part)
    return arrays, None


def _evaluate_reference(reference, n, n_steps, dt):
    """Evaluate ``reference`` on the half-step grid; see :func:`_reference_table`.

    The reference is called once with the array of all times.  A plain
    function written for one time (e.g. with ``math.sin`` or ``if t < 1``)
    fails or returns the wrong shape then; it is called once per time instead.

    Raises
    ------
    TypeError, ValueError
        The reference is not callable, fails, returns None, not three arrays,
        arrays of the wrong shape, or values that are not finite.
    """
    t_half = np.arange(2 * n_steps + 1) * (dt / 2)
    table = np.zeros((t_half.size, 3, n))
    if reference is None:
        return t_half, table
    if not callable(reference):
        raise TypeError("reference must be a path (callable t -> (q, qd, qdd)) or None, got "
                        f"{type(reference).__name__}")
    is_path = isinstance(reference, DesiredPath)
    failure = None
    try:
        parts = reference(t_half)
    except (TypeError, ValueError) as err:
        if is_path:
            raise
        failure = err
    else:
        arrays, problem = _reference_parts(parts, n, t_half.size)
        if arrays is not None:
            for k, part in enumerate(arrays):
                table[:, k, :] = part
            return t_half, _finite_reference(table, t_half)
    if not is_path and _fill_reference_per_time(reference, n, t_half, table):
        return t_half, _finite_reference(table, t_half)
    if failure is not None:
        kind = TypeError if isinstance(failure, TypeError) else ValueError
        raise kind(f"the reference failed when called with the array of {t_half.size} times "
                   f"(t of shape ({t_half.size},)): {type(failure).__name__}: {failure}; "
                   "it must accept an array of times, or one time t and return three arrays "
                   f"of shape ({n},)") from failure
    raise ValueError(problem)


def _fill_reference_per_time(reference, n, t_half, table):
    """Call ``reference(t)`` for each time into ``table``; False if it does not work at t = 0."""
    try:
        first, _ = _reference_parts(reference(float(t_half[0])), n, None)
    except Exception:          # not written for one time either: report the array call
        return False
    if first is None:
        return False
    table[0] = first
    for j in range(1, t_half.size):
        t = float(t_half[j])
        try:
            arrays, problem = _reference_parts(reference(t), n, None)
        except (TypeError, ValueError) as err:
            kind = TypeError if isinstance(err, TypeError) else ValueError
            raise kind(f"the reference failed at t = {t:g} s: {type(err).__name__}: {err}") \
                from err
        if arrays is None:
            raise ValueError(f"{problem} (at t = {t:g} s)")
        table[j] = arrays
    return True


def _finite_reference(table, t_half):
    """``table`` if all finite, else a ValueError naming the first bad entry and its time."""
    bad = ~np.isfinite(table)
    if bad.any():
        j, k, i = (int(v[0]) for v in np.nonzero(bad))
        raise ValueError(f"the reference is not finite everywhere on [0, t_final]: "
                         f"{_PARTS[k]}[{i}] = {table[j, k, i]} at t = {t_half[j]:g} s")
    return table


def _disturbance_table(tau_d, n, t_half):
    """(2 n_steps + 1, n) disturbance torque on the half-step grid.

    ``tau_d`` is None, a scalar (every joint), an array of shape (n,), or a
    function of t -- vectorised (array of times -> (M, n)) or for one time
    (t -> scalar or (n,)), called per time if the vectorised call fails.

    Raises
    ------
    TypeError, ValueError
        Naming tau_d and the expected shape (n,).
    """
    rows = t_half.size
    accepted = f"a scalar or an array of shape ({n},) (one torque per joint of this {n}-joint arm)"
    if tau_d is None:
        return np.zeros((rows, n))
    if callable(tau_d):
        table = None
        try:
            out = np.asarray(tau_d(t_half), dtype=float)
        except (TypeError, ValueError):
            out = None
        if out is not None and out.shape == (rows, n):
            table = out
        elif out is not None and n == 1 and out.shape == (rows,):
            table = out[:, None]
        if table is None:
            table = np.empty((rows, n))
            for j, t in enumerate(t_half):
                try:
                    value = np.asarray(tau_d(float(t)), dtype=float)
                except (TypeError, ValueError) as err:
                    kind = TypeError if isinstance(err, TypeError) else ValueError
                    raise kind(f"the disturbance tau_d(t) failed at t = {t:g} s: "
                               f"{type(err).__name__}: {err}; it must return {accepted}") \
                        from err
                if value.shape not in ((), (1,), (n,)):
                    raise ValueError(f"the disturbance tau_d(t) must return {accepted}, got "
                                     f"shape {value.shape} at t = {t:g} s")
                table[j] = value
    else:
        try:
            value = np.asarray(tau_d, dtype=float)
        except (TypeError, ValueError) as err:
            raise TypeError(f"the disturbance tau_d must be {accepted} or a function of t, "
                            f"got {tau_d!r}") from err
        if value.shape not in ((), (1,), (n,)):
            raise ValueError(f"the disturbance tau_d must be {accepted} or a function of t, "
                             f"got shape {value.shape}")
        table = np.broadcast_to(value, (rows, n)).copy()
    if not np.all(np.isfinite(table)):
        raise ValueError("the disturbance tau_d is not finite")
    return np.ascontiguousarray(table)


def _plant_schedule(arm, plant_changes, dt):
    rows, steps = [arm.p], [0]
    for t_change, changes in sorted(plant_changes or [], key=lambda c: c[0]):
        rows.append(arm.with_params(**dict(changes)).p if isinstance(changes, dict) else changes.p)
        steps.append(int(round(t_change / dt)))
    return np.ascontiguousarray(np.array(rows)), np.array(steps, dtype=np.int64)


_STATUS = {1: "the state became infinite or NaN",
           2: "the state left the bounds |q| <= {qb:g}, |qd| <= {vb:g} (pass bound= to change them)",
           3: "the mass matrix stopped being positive definite",
           6: "the adaptive integrator computed for longer than {seconds:g} s (its steps shrink "
              "when the loop is unstable or very stiff)"}

#: Default limits of a run: |q| <= 100 rad (16 turns) and |qd| <= 1e4 rad/s.
DEFAULT_BOUND = (100.0, 1e4)


def _bound_vector(bound, n):
    if bound is None:
        bound = DEFAULT_BOUND
    b = np.asarray(bound, dtype=float).ravel()
    if b.size == 1:
        b = np.repeat(b, 2)
    if b.size == 2:
        b = np.repeat(b, n)
    if b.shape != (2 * n,) or not np.all(b > 0):              # also refuses NaN
        raise ValueError(f"bound must be positive: a number, (position, velocity) limits or "
                         f"{2 * n} per-state limits, got {bound!r}")
    return np.ascontiguousarray(b)


def _as_controller(controller, params, n):
    if isinstance(controller, Controller):
        ctl = controller.bind(n)
        if params is not None:
            ctl = dataclasses.replace(ctl, params=params)
        return ctl
    if not callable(controller):
        raise TypeError("controller must be a law (a function tau = law(t, q, qd, q_d, qd_d, "
                        "qdd_d, p)) or a ctlib.controllers.Controller, got "
                        f"{type(controller).__name__}")
    return Controller(controller, () if params is None else params)


# --------------------------------------------------------------------------
# The simulator
# --------------------------------------------------------------------------
def simulate(arm, controller, reference, t_final, dt=1e-3, Ts=None, x0=None, tau_d=None,
             tau_max=None, hold_reference=False, method="rk4", plant_changes=None,
             bound=None, rtol=1e-9, atol=1e-11, params=None, jit=True):
    """Simulate ``arm`` (the plant) under ``controller`` following ``reference``.

    Parameters
    ----------
    arm : ctlib.arms.Arm
        The plant.  The controller's model may be another arm (mismatch).
    controller : callable or Controller
        A law ``tau = law(t, q, qd, q_d, qd_d, qdd_d, p)`` (compiled on first
        use, see :mod:`ctlib.jit`), or a :class:`ctlib.controllers.Controller`
        (a law with its parameters and state, e.g. from
        :func:`ctlib.controllers.computed_torque`).  The old form
        ``tau = f(t, q, qd, ref)`` still runs, as plain Python.
    reference : path or None
        ``reference(t) -> (q_d, qd_d, qdd_d)`` (see :mod:`ctlib.paths`);
        None means regulation to zero.  A Cartesian law takes a task-space path.
    t_final : float
        Length of the run in s, rounded to a whole number of steps ``dt``
        (refused if that moves the end by more than 0.5 %).
    dt : float
        Runge-Kutta step T_R (also the output grid).
    Ts : float or None
        Sample period for digital control; must be a multiple of ``dt``.
        With ``Ts`` the law runs once per sample and its torque is held.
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
    bound : float, (2,) or (2n,) or None
        The run stops ("diverged") when a state leaves these limits; default
        |q| <= 100 rad and |qd| <= 1e4 rad/s (:data:`DEFAULT_BOUND`).
    params : array_like or None
        The law's parameter vector ``p`` (replaces a Controller's own).
    jit : bool
        False runs the law and the loop as plain Python (slow; lets a law
        print or stop in a debugger).

    Returns
    -------
    SimulationResult
        A run that diverges, or whose law returns NaN, stops and says when
        and why in ``status``.  A law that raises, or returns None or the
        wrong shape, raises :class:`ctlib.jit.LawError` naming the law and
        the time.
    """
    t_final, dt, Ts, bound = _check_arguments(t_final, dt, Ts, x0, bound)
    n = arm.n
    n_steps, m = _grid(t_final, dt, Ts)
    _check_memory(n, n_steps, dt)
    ctl = _as_controller(controller, params, n)
    if ctl.digital and Ts is None:
        raise ValueError(f"{ctl.label} is digital: give the sample period Ts (e.g. Ts=0.005)")
    if method not in ("rk4", "adaptive"):
        raise ValueError(f"method must be 'rk4' or 'adaptive', not {method!r}")
    if method == "adaptive" and Ts is not None:
        raise ValueError("method='adaptive' is for continuous control; digital control "
                         "integrates with RK4 between samples")
    n_ref = n
    if ctl.task_space:
        n_ref = ctl.model.jacobian(np.zeros(ctl.model.n)).shape[0]
    x0 = np.zeros(2 * n) if x0 is None else np.asarray(x0, dtype=float).ravel()
    if x0.shape != (2 * n,):
        raise ValueError(f"x0 must be the flat state [q, qd] of length {2 * n}, got {x0.shape}")
    t_half, ref = _reference_table(reference, n_ref, n_steps, dt)
    tau_d_table = _disturbance_table(tau_d, n, t_half)
    tau_lim = np.full(n, np.inf) if tau_max is None else gains_array(tau_max, n, "tau_max")
    if np.any(tau_lim <= 0):
        raise ValueError(f"torque limits must be positive, got {tau_lim}")
    plant_p, plant_steps = _plant_schedule(arm, plant_changes, dt)
    bounds = _bound_vector(bound, n)
    p = np.ascontiguousarray(ctl.param_vector(Ts))
    law = ctl.prepared(n, n_ref, jit=jit and method == "rk4")

    t = np.arange(n_steps + 1) * dt
    X = np.zeros((n_steps + 1, 2 * n))
    Z = np.zeros((n_steps + 1, ctl.n_state))
    TAU = np.zeros((n_steps + 1, n))
    where = np.zeros(2)
    X[0] = x0
    Z[0] = ctl.state
    status = "ok"
    with np.errstate(all="ignore"):
        if method == "adaptive":
            code, last = _run_adaptive(arm, ctl, law, p, reference, x0, t, tau_d, plant_p,
                                       plant_steps, tau_lim, bounds, rtol, atol, X, Z, TAU, n_ref)
        else:
            if law.compiled is not None:
                loop, fn = compiled_loop(arm.structure), law.compiled
            else:
                loop, fn = arm.structure.run, law.python
            try:
                code, last = loop(fn, np.ascontiguousarray(x0), ctl.state.copy(), n_steps,
                                  float(dt), int(m), ref, bool(hold_reference), tau_d_table,
                                  plant_p, plant_steps, p, tau_lim, bool(ctl.anti_windup),
                                  bounds, X, Z, TAU, where)
            except LawError as exc:
                raise LawError(f"{exc} (at t = {where[1]:.4g} s)") from None
            except Exception as exc:
                code, last, status = _law_failed(ctl, exc, int(where[0]), where[1])
            code, last = int(code), int(last)
    if code in (LAW_SHAPE,):
        raise LawError(_shape_message(ctl, law, arm, X, Z, ref, p, last, dt, m, n_ref))
    if code == LAW_NOT_FINITE:
        status = (f"stopped at t = {last * dt:.4g} s: the law {ctl.label!r} returned a torque "
                  "that is not finite (NaN or inf) while the state was finite")
    elif code in _STATUS:
        status = (f"diverged at t = {last * dt:.4g} s: "
                  + _STATUS[code].format(qb=bounds[0], vb=bounds[n], seconds=MAX_ADAPTIVE_SECONDS))
    keep = slice(0, last + 1)
    sample_times = t[::m][: (last // m) + 1] if m else np.empty(0)
    z = Z[keep]
    eps = z[:, :n].copy() if ctl.n_state >= n else np.zeros((last + 1, n))
    res = SimulationResult(
        t=t[keep], q=X[keep, :n], qd=X[keep, n:2 * n], tau=TAU[keep], eps=eps,
        q_desired=ref[0:2 * last + 1:2, 0].copy(), qd_desired=ref[0:2 * last + 1:2, 1].copy(),
        qdd_desired=ref[0:2 * last + 1:2, 2].copy(), status=status,
        sample_times=sample_times, dt=dt, Ts=Ts, z=z, controller=ctl.label,
        compiled=law.compiled is not None)
    if ctl.task_space:
        finish = ctl.options.get("finish")
        if finish is not None:
            finish(res, arm)
    return res


def _law_failed(ctl, exc, i, t):
    """A law that raised at step i, time t: numerical failures end the run, others are bugs."""
    if isinstance(exc, (np.linalg.LinAlgError, ZeroDivisionError)):
        what = ctl.options.get("on_linalg_error", "")
        return -1, max(i - 1, 0), (f"stopped at t = {t:.4g} s: the law {ctl.label!r} "
                                   f"failed: {exc}{what}")
    raise LawError(f"the law {ctl.label!r} raised {type(exc).__name__} at t = {t:.4g} s: "
                   f"{exc}") from exc


def _shape_message(ctl, law, arm, X, Z, ref, p, last, dt, m, n_ref):
    n = arm.n
    try:
        out = law.python(last * dt, X[last, :n].copy(), X[last, n:].copy(), ref[2 * last, 0],
                         ref[2 * last, 1], ref[2 * last, 2], p.copy(), Z[last].copy(),
                         np.zeros(Z.shape[1]))
        got = f"{np.shape(out)[0]} torque(s)"
    except Exception:                           # the message matters more than the count
        got = "a vector of the wrong length"
    return (f"the law {ctl.label!r} returned {got} at t = {last * dt:.4g} s, but the "
            f"{arm.name} has {n} joints: return tau of shape ({n},)")


class SimulationBatchError(RuntimeError):
    """Some runs of :func:`simulate_many` failed; the others are kept.

    Raised after every job has finished.  The message names each failed job
    (its index in ``jobs``) and its error; the exception of the first failed
    job is also the ``__cause__``.

    Attributes
    ----------
    results : list of SimulationResult or None
        In the order of the jobs; None for each failed job.
    errors : dict of int -> Exception
        Index of each failed job -> the exception it raised.
    """

    def __init__(self, results, errors):
        self.results = results
        self.errors = errors
        jobs = "; ".join(f"job {i}: {type(err).__name__}: {err}"
                         for i, err in sorted(errors.items()))
        super().__init__(f"{len(errors)} of {len(results)} simulations failed -- {jobs} "
                         "(the other results are in .results, None for the failed jobs; "
                         "the exceptions in .errors)")


def simulate_many(jobs, workers=None):
    """Run several simulations, in parallel threads, for sweeps, stability maps and dashboards.

    Parameters
    ----------
    jobs : iterable of dict
        Keyword arguments of :func:`simulate`, one dict per run.
    workers : int or None
        Number of threads (default: the number of CPUs), the calling thread
        included: it takes jobs too.  The compiled loop releases the GIL, so
        compiled laws run truly in parallel.  The other threads are kept for
        the next call (starting them cost about 0.4 ms of a dashboard's two
        10 s runs, 5.7 ms on 2 cores against 8.3 ms one after the other).

    Returns
    -------
    list of SimulationResult, in the order of ``jobs``.

    Raises
    ------
    SimulationBatchError
        If any job raised (a bad argument, a missing one, a job that is not a
        dict, ...): after all jobs have run, carrying the results of the
        others (``.results``, None for the failed jobs) and the errors
        (``.errors``, by job index).
    ValueError
        ``workers`` is not a positive whole number.
    """
    import os

    if workers is not None and (isinstance(workers, (bool, np.bool_))
                                or not isinstance(workers, numbers.Integral) or workers < 1):
        raise ValueError(f"workers must be a positive whole number of threads or None, "
                         f"got {workers!r}")
    jobs = list(jobs)
    workers = min(workers or os.cpu_count() or 1, max(len(jobs), 1))
    outcomes = [None] * len(jobs)
    todo = iter(range(len(jobs)))
    lock = threading.Lock()
    stopped = []                          # set when the caller is interrupted: no new jobs

    def work():                           # take the next job until none is left
        while True:
            with lock:
                i = None if stopped else next(todo, None)
            if i is None:
                return
            try:
                outcomes[i] = simulate(**jobs[i]), None
            except Exception as err:      # reported, with its job index, once all have run
                outcomes[i] = None, err

    pool = _helper_threads(workers - 1) if workers > 1 else None
    helpers = [pool.submit(work) for _ in range(workers - 1)]
    try:
        work()
        for h in helpers:
            h.result()
    except BaseException:                 # e.g. KeyboardInterrupt: the other threads stop after their job
        stopped.append(True)
        raise
    results = [result for result, _ in outcomes]
    errors = {i: err for i, (_, err) in enumerate(outcomes) if err is not None}
    if errors:
        raise SimulationBatchError(results, errors) from errors[min(errors)]
    return results


_HELPERS = {}                             # number of threads -> a ThreadPoolExecutor kept for simulate_many
_HELPERS_LOCK = threading.Lock()


def _helper_threads(n):
    """A pool of ``n`` threads for :func:`simulate_many`, made once and kept."""
    from concurrent.futures import ThreadPoolExecutor

    with _HELPERS_LOCK:
        if n not in _HELPERS:
            _HELPERS[n] = ThreadPoolExecutor(max_workers=n, thread_name_prefix="ctlib-simulate")
        return _HELPERS[n]


def _run_adaptive(arm, ctl, law, p, reference, x0, t, tau_d, plant_p, plant_steps, tau_lim,
                  bounds, rtol, atol, X, Z, TAU, n_ref):
    """Continuous control with scipy's LSODA (reference evaluated exactly).

    The right-hand side stops the integration as soon as a state leaves
    ``bounds`` (an unstable loop makes LSODA take ever smaller steps), and
    after ``MAX_ADAPTIVE_SECONDS`` of computing.
    """
    import time

    from scipy.integrate import solve_ivp

    n, nz = arm.n, ctl.n_state
    dt = t[1] - t[0]
    deadline = time.perf_counter() + MAX_ADAPTIVE_SECONDS

    class Stop(Exception):
        pass

    def ref_at(tt):
        if reference is None:
            zero = np.zeros(n_ref)
            return zero, zero, zero
        return tuple(np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), (n_ref,)))
                     for a in reference(tt))

    def dist(tt):
        if tau_d is None:
            return np.zeros(n)
        return np.broadcast_to(np.asarray(tau_d(tt) if callable(tau_d) else tau_d, float), (n,))

    def torque(tt, y, dz):
        r = ref_at(tt)
        out = law.python(tt, y[:n].copy(), y[n:2 * n].copy(), *r, p, y[2 * n:].copy(), dz)
        if out.shape != (n,):
            raise LawError(f"the law {ctl.label!r} returned {out.shape[0]} torque(s) at "
                           f"t = {tt:.4g} s, but the {arm.name} has {n} joints")
        tq = np.clip(out, -tau_lim, tau_lim)
        if ctl.anti_windup:
            dz[:min(n, nz)][np.abs(out[:min(n, nz)]) > tau_lim[:min(n, nz)]] = 0.0
        return tq

    def f(tt, y):
        if np.any(np.abs(y[:2 * n]) > bounds) or not np.all(np.isfinite(y)):
            raise Stop(2 if np.all(np.isfinite(y)) else 1, tt)
        if time.perf_counter() > deadline:
            raise Stop(-2, tt)
        p_row = plant_p[np.searchsorted(plant_steps, int(round(tt / dt)), side="right") - 1]
        dz = np.zeros(nz)
        tq = torque(tt, y, dz)
        try:
            qdd = arm.forward_dynamics(y[:n], y[n:2 * n], tq, dist(tt), p=p_row)
        except np.linalg.LinAlgError:
            raise Stop(3, tt) from None
        return np.concatenate([y[n:2 * n], qdd, dz])

    try:
        sol = solve_ivp(f, (t[0], t[-1]), np.concatenate([x0, ctl.state]), method="LSODA",
                        t_eval=t, rtol=rtol, atol=atol)
    except Stop as stop:
        code, t_stop = stop.args
        k = int(t_stop // dt)
        if k >= 1:       # what was reached: integrate again up to there (cheap, it was fine)
            part = solve_ivp(f, (t[0], t[k - 1]), np.concatenate([x0, ctl.state]),
                             method="LSODA", t_eval=t[:k], rtol=rtol, atol=atol)
            X[:k], Z[:k] = part.y.T[:, :2 * n], part.y.T[:, 2 * n:]
        for i in range(max(k, 1)):
            TAU[i] = torque(t[i], np.concatenate([X[i], Z[i]]), np.zeros(nz))
        if code == -2:
            code = 6
        return code, max(k - 1, 0)
    except Exception as exc:
        if isinstance(exc, LawError):
            raise
        raise LawError(f"the law {ctl.label!r} raised {type(exc).__name__}: {exc}") from exc
    k = sol.y.shape[1]
    X[:k], Z[:k] = sol.y.T[:, :2 * n], sol.y.T[:, 2 * n:]
    for i in range(k):
        TAU[i] = torque(t[i], sol.y[:, i], np.zeros(nz))
    if sol.status != 0:
        return 1, max(k - 1, 0)
    return 0, len(t) - 1


#: An adaptive run that computes longer than this (s) is stopped as diverging.
MAX_ADAPTIVE_SECONDS = 20.0
