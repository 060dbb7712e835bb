# ctlib/cartesian.py - Cartesian computed torque and its relatives (Section 4.7)
"""Controllers that close the loop on the Cartesian error e_y = y_d - y (Section 4.7).

With ``y = h(q)`` the end-effector output of an arm (``arm.fk``), ``y' = J q'``
(4.7.6), ``y'' = J q'' + J' q'`` and the Cartesian error ``e_y = y_d - y``
(4.7.2), the laws are

* Cartesian computed torque (PD), (4.7.10):
  ``tau = M J^-1 (y''_d - J' q' + Kv e'_y + Kp e_y) + N``
* approximate Cartesian computed torque, (4.7.11):
  ``tau = C_hat (y''_d - J' q' + Kv e'_y + Kp e_y) + N_hat``
* Cartesian PD plus gravity, (4.7.13) (see below):
  ``tau = J^T (Kv e'_y + Kp e_y) + G``

(4.7.7) writes the outer loop as ``-u`` with ``u = -Kv e'_y - Kp e_y``; the
exact law then gives the error system ``e''_y = u + J M^-1 tau_d`` (4.7.8)-(4.7.9).

Every controller here is a plain function ``tau = f(t, q, qd, ref)`` for
:func:`ctlib.simulate`: it holds its own Cartesian path ``y_d(t)`` and ignores
the joint-space ``ref`` (run it with ``reference=None``).  That path is slow
(pure Python, about half a millisecond per Runge-Kutta stage), so
:func:`simulate_cartesian` also runs the same laws in compiled code
(numba; generated once per arm and cached on disk next to the arm's own
code), about a thousand times faster -- fast enough for sliders.  Both give a
:class:`CartesianResult` and agree to round-off (``tests/test_cartesian.py``).

Near a singular Jacobian (the hand at the edge of the workspace) J^-1 grows
without bound.  The controllers never raise there: they record the
condition number of J, give a warning text (``result.warnings``; a Python
warning too if ``warn=True``) and, with ``inverse="damped"``, use the damped
least-squares inverse ``J^T (J J^T + lambda^2 I)^-1`` instead
(:func:`ctlib.kinematics.damped_pinv`).  An exactly singular J with
``inverse="exact"`` stops the run with a status that says so.

Orientation.  For the three-link planar arm (``task="xyphi"``) the output
is (x, y, phi); the orientation part of e_y is (4.7.19) for rotations about
z, ``e_o = sin(phi_d - phi)`` (``orientation="sin"``, the book's choice), or
the angle itself wrapped to (-pi, pi] (``orientation="angle"``).

On (4.7.13).  Setting ``C_hat = I`` in (4.7.11) as the book does gives
``tau = Kv e'_y + Kp e_y + G``: a Cartesian force used directly as joint
torques (``form="identity"``).  Near a set point its joint stiffness is
``Kp J``, which is not symmetric and can make the loop unstable.  The usual
Cartesian PD-gravity law maps the force through ``J^T`` (``form="transpose"``,
the default): its stiffness ``J^T Kp J`` is symmetric and the Lyapunov
argument of Theorem 4.4-1 goes through.  Both are available.
"""
from __future__ import annotations

import hashlib
import importlib.util
import math
import os
import sys
import tempfile
import warnings
from dataclasses import dataclass, field

import numpy as np

from .controllers import gains_array

from .kinematics import orientation_error, rotation_about

__all__ = ["CartesianController", "CartesianResult", "SingularityWarning", "StackedPath",
           "cartesian_computed_torque", "approximate_cartesian_computed_torque",
           "cartesian_pd_gravity", "stack_paths", "cartesian_image", "task_error",
           "simulate_cartesian", "cartesian_result", "reach_message", "LAWS"]

#: Control laws: name -> (equation, short description).
LAWS = {"ct": ("(4.7.10)", "Cartesian computed torque"),
        "approximate": ("(4.7.11)", "approximate Cartesian computed torque"),
        "pd_gravity": ("(4.7.13)", "Cartesian PD plus gravity")}

_TASKS = ("xy", "xyphi")


class SingularityWarning(UserWarning):
    """The Jacobian came close to singular during a Cartesian-control run."""


# --------------------------------------------------------------------------
# Cartesian paths
# --------------------------------------------------------------------------
class StackedPath:
    """Several paths side by side: (x, y) from one, phi from another, ...

    Called like any :mod:`ctlib.paths` path, ``path(t) -> (y, y', y'')`` with
    shapes ``t.shape + (n,)``; ``n`` is the sum of the parts' n.
    """

    def __init__(self, parts):
        self.parts = tuple(parts)
        self.n = sum(p.n for p in self.parts)
        self.t_initial = max(getattr(p, "t_initial", -math.inf) for p in self.parts)
        self.t_final = min(getattr(p, "t_final", math.inf) for p in self.parts)

    def __call__(self, t):
        outs = [p(t) for p in self.parts]
        return tuple(np.concatenate([np.asarray(o[k], float) for o in outs], axis=-1)
                     for k in range(3))

    def __repr__(self):
        return f"<StackedPath n={self.n}: {', '.join(type(p).__name__ for p in self.parts)}>"


def stack_paths(*parts):
    """A Cartesian path made of parts, e.g. ``stack_paths(circle(...), constant(0.5))``.

    Gives the (x, y, phi) path of the three-link planar arm from a circle
    for (x, y) and a one-coordinate path for phi.
    """
    return StackedPath(parts)


class CartesianImage:
    """The Cartesian image y_d = h(q_d) of a joint path; see :func:`cartesian_image`."""

    def __init__(self, arm, joint_path):
        self.arm, self.joint_path = arm, joint_path
        self.n = arm.jacobian(np.zeros(arm.n)).shape[0]
        self.t_initial = getattr(joint_path, "t_initial", -math.inf)
        self.t_final = getattr(joint_path, "t_final", math.inf)

    def __call__(self, t):
        q, qd, qdd = (np.asarray(a, float) for a in self.joint_path(t))
        J = self.arm.jacobian(q)
        y = self.arm.fk(q)
        yd = np.einsum("...ij,...j->...i", J, qd)
        ydd = np.einsum("...ij,...j->...i", J, qdd) + self.arm.jdot_qdot(q, qd)
        return y, yd, ydd


def cartesian_image(arm, joint_path):
    """Workspace path of a joint path: ``y_d = h(q_d)``, ``y'_d = J q'_d``, ``y''_d = J q''_d + J' q'_d``.

    Used for Problem 4.7-3: the trajectory of Example 4.4-3 given in
    workspace coordinates.
    """
    return CartesianImage(arm, joint_path)


def reach_message(path, a1, a2, t):
    """Text saying whether a planar (x, y) path stays inside the two-link workspace.

    Returns ``""`` when every point of ``path(t)`` has
    ``|a1 - a2| < r < a1 + a2``; otherwise a sentence naming the largest
    (or smallest) radius and when it occurs.
    """
    p = np.asarray(path(np.asarray(t, float))[0])[..., :2]
    r = np.hypot(p[..., 0], p[..., 1])
    outer, inner = a1 + a2, abs(a1 - a2)
    if r.max() >= outer:
        k = int(np.argmax(r))
        return (f"the path leaves the workspace: r = {r[k]:.3f} m at t = {float(t[k]):.2f} s "
                f"but a1 + a2 = {outer:.3f} m")
    if r.min() <= inner:
        k = int(np.argmin(r))
        return (f"the path enters the hole of the workspace: r = {r[k]:.3f} m at t = "
                f"{float(t[k]):.2f} s but |a1 - a2| = {inner:.3f} m")
    return ""


# --------------------------------------------------------------------------
# Task error (4.7.2), (4.7.17)-(4.7.19)
# --------------------------------------------------------------------------
def _task(arm):
    task = getattr(arm.chain, "task", "xy")
    if task not in _TASKS:
        raise NotImplementedError(f"Cartesian control here is for planar outputs {_TASKS}; "
                                  f"{arm.name} has task {task!r}")
    return task


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def task_error(arm, q, y_d, orientation="sin"):
    """Cartesian error e_y = y_d - h(q) (4.7.2) of a planar arm.

    For ``task="xyphi"`` the third entry is the orientation error: (4.7.19)
    ``e_o = 1/2 (n x n_d + o x o_d + a x a_d)`` for the rotations
    R = Rot(z, phi), R_d = Rot(z, phi_d) -- its z component, which is
    ``sin(phi_d - phi)`` (``orientation="sin"``) -- or the wrapped angle
    ``phi_d - phi`` (``orientation="angle"``).

    Parameters
    ----------
    arm : Arm
    q : array (..., n)
    y_d : array (..., m)
    """
    task = _task(arm)
    y = arm.fk(q)
    y_d = np.asarray(y_d, float)
    e = y_d - y
    if task == "xyphi":
        if orientation == "sin":
            z = np.array([0.0, 0.0, 1.0])
            R = rotation_about(z, y[..., 2])
            R_d = rotation_about(z, y_d[..., 2])
            e[..., 2] = orientation_error(R, R_d)[..., 2]
        elif orientation == "angle":
            e[..., 2] = _wrap(e[..., 2])
        else:
            raise ValueError(f'orientation must be "sin" or "angle", not {orientation!r}')
    return e


# --------------------------------------------------------------------------
# The controllers (plain functions for ctlib.simulate)
# --------------------------------------------------------------------------
@dataclass
class CartesianController:
    """A Cartesian controller of Section 4.7 (build it with the factory functions).

    Call it as ``tau = controller(t, q, qd, ref)`` (``ref`` is ignored: the
    desired output comes from ``path``).  Attributes record what happened
    since the last :meth:`reset`: ``max_condition`` (largest cond(J) seen),
    ``first_warning`` (t, cond) when cond(J) first exceeded ``cond_warn``,
    ``singular_at`` (t) when an exact inverse failed.

    Attributes
    ----------
    law : {"ct", "approximate", "pd_gravity"}
    model : Arm
        The arm the controller believes in (M_hat, N_hat, G_hat, kinematics).
    path : callable t -> (y_d, y'_d, y''_d)
    kp, kv : arrays (m,)
        Cartesian PD gains, one per output coordinate.
    inverse : {"exact", "damped"}
        J^-1 or the damped least-squares inverse (law "ct").
    damping : float
        lambda of the damped inverse (units of J, m/rad).
    orientation : {"sin", "angle"}
        Orientation error for ``xyphi`` outputs (see :func:`task_error`).
    form : {"transpose", "identity"}
        Cartesian PD-gravity: ``J^T (Kv e' + Kp e) + G`` or, as printed,
        ``Kv e' + Kp e + G``.
    q_frozen : array (n,) or None
        Approximate CT: the configuration at which J is inverted once,
        ``C_hat = M_hat(q) J(q_frozen)^-1``.
    cond_warn : float
        Condition number of J above which a warning is recorded.
    rcond_tol : float
        Smallest 1/cond(J) the exact inverse accepts (the compiled kernel
        tests the equivalent relative pivot of its elimination); below it J
        counts as singular: the torque becomes NaN and the run stops.
    warn : bool
        Also issue a :class:`SingularityWarning` (once per run).
    """

    law: str
    model: object
    path: object
    kp: np.ndarray
    kv: np.ndarray
    inverse: str = "exact"
    damping: float = 0.0
    orientation: str = "sin"
    form: str = "transpose"
    q_frozen: object = None
    cond_warn: float = 100.0
    rcond_tol: float = 1e-12
    warn: bool = False
    name: str = ""
    max_condition: float = field(default=1.0, init=False)
    first_warning: object = field(default=None, init=False)
    singular_at: object = field(default=None, init=False)

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"law must be one of {tuple(LAWS)}, not {self.law!r}")
        self.task = _task(self.model)
        self.m = self.model.jacobian(np.zeros(self.model.n)).shape[0]
        if getattr(self.path, "n", self.m) != self.m:
            raise ValueError(f"the path has {self.path.n} coordinates but the arm's output has {self.m}")
        self.kp = gains_array(self.kp, self.m, "kp")
        self.kv = gains_array(self.kv, self.m, "kv")
        if self.inverse not in ("exact", "damped"):
            raise ValueError(f'inverse must be "exact" or "damped", not {self.inverse!r}')
        if not self.damping >= 0:
            raise ValueError(f"damping must be >= 0, got {self.damping!r}")
        if self.inverse == "damped" and self.damping == 0:
            raise ValueError("a damped inverse needs damping > 0 (e.g. damping=0.05)")
        if self.orientation not in ("sin", "angle"):
            raise ValueError(f'orientation must be "sin" or "angle", not {self.orientation!r}')
        if self.form not in ("transpose", "identity"):
            raise ValueError(f'form must be "transpose" or "identity", not {self.form!r}')
        if self.form == "identity" and self.m != self.model.n:
            raise ValueError("form='identity' needs as many outputs as joints")
        if self.law == "approximate":
            if self.q_frozen is None:
                raise ValueError("approximate Cartesian CT needs q_frozen, the configuration "
                                 "where J is inverted once")
            self.q_frozen = np.asarray(self.q_frozen, float)
            J0 = self.model.jacobian(self.q_frozen)
            if self.m != self.model.n or np.linalg.cond(J0) > 1.0 / self.rcond_tol:
                raise ValueError("J(q_frozen) must be square and invertible")
            self.C_fixed = np.linalg.inv(J0)
        else:
            self.C_fixed = np.zeros((self.model.n, self.m))
        if not self.name:
            self.name = LAWS[self.law][1]
        self.reset()

    # -------------------------------------------------------------- state
    def reset(self):
        """Forget what earlier runs recorded (condition numbers, warnings)."""
        self.max_condition = 1.0
        self.first_warning = None
        self.singular_at = None

    def _note_condition(self, t, cond):
        if cond > self.max_condition:
            self.max_condition = float(cond)
        if cond > self.cond_warn and self.first_warning is None:
            self.first_warning = (float(t), float(cond))
            if self.warn:
                warnings.warn(SingularityWarning(self.warning_text()), stacklevel=3)

    def warning_text(self):
        """The recorded warnings as one sentence ("" if none)."""
        parts = []
        if self.first_warning is not None:
            t, c = self.first_warning
            parts.append(f"J nearly singular: cond(J) = {c:.3g} > {self.cond_warn:g} at t = {t:.3g} s"
                         f" (largest {self.max_condition:.3g})")
        if self.singular_at is not None:
            parts.append(f"singular Jacobian at t = {self.singular_at:.4g} s: J^-1 does not exist"
                         " -- use inverse='damped'")
        return "; ".join(parts)

    # --------------------------------------------------------------- law
    def errors(self, t, q, qd):
        """(e_y, e'_y, y''_d, J) at one instant: (4.7.2), (4.7.16)."""
        y_d, yd_d, ydd_d = (np.asarray(a, float) for a in self.path(t))
        J = self.model.jacobian(q)
        e = task_error(self.model, q, y_d, self.orientation)
        ed = yd_d - J @ np.asarray(qd, float)
        return e, ed, ydd_d, J

    def __call__(self, t, q, qd, ref=None):
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        e, ed, ydd_d, J = self.errors(t, q, qd)
        s = np.linalg.svd(J, compute_uv=False)
        cond = math.inf if s[-1] == 0 else s[0] / s[-1]
        self._note_condition(t, cond)
        model = self.model
        if self.law == "pd_gravity":
            f = self.kv * ed + self.kp * e
            return (J.T @ f if self.form == "transpose" else f) + model.G(q)
        a = ydd_d - model.jdot_qdot(q, qd) + self.kv * ed + self.kp * e
        if self.law == "approximate":
            x = self.C_fixed @ a
        elif self.inverse == "damped":
            m = J.shape[0]
            x = J.T @ np.linalg.solve(J @ J.T + self.damping**2 * np.eye(m), a)
        else:
            if not 1.0 / cond >= self.rcond_tol:
                if self.singular_at is None:
                    self.singular_at = float(t)
                return np.full(model.n, np.nan)
            x = np.linalg.solve(J, a)
        return model.M(q) @ x + model.N(q, qd)

    @property
    def label(self):
        extra = ""
        if self.law == "ct":
            extra = ", J^-1" if self.inverse == "exact" else f", damped (lambda = {self.damping:g})"
        elif self.law == "pd_gravity":
            extra = ", J^T" if self.form == "transpose" else ", C_hat = I as printed"
        return f"{self.name} {LAWS[self.law][0]}{extra}"


def cartesian_computed_torque(model, path, kp, kv, inverse="exact", damping=0.05,
                              orientation="sin", cond_warn=100.0, warn=False):
    """Cartesian PD computed torque (4.7.10).

    ``tau = M J^-1 (y''_d - J' q' + Kv e'_y + Kp e_y) + N``; with the exact
    model the Cartesian error obeys ``e''_y + Kv e'_y + Kp e_y = 0``.
    ``inverse="damped"`` uses ``J^T (J J^T + damping^2 I)^-1`` in place of
    J^-1 (bounded near singularities, at the price of tracking error there).

    Examples
    --------
    >>> import ctlib
    >>> arm = ctlib.arms.two_link_planar(a1=2.0, a2=2.0)
    >>> ctl = cartesian_computed_torque(arm, ctlib.paths.circle((2.0, 1.0), 0.5), 100.0, 20.0)
    >>> ctl(0.0, [0.3, 1.6], [0.0, 0.0], None).shape
    (2,)
    """
    return CartesianController("ct", model, path, kp, kv, inverse=inverse,
                               damping=damping if inverse == "damped" else 0.0,
                               orientation=orientation, cond_warn=cond_warn, warn=warn)


def approximate_cartesian_computed_torque(model_hat, path, kp, kv, q_frozen, orientation="sin",
                                          cond_warn=100.0):
    """Approximate Cartesian computed torque (4.7.11) with ``C_hat = M_hat(q) J(q_frozen)^-1``.

    The Jacobian is inverted once, at ``q_frozen`` (e.g. the middle of the
    path), instead of at every sample; ``N_hat`` comes from ``model_hat``.
    Its error system is derived in Problem 4.7-2.
    """
    return CartesianController("approximate", model_hat, path, kp, kv, orientation=orientation,
                               q_frozen=q_frozen, cond_warn=cond_warn)


def cartesian_pd_gravity(model, path, kp, kv, form="transpose", orientation="sin",
                         cond_warn=100.0):
    """Cartesian PD plus gravity (4.7.13).

    ``form="transpose"``: ``tau = J^T (Kv e'_y + Kp e_y) + G(q)`` (no J^-1
    anywhere: it also works at singular configurations).
    ``form="identity"``: ``tau = Kv e'_y + Kp e_y + G(q)``, the book's
    ``C_hat = I`` special case of (4.7.11).
    """
    return CartesianController("pd_gravity", model, path, kp, kv, form=form,
                               orientation=orientation, cond_warn=cond_warn)


# --------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------
@dataclass
class CartesianResult:
    """A Cartesian-control run; arrays have time along axis 0.

    Attributes
    ----------
    t : (K,) s
    q, qd : (K, n) joint positions (rad) and rates (rad/s)
    tau : (K, n) joint torques, N m
    y : (K, m) actual output h(q) (m, m[, rad])
    y_desired : (K, m) desired output y_d(t)
    e : (K, m) Cartesian error as the controller uses it (4.7.2), (4.7.19)
    cond : (K,) condition number of J(q)
    status : "ok" or why the run stopped
    warnings : list of str
    compiled : bool
        True when the compiled kernel ran, False for :func:`ctlib.simulate`.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    y: np.ndarray
    y_desired: np.ndarray
    e: np.ndarray
    cond: np.ndarray
    status: str = "ok"
    warnings: list = field(default_factory=list)
    compiled: bool = False
    label: str = ""

    @property
    def ok(self):
        return self.status == "ok"

    def position_error(self):
        """|p_d - p| in m at each time (the (x, y) part of e_y)."""
        d = self.y_desired[:, :2] - self.y[:, :2]
        return np.hypot(d[:, 0], d[:, 1])

    def max_position_error(self, after=0.0):
        """Largest |p_d - p| (m) for t >= after."""
        sel = self.t >= after
        return float(self.position_error()[sel].max()) if sel.any() else math.nan

    def orientation_angle_error(self):
        """phi_d - phi wrapped to (-pi, pi] (rad); only for (x, y, phi) outputs."""
        if self.y.shape[1] < 3:
            raise ValueError("this run has no orientation output")
        return _wrap(self.y_desired[:, 2] - self.y[:, 2])

    def peak_torque(self):
        finite = self.tau[np.isfinite(self.tau)]
        return float(np.abs(finite).max()) if finite.size else math.nan

    def message(self):
        """Status and warnings as one line (empty when all is well)."""
        parts = ([] if self.ok else [self.status]) + list(self.warnings)
        return "; ".join(parts)

    def summary(self):
        text = (f"{self.status}; max |p_d - p| = {self.max_position_error():.3g} m, "
                f"peak |tau| = {self.peak_torque():.3g} N m, max cond(J) = {np.nanmax(self.cond):.3g}")
        return text + ("; " + "; ".join(self.warnings) if self.warnings else "")


def _cond(J):
    s = np.linalg.svd(J, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s[..., -1] > 0, s[..., 0] / s[..., -1], np.inf)


def cartesian_result(arm, sim, controller, label=""):
    """A :class:`CartesianResult` from a :func:`ctlib.simulate` run of ``controller``."""
    y = arm.fk(sim.q)
    y_d = np.asarray(controller.path(sim.t)[0], float)
    e = task_error(arm, sim.q, y_d, controller.orientation)
    cond = _cond(controller.model.jacobian(sim.q))
    status = sim.status
    if controller.singular_at is not None:
        status = (f"stopped at t = {controller.singular_at:.4g} s: singular Jacobian, J^-1 does "
                  "not exist -- use inverse='damped'")
    text = controller.warning_text() if controller.first_warning is not None else ""
    warns = [text.split("; singular")[0]] if text else []
    return CartesianResult(sim.t, sim.q, sim.qd, sim.tau, y, y_d, e, cond, status, warns,
                           compiled=False, label=label or controller.label)


# --------------------------------------------------------------------------
# The compiled kernel: the same laws in numba, generated once per arm
# --------------------------------------------------------------------------
_KERNEL = '''
OK, NOT_FINITE, OUT_OF_BOUND, PLANT_SINGULAR, JACOBIAN_SINGULAR = 0, 1, 2, 3, 4
CT, APPROX, PDG_T, PDG_I = 0, 1, 2, 3


@njit(cache=True)
def gauss_solve(A, b, W, x, tol):
    """Solve A x = b by elimination with partial pivoting.

    False when a pivot is below tol times the largest entry of A (A singular
    or too close to it to trust).
    """
    m = A.shape[0]
    scale = 0.0
    for i in range(m):
        x[i] = b[i]
        for j in range(m):
            W[i, j] = A[i, j]
            scale = max(scale, abs(A[i, j]))
    for k in range(m):
        piv = k
        big = abs(W[k, k])
        for i in range(k + 1, m):
            if abs(W[i, k]) > big:
                big = abs(W[i, k])
                piv = i
        if not big > 1e-300 + tol * scale:
            return False
        if piv != k:
            for j in range(m):
                tmp = W[k, j]
                W[k, j] = W[piv, j]
                W[piv, j] = tmp
            tmp = x[k]
            x[k] = x[piv]
            x[piv] = tmp
        for i in range(k + 1, m):
            f = W[i, k] / W[k, k]
            for j in range(k, m):
                W[i, j] -= f * W[k, j]
            x[i] -= f * x[k]
    for i in range(m - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, m):
            s -= W[i, j] * x[j]
        x[i] = s / W[i, i]
    return True


@njit(cache=True)
def condition(J):
    """2-norm condition number sigma_max / sigma_min of J."""
    if J.shape[0] == 2 and J.shape[1] == 2:       # closed form: s_max^2 / |det J|
        f2 = J[0, 0] ** 2 + J[0, 1] ** 2 + J[1, 0] ** 2 + J[1, 1] ** 2
        det = abs(J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0])
        if det == 0.0:
            return np.inf
        smax2 = 0.5 * (f2 + math.sqrt(max(f2 * f2 - 4.0 * det * det, 0.0)))
        return smax2 / det
    s = np.linalg.svd(J)[1]
    if s[s.shape[0] - 1] == 0.0:
        return np.inf
    return s[0] / s[s.shape[0] - 1]


@njit(cache=True)
def control(q, qd, j, ref, law, damped, lam, rcond_tol, ori, ori_sin, kp, kv, p_model, C_fix,
            yv, J, Jdq, e, ed, a, x, A, W, z, M, N, tau):
    """One evaluation of the Cartesian law at reference index j; False if J is singular."""
    n = q.shape[0]
    m = e.shape[0]
    fk(q, p_model, yv)
    jacobian(q, p_model, J)
    for i in range(m):
        e[i] = ref[j, 0, i] - yv[i]
        if i == ori:
            if ori_sin:
                e[i] = math.sin(e[i])
            else:
                e[i] = (e[i] + math.pi) % (2.0 * math.pi) - math.pi
        s = 0.0
        for k in range(n):
            s += J[i, k] * qd[k]
        ed[i] = ref[j, 1, i] - s
    if law == PDG_T or law == PDG_I:
        gravity(q, p_model, N)
        for i in range(m):
            a[i] = kv[i] * ed[i] + kp[i] * e[i]
        for i in range(n):
            if law == PDG_T:
                s = 0.0
                for k in range(m):
                    s += J[k, i] * a[k]
                tau[i] = s + N[i]
            else:
                tau[i] = a[i] + N[i]
        return True
    jdot_qdot(q, qd, p_model, Jdq)
    for i in range(m):
        a[i] = ref[j, 2, i] - Jdq[i] + kv[i] * ed[i] + kp[i] * e[i]
    if law == APPROX:
        for i in range(n):
            s = 0.0
            for k in range(m):
                s += C_fix[i, k] * a[k]
            x[i] = s
    elif damped:
        for i in range(m):
            for k in range(m):
                s = 0.0
                for l in range(n):
                    s += J[i, l] * J[k, l]
                A[i, k] = s + (lam * lam if i == k else 0.0)
        gauss_solve(A, a, W, z, 0.0)
        for i in range(n):
            s = 0.0
            for k in range(m):
                s += J[k, i] * z[k]
            x[i] = s
    else:
        if not gauss_solve(J, a, W, x, rcond_tol):
            return False
    mass_bias(q, qd, p_model, M, N)
    for i in range(n):
        s = N[i]
        for k in range(n):
            s += M[i, k] * x[k]
        tau[i] = s
    return True


@njit(cache=True)
def run(y0, n_steps, dt, ref, law, damped, lam, rcond_tol, ori, ori_sin, kp, kv, p_model,
        p_plant, C_fix, bound, X, TAU, Y, COND):
    """RK4 with the Cartesian law at every stage; returns (code, last step)."""
    n = y0.shape[0] // 2
    m = kp.shape[0]
    y = y0.copy()
    yv = np.empty(m)
    J = np.empty((m, n))
    Jdq = np.empty(m)
    e = np.empty(m)
    ed = np.empty(m)
    a = np.empty(m)
    x = np.empty(n)
    A = np.empty((m, m))
    W = np.empty((max(m, n), max(m, n)))
    z = np.empty(m)
    Mh = np.empty((n, n))
    Nh = np.empty(n)
    tau = np.empty(n)
    M = np.empty((n, n))
    Nw = np.empty(n)
    L = np.zeros((n, n))
    qdd = np.empty(n)
    k = np.empty((4, 2 * n))
    ys = np.empty(2 * n)
    fracs = (0.0, 0.5, 0.5, 1.0)
    for i in range(n_steps + 1):
        for s in range(4):
            if s == 0:
                for c in range(2 * n):
                    ys[c] = y[c]
            else:
                for c in range(2 * n):
                    ys[c] = y[c] + fracs[s] * dt * k[s - 1, c]
            q = ys[:n]
            qd = ys[n:]
            jr = 2 * i + (0 if s == 0 else (1 if s < 3 else 2))
            ok = control(q, qd, jr, ref, law, damped, lam, rcond_tol, ori, ori_sin, kp, kv,
                         p_model, C_fix, yv, J, Jdq, e, ed, a, x, A, W, z, Mh, Nh, tau)
            if s == 0:
                for c in range(2 * n):
                    X[i, c] = y[c]
                fk(q, p_plant, Y[i])
                COND[i] = condition(J)
                for c in range(n):
                    TAU[i, c] = tau[c] if ok else np.nan
            if not ok:
                return JACOBIAN_SINGULAR, i
            if s == 0 and i == n_steps:
                return OK, n_steps
            mass_bias(q, qd, p_plant, M, Nw)
            for c in range(n):
                Nw[c] = tau[c] - Nw[c]
            if not cholesky_solve(M, Nw, L, qdd):
                return PLANT_SINGULAR, i
            for c in range(n):
                k[s, c] = qd[c]
                k[s, n + c] = qdd[c]
        bad = False
        for c in range(2 * n):
            y[c] += dt / 6.0 * (k[0, c] + 2.0 * k[1, c] + 2.0 * k[2, c] + k[3, c])
            if not math.isfinite(y[c]):
                return NOT_FINITE, i
            if abs(y[c]) > bound:
                bad = True
        if bad:
            for c in range(2 * n):
                X[i + 1, c] = y[c]
            fk(y[:n], p_plant, Y[i + 1])
            return OUT_OF_BOUND, i + 1
    return OK, n_steps
'''

_KERNEL_STATUS = {1: "the state became infinite or NaN", 2: "the state exceeded the bound {bound:g}",
                  3: "the mass matrix stopped being positive definite",
                  4: "singular Jacobian, J^-1 does not exist -- use inverse='damped'"}

_kernels = {}


def _kernel(arm):
    """The compiled Cartesian loop for ``arm``'s structure (generated and cached on first use)."""
    from .codegen import cache_dir

    mod = arm._module
    if mod.__name__ in _kernels:
        return _kernels[mod.__name__]
    header = ("# Generated by ctlib.cartesian for: " + arm.name + "\n"
              "# Do not edit: delete this file to have it generated again.\n"
              "import math\nimport numpy as np\nfrom numba import njit\n"
              f"from {mod.__name__} import (mass_bias, gravity, fk, jacobian, jdot_qdot,\n"
              "                            cholesky_solve)\n")
    source = header + _KERNEL
    key = hashlib.sha256(source.encode()).hexdigest()[:16]
    folder = cache_dir()
    path = folder / f"cartesian_{key}.py"
    if not path.exists():
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        os.replace(tmp, path)
    name = f"ctlib_generated_cartesian_{key}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    _kernels[mod.__name__] = sys.modules[name]
    return sys.modules[name]


def _reference_table(path, n_steps, dt, m):
    t_half = np.arange(2 * n_steps + 1) * (dt / 2)
    parts = path(t_half)
    table = np.empty((t_half.size, 3, m))
    for k in range(3):
        table[:, k, :] = np.asarray(parts[k], float).reshape(t_half.size, m)
    if not np.all(np.isfinite(table)):
        raise ValueError("the Cartesian path is not finite everywhere on [0, t_final]")
    return table


def simulate_cartesian(arm, controller, t_final, dt=0.005, x0=None, compiled=True, bound=1e6):
    """Simulate ``arm`` (the plant) under a Cartesian controller.

    Parameters
    ----------
    arm : Arm
        The plant; ``controller.model`` may differ in its parameters
        (mismatch) but must have the same structure for the compiled path.
    controller : CartesianController
    t_final, dt : float
        Length of the run and RK4 step (s).
    x0 : array (2n,) or None
        Initial [q, q'].
    compiled : bool
        True: the compiled kernel (fast); False: :func:`ctlib.simulate` with
        the controller as a plain function (slow, the reference).

    Returns
    -------
    CartesianResult
        Never raises for singular Jacobians or divergence: ``status`` and
        ``warnings`` say what happened.
    """
    from .simulate import simulate

    n = arm.n
    x0 = np.zeros(2 * n) if x0 is None else np.asarray(x0, float).ravel()
    if x0.shape != (2 * n,):
        raise ValueError(f"x0 must be [q, qd] of length {2 * n}, got shape {x0.shape}")
    controller.reset()
    kern, note = None, ""
    if compiled and arm.same_structure(controller.model):
        try:
            kern = _kernel(arm)
        except (ImportError, AttributeError) as exc:     # the arm's generated code changed shape
            note = f"compiled Cartesian kernel unavailable ({exc}); ran the slow path"
    if kern is None:
        sim = simulate(arm, controller, None, t_final, dt=dt, x0=x0, bound=bound)
        res = cartesian_result(arm, sim, controller)
        if note:
            res.warnings.append(note)
        return res
    n_steps = int(round(t_final / dt))
    if n_steps < 1:
        raise ValueError(f"t_final = {t_final} s is shorter than one step dt = {dt} s")
    m = controller.m
    ref = _reference_table(controller.path, n_steps, dt, m)
    law = {"ct": 0, "approximate": 1}.get(controller.law,
                                          2 if controller.form == "transpose" else 3)
    X = np.full((n_steps + 1, 2 * n), np.nan)
    TAU = np.full((n_steps + 1, n), np.nan)
    Y = np.full((n_steps + 1, m), np.nan)
    COND = np.full(n_steps + 1, np.nan)
    ori = 2 if controller.task == "xyphi" else -1
    with np.errstate(all="ignore"):
        code, last = kern.run(x0.copy(), n_steps, float(dt), ref, law,
                              controller.inverse == "damped", float(controller.damping),
                              float(controller.rcond_tol), ori, controller.orientation == "sin",
                              controller.kp, controller.kv, controller.model.p,
                              np.ascontiguousarray(arm.p), np.ascontiguousarray(controller.C_fixed),
                              float(bound), X, TAU, Y, COND)
    keep = slice(0, last + 1)
    t = np.arange(last + 1) * dt
    y_d = ref[0:2 * last + 1:2, 0, :]
    status = "ok"
    if code == 4:
        status = f"stopped at t = {last * dt:.4g} s: " + _KERNEL_STATUS[4]
        controller.singular_at = last * dt
    elif code != 0:
        status = f"diverged at t = {last * dt:.4g} s: " + _KERNEL_STATUS[code].format(bound=bound)
    cond = COND[keep]
    finite = cond[np.isfinite(cond)]
    controller.max_condition = float(finite.max()) if finite.size else math.inf
    over = np.flatnonzero(~(cond <= controller.cond_warn))
    warns = []
    if over.size:
        i = int(over[0])
        controller.first_warning = (i * dt, float(cond[i]))
        warns.append(controller.warning_text().split("; singular")[0])
        if controller.warn:
            warnings.warn(SingularityWarning(warns[0]), stacklevel=2)
    q = X[keep, :n]
    e = task_error(controller.model, q, y_d, controller.orientation)
    return CartesianResult(t, q, X[keep, n:], TAU[keep], Y[keep], y_d, e, cond, status, warns,
                           compiled=True, label=controller.label)
