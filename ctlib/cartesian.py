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

Each law is written once per arm structure as a plain function
``tau = law(t, q, qd, y_d, yd_d, ydd_d, p, eps, deps)`` (``Controller.source()``
shows it) and wrapped in a :class:`ctlib.controllers.Controller` that holds
its Cartesian path ``y_d(t)``.  :func:`simulate_cartesian` runs it through the
one simulation loop of :func:`ctlib.simulate`, compiled with numba (or as
plain Python with ``compiled=False``; both agree to round-off,
``tests/test_cartesian.py``), and returns a :class:`ctlib.SimulationResult`
with the hand output ``y``, ``cond`` and ``warnings``.  Notebook 4.7 writes
the same laws in front of the student and checks them against these.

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

import math
import warnings

import numpy as np

from .kinematics import orientation_error, rotation_about

__all__ = ["SingularityWarning", "StackedPath", "cartesian_law_controller",
           "cartesian_computed_torque", "approximate_cartesian_computed_torque",
           "cartesian_pd_gravity", "stack_paths", "cartesian_image", "task_error",
           "simulate_cartesian", "condition_numbers", "cartesian_outputs", "reach_message", "LAWS"]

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
# The laws (4.7.10), (4.7.11), (4.7.13), written once for each arm structure
# --------------------------------------------------------------------------
#: How a law treats the third output of an (x, y, phi) task (see ctlib.laws.task_error).
_ORIENTATION = {"none": 0.0, "sin": 1.0, "angle": 2.0}


# --------------------------------------------------------------------------
# Controllers
# --------------------------------------------------------------------------
def condition_numbers(model, q):
    """cond(J(q)) = sigma_max / sigma_min at each row of q (inf where J is singular)."""
    s = np.linalg.svd(model.jacobian(q), compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s[..., -1] > 0, s[..., 0] / s[..., -1], np.inf)


def cartesian_outputs(model, cond_warn, warn=True, orientation=None):
    """What a Cartesian run adds to its result: y, y', cond(J), the task error, warnings.

    Returns ``finish(res, plant)``, for ``Controller(..., options={"finish": finish})``:
    it sets ``res.y = h(q)``, ``res.yd = J(q) q'``, ``res.cond`` (cond J along the
    run, with ``model``'s J), ``res.task_error`` (for an (x, y, phi) output, with
    ``orientation`` "sin" or "angle", (4.7.19)) and a warning the first time
    cond J exceeds ``cond_warn``.
    """
    def finish(res, plant):
        res.y = plant.fk(res.q)
        res.yd = np.einsum("kij,kj->ki", plant.jacobian(res.q), res.qd)
        res.cond = condition_numbers(model, res.q)
        if orientation in ("sin", "angle") and res.y.shape[1] == 3:
            res.task_error = task_error(model, res.q, res.q_desired, orientation)
        over = np.flatnonzero(~(res.cond <= cond_warn))
        if over.size:
            i = int(over[0])
            finite = res.cond[np.isfinite(res.cond)]
            largest = float(finite.max()) if finite.size else math.inf
            text = (f"J nearly singular: cond(J) = {res.cond[i]:.3g} > {cond_warn:g} at "
                    f"t = {res.t[i]:.3g} s (largest {max(largest, res.cond[i]):.3g})")
            res.warnings.append(text)
            if warn:
                warnings.warn(SingularityWarning(text), stacklevel=3)
    return finish


def cartesian_law_controller(model, law, kp, kv, ki=0.0, damping=0.0, orientation="sin",
                             form="transpose", q_frozen=None, cond_warn=100.0, warn=False,
                             path=None):
    """A :class:`ctlib.controllers.Controller` for one of the laws of Section 4.7.

    Parameters
    ----------
    model : Arm
        The arm the controller believes in (planar task ``xy`` or ``xyphi``).
    law : {"ct", "approximate", "pd_gravity"}
        (4.7.10), (4.7.11) or (4.7.13).
    kp, kv, ki : float or (m,)
        Cartesian gains, one per output coordinate (``ki``: (4.7.10) only).
    damping : float
        (4.7.10): lambda of the damped least-squares inverse (0: J^-1).
    orientation : {"sin", "angle"}
        The orientation error of ``xyphi`` outputs (see :func:`task_error`).
    form : {"transpose", "identity"}
        (4.7.13): ``J^T (Kv e' + Kp e) + G`` or, as printed, ``Kv e' + Kp e + G``.
    q_frozen : array (n,)
        (4.7.11): where J is inverted once.
    cond_warn : float
        The result records a warning when cond(J) exceeds this.
    warn : bool
        Also issue a :class:`SingularityWarning`.
    path : callable or None
        The task-space path this controller is meant for (used by
        :func:`simulate_cartesian`).
    """
    from . import laws
    from .controllers import Controller, gains_array
    from .jit import library_law

    if law not in LAWS:
        raise ValueError(f"law must be one of {tuple(LAWS)}, not {law!r}")
    task = _task(model)
    m = model.jacobian(np.zeros(model.n)).shape[0]
    if task == "xy" and model.n != 2 or m != model.n:
        raise ValueError("Cartesian computed torque needs a square task: y = (x, y) for two "
                         "joints or (x, y, phi) for three planar joints")
    if path is not None and getattr(path, "n", m) != m:
        raise ValueError(f"the path has {path.n} coordinates but the arm's output has {m}")
    kp, kv, ki = (gains_array(g, m, name) for g, name in ((kp, "kp"), (kv, "kv"), (ki, "ki")))
    if not damping >= 0:
        raise ValueError(f"damping must be >= 0, got {damping!r}")
    if orientation not in ("sin", "angle"):
        raise ValueError(f'orientation must be "sin" or "angle", not {orientation!r}')
    if form not in ("transpose", "identity"):
        raise ValueError(f'form must be "transpose" or "identity", not {form!r}')
    ori = _ORIENTATION[orientation] if task == "xyphi" else 0.0
    theta = np.asarray(model.p, float)
    if law == "ct":
        fn, p = laws.cartesian_computed_torque, [kp, kv, ki, [damping, ori], theta]
        extra = ", J^-1" if damping == 0 else f", damped (lambda = {damping:g})"
    elif law == "approximate":
        if q_frozen is None:
            raise ValueError("approximate Cartesian CT needs q_frozen, the configuration "
                             "where J is inverted once")
        J0 = model.jacobian(np.asarray(q_frozen, float))
        if np.linalg.cond(J0) > 1e12:
            raise ValueError("J(q_frozen) must be invertible (q_frozen is singular)")
        fn, p = laws.approximate_cartesian_computed_torque, [kp, kv, np.linalg.inv(J0).ravel(),
                                                             [ori], theta]
        extra = ""
    else:
        fn, p = laws.cartesian_pd_gravity, [kp, kv, [form == "transpose", ori], theta]
        extra = ", J^T" if form == "transpose" else ", C_hat = I as printed"
    finish = cartesian_outputs(model, cond_warn, warn, orientation)
    return Controller(fn, np.concatenate([np.asarray(x, float).ravel() for x in p]),
                      state=m, task_space=True, model=model,
                      name=f"{LAWS[law][1]} {LAWS[law][0]}{extra}",
                      options={"finish": finish, "path": path, "cond_warn": cond_warn,
                               "on_linalg_error": " (singular Jacobian: J^-1 does not exist; "
                                                  "use damping > 0)"},
                      implementation=library_law(fn, model.structure))


def cartesian_computed_torque(model, path, kp, kv, inverse="exact", damping=0.05,
                              orientation="sin", cond_warn=100.0, warn=False):
    """Cartesian PD computed torque (4.7.10) for the task-space ``path``.

    ``tau = M J^-1 (y''_d - J' q' + Kv e'_y + Kp e_y) + N``; with the exact
    model the Cartesian error obeys ``e''_y + Kv e'_y + Kp e_y = 0``.
    ``inverse="damped"`` uses ``J^T (J J^T + damping^2 I)^-1`` in place of
    J^-1 (bounded near singularities, at the price of tracking error there).

    Examples
    --------
    >>> import ctlib
    >>> arm = ctlib.arms.two_link_planar(a1=2.0, a2=2.0)
    >>> ctl = cartesian_computed_torque(arm, ctlib.paths.circle((2.0, 1.0), 0.5), 100.0, 20.0)
    >>> ctl.torque(0.0, [0.3, 1.6], [0.0, 0.0], ctl.options["path"](0.0)).shape
    (2,)
    """
    if inverse not in ("exact", "damped"):
        raise ValueError(f'inverse must be "exact" or "damped", not {inverse!r}')
    if inverse == "damped" and not damping > 0:
        raise ValueError("a damped inverse needs damping > 0 (e.g. damping=0.05)")
    return cartesian_law_controller(model, "ct", kp, kv, damping=damping if inverse == "damped"
                                    else 0.0, orientation=orientation, cond_warn=cond_warn,
                                    warn=warn, path=path)


def approximate_cartesian_computed_torque(model_hat, path, kp, kv, q_frozen, orientation="sin",
                                          cond_warn=100.0):
    """Approximate Cartesian computed torque (4.7.11) with ``C_hat = M_hat(q) J(q_frozen)^-1``.

    The Jacobian is inverted once, at ``q_frozen`` (e.g. the middle of the
    path), instead of at every sample; ``N_hat`` comes from ``model_hat``.
    Its error system is derived in Problem 4.7-2.
    """
    return cartesian_law_controller(model_hat, "approximate", kp, kv, orientation=orientation,
                                    q_frozen=q_frozen, cond_warn=cond_warn, path=path)


def cartesian_pd_gravity(model, path, kp, kv, form="transpose", orientation="sin",
                         cond_warn=100.0):
    """Cartesian PD plus gravity (4.7.13).

    ``form="transpose"``: ``tau = J^T (Kv e'_y + Kp e_y) + G(q)`` (no J^-1
    anywhere: it also works at singular configurations).
    ``form="identity"``: ``tau = Kv e'_y + Kp e_y + G(q)``, the book's
    ``C_hat = I`` special case of (4.7.11).
    """
    return cartesian_law_controller(model, "pd_gravity", kp, kv, form=form,
                                    orientation=orientation, cond_warn=cond_warn, path=path)


def simulate_cartesian(arm, controller, t_final, dt=0.005, x0=None, compiled=True, bound=None):
    """:func:`ctlib.simulate` of a Cartesian controller along the path it was built for.

    ``compiled=False`` runs the same law and loop as plain Python.  Returns
    a :class:`ctlib.SimulationResult` with ``y``, ``cond`` and ``warnings``;
    it never raises for singular Jacobians or divergence (``status`` says).
    """
    from .simulate import simulate

    path = controller.options.get("path")
    if path is None:
        raise ValueError("this controller was built without a path: use ctlib.simulate(arm, "
                         "controller, path, ...)")
    return simulate(arm, controller, path, t_final, dt=dt, x0=x0, jit=compiled, bound=bound)
