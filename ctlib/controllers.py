# ctlib/controllers.py - the computed-torque family of Table 4.4.1, and gain design
"""Controllers of Table 4.4.1 and Section 4.5, each written once as a plain law.

A controller (:class:`Controller`) is a *law*, a plain Python function that
reads like the book (the chapter's are in :mod:`ctlib.laws`),

.. code-block:: python

    def pd_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p):
        ...
        for i in range(n):
            a[i] = qdd_d[i] + p[n + i] * (qd_d[i] - qd[i]) + p[i] * (q_d[i] - q[i])
        return inverse_dynamics(q, qd, a, p[3 * n:])

together with its parameter vector ``p`` (gains, model parameters) and, for
laws with memory, a state ``z``.  The factories below build ``p`` for the
book's laws.  :func:`ctlib.simulate` compiles a law with numba on first use
(:mod:`ctlib.jit`), so a law a student writes runs as fast as these.
``controller.source()`` shows the code that runs.

With tracking error ``e = q_d - q`` (4.4.3) and ``v = Kv e' + Kp e + Ki eps``
(``eps' = e``, 4.4.34):

=============================  ===============================================
computed torque (PD, PID)      ``tau = M(q) (qdd_d + v) + N(q, qd)``   (4.4.14), (4.4.36)
approximate computed torque    ``tau = M_hat (qdd_d + v) + N_hat``      (4.4.43)
PD plus gravity                ``tau = v + G_hat(q)``                   (4.4.49)
independent joint PD / PID     ``tau = v``                              (4.4.51), Table 4.4.1
digital computed torque        ``tau_k = M(q_k)(qdd_d_k + v_k) + N(q_k, qd_k)``  (4.5.3)
Cartesian computed torque      ``tau = M J^-1 (yd'' - J' q' + v_y) + N``  (4.7.7), (4.7.10)
=============================  ===============================================

"Approximate" computed torque is the same law with a model (``M_hat``,
``N_hat``) that differs from the plant: pass an arm with other parameters,
e.g. ``arm.with_params(m2=1.0)`` while the plant carries a payload.  The
model's parameter values travel in ``p``, so a model that changes needs no
new compilation either.
"""
from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass, field

import numpy as np

from . import laws
from .jit import library_law

__all__ = ["Controller", "VelocityFilter", "computed_torque", "approximate_computed_torque",
           "cartesian_computed_torque",
           "pd_gravity", "independent_joint", "digital_computed_torque", "zero_torque",
           "critical_gains", "lq_gains", "lq_gains_riccati", "gains_array"]


@dataclass(frozen=True)
class VelocityFilter:
    """Joint velocities estimated from sampled positions (4.5.6)-(4.5.7).

    ``v_k = nu v_{k-1} + g (q_k - q_{k-1}) / Ts`` with ``g = 1`` as printed
    (DC gain 1/(1 - nu)) or ``g = 1 - nu`` when ``unit_gain`` (DC gain 1).
    ``error_filter=True`` uses a second filter of the same form on e_k for
    the velocity error, as Example 4.5-1b does; ``False`` uses
    ``e'_k = qd_d_k - v_k`` instead -- the variant the book says fails.
    ``initialise`` zeroes both estimates at k = 0 (otherwise the first
    difference is taken from q_{-1} = 0).  ``counts_per_rev`` quantises the
    measured positions like an encoder, to the nearest count
    (``ctlib.digital.quantise(q, counts_per_rev, "round")``; None: exact positions).
    """

    nu: float = 0.1
    unit_gain: bool = False
    error_filter: bool = True
    initialise: bool = True
    counts_per_rev: int | None = None

    def __post_init__(self):
        if not 0.0 <= self.nu < 1.0:
            raise ValueError(f"the filter pole nu must be in [0, 1), got {self.nu}")
        if self.counts_per_rev is not None and self.counts_per_rev < 1:
            raise ValueError(f"counts_per_rev must be a positive integer, got {self.counts_per_rev}")

    @property
    def quantum(self):
        """Encoder resolution in rad (0 for exact positions)."""
        return 0.0 if self.counts_per_rev is None else 2 * np.pi / self.counts_per_rev


@dataclass(frozen=True, eq=False)
class Controller:
    """A control law, its parameters and its state: what :func:`ctlib.simulate` runs.

    Parameters
    ----------
    law : callable
        ``tau = law(t, q, qd, q_d, qd_d, qdd_d, p)``, or with a state
        ``tau = law(t, q, qd, q_d, qd_d, qdd_d, p, z, dz)``.  ``q_d, qd_d,
        qdd_d`` are the reference (task-space y_d, y_d', y_d'' for a
        Cartesian law).  In continuous control ``z`` is the law's state at
        the current Runge-Kutta stage and the law writes dz/dt into ``dz``;
        in digital control (``digital=True``) the law runs once per sample
        and updates its memory ``z`` in place (``dz`` is unused).
    params : array_like
        The float vector ``p`` handed to the law (gains, model parameters).
    state : int or array_like
        Size of ``z`` (starting at zero) or its initial value.  By
        convention its first n entries are the integrals of the joint errors
        (what ``anti_windup`` freezes, and ``result.eps``).
    digital : bool
        The law is a digital controller: it must run with ``simulate(..., Ts=...)``.
    anti_windup : bool
        Stop a joint's integrator (``z[i]``) while its torque is limited.
    task_space : bool
        The reference is a task-space path (Cartesian control).
    model : Arm or None
        The arm the law believes in (for results and messages).
    name : str
    sample_period_slot : int or None
        Index of ``p`` that :func:`ctlib.simulate` sets to ``Ts``.
    options : dict
        Extra facts about the law (e.g. ``cond_warn`` for Cartesian laws).
    implementation : ctlib.jit.CompiledLaw or None
        The law already compiled (the laws of :mod:`ctlib.laws` are compiled
        by :func:`ctlib.jit.library_law`); None: :func:`ctlib.simulate`
        compiles ``law`` on first use.
    """

    law: object
    params: object = ()
    state: object = 0
    digital: bool = False
    anti_windup: bool = False
    task_space: bool = False
    model: object = None
    name: str = ""
    sample_period_slot: int | None = None
    options: dict = field(default_factory=dict)
    implementation: object = field(default=None, repr=False)

    def __post_init__(self):
        if not callable(self.law):
            raise TypeError(f"law must be a function, got {type(self.law).__name__}")
        p = np.array(self.params, dtype=float).ravel()
        if not np.all(np.isfinite(p)):
            raise ValueError(f"the parameters p of {self.label} must be finite, got {p}")
        object.__setattr__(self, "params", p)
        z0 = (np.zeros(int(self.state)) if np.ndim(self.state) == 0
              else np.array(self.state, dtype=float).ravel())
        object.__setattr__(self, "state", z0)
        if not self.name:
            object.__setattr__(self, "name", getattr(self.law, "__name__", "law"))

    @property
    def label(self):
        return self.name or getattr(self.law, "__name__", "law")

    @property
    def n_state(self):
        return self.state.size

    def bind(self, n):
        """This controller for an arm of ``n`` joints (scalar gains spread over the joints)."""
        rebuild = self.options.get("rebuild")
        return rebuild(n) if rebuild is not None else self

    def param_vector(self, Ts=None):
        """``p`` as the law receives it (with ``Ts`` written into its slot)."""
        p = self.params.copy()
        if self.sample_period_slot is not None and Ts is not None:
            p[self.sample_period_slot] = Ts
        return p

    def prepared(self, n_joints, n_ref, jit=True):
        """The law ready for the loop (:class:`ctlib.jit.CompiledLaw`), compiled if ``jit``."""
        from .jit import CompiledLaw, prepare

        if self.implementation is not None:
            impl = self.implementation
            return impl if jit else CompiledLaw(impl.func, None, impl.python, "jit=False")
        return prepare(self.law, n_joints, n_ref, self.params.size, self.n_state, jit=jit)

    def source(self):
        """The law's source code, as a student reads it."""
        return inspect.getsource(self.law)

    def torque(self, t, q, qd, ref, z=None, Ts=None):
        """Evaluate the law once in plain Python (continuous form).

        Parameters
        ----------
        t : float
        q, qd : arrays (n,)
        ref : (q_d, qd_d, qdd_d)
        z : array or None
            The law's state (default: its initial value).  For a digital
            law it is updated in place, as at a sample.
        """
        args = [np.ascontiguousarray(np.asarray(a, dtype=float)) for a in (q, qd, *ref)]
        law = self.prepared(args[0].size, args[2].size, jit=False)
        z = self.state.copy() if z is None else np.asarray(z, dtype=float)
        return law.python(float(t), *args, self.param_vector(Ts), z, np.zeros(z.size))


def _theta(model):
    return np.asarray(model.p, dtype=float)


def _check_model(model, who):
    from .arms import Arm

    if not isinstance(model, Arm):
        raise TypeError(f"{who} needs a model arm (ctlib.arms.Arm), got {type(model).__name__}")


def _pk(model_or_n, kp, kv, ki):
    n = model_or_n if isinstance(model_or_n, int) else model_or_n.n
    return [gains_array(kp, n, "kp"), gains_array(kv, n, "kv"), gains_array(ki, n, "ki")]


# --------------------------------------------------------------------------
# Factories: a law with its parameters
# --------------------------------------------------------------------------
def computed_torque(model, kp, kv, ki=0.0, anti_windup=False):
    """PD or PID computed-torque control (4.4.14), (4.4.36).

    ``model`` is the arm the controller believes in; when it is the plant
    itself the error obeys ``e'' + Kv e' + Kp e (+ Ki eps) = M^-1 tau_d``.

    Examples
    --------
    >>> import ctlib
    >>> arm = ctlib.arms.two_link_planar()
    >>> ctl = computed_torque(arm, 100.0, 20.0)
    >>> ctl.name
    'PD computed torque'
    >>> print(ctl.source().splitlines()[0].strip())
    def pd_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p):
    """
    _check_model(model, "computed torque")
    gains = _pk(model, kp, kv, ki)
    pid = bool(np.any(gains[2] != 0))
    law = laws.pid_computed_torque if pid else laws.pd_computed_torque
    return Controller(law, np.concatenate(gains + [_theta(model)]), state=model.n if pid else 0,
                      anti_windup=anti_windup, model=model,
                      name="PID computed torque" if pid else "PD computed torque",
                      implementation=library_law(law, model.structure))


def approximate_computed_torque(model_hat, kp, kv, ki=0.0):
    """Approximate computed torque (4.4.43) with M_hat, N_hat from ``model_hat``.

    Error system (4.4.44): ``e'' = u - Delta u + d`` with
    ``Delta = I - M^-1 M_hat`` and ``d = M^-1 tau_d + Delta qdd_d + delta``.
    """
    ctl = computed_torque(model_hat, kp, kv, ki)
    return dataclasses.replace(ctl, name="approximate computed torque")


def pd_gravity(model, kp, kv, ki=0.0):
    """PD-plus-gravity control (4.4.49): ``tau = Kv e' + Kp e (+ Ki eps) + G(q)``."""
    _check_model(model, "PD plus gravity")
    return Controller(laws.pd_plus_gravity,
                      np.concatenate(_pk(model, kp, kv, ki) + [_theta(model)]), state=model.n,
                      model=model, name="PD plus gravity",
                      implementation=library_law(laws.pd_plus_gravity, model.structure))


def independent_joint(kp, kv, ki=0.0, anti_windup=False):
    """Classical independent-joint PD or PID control (Table 4.4.1).

    Scalars apply to every joint; the number of joints comes from the
    longest of ``kp, kv, ki`` (give per-joint gains for more than one joint
    when the arm is not known here: ``simulate`` broadcasts a scalar set).
    """
    def build(n):
        return Controller(laws.independent_joint_pid, np.concatenate(_pk(n, kp, kv, ki)),
                          state=n, anti_windup=anti_windup, name=name,
                          implementation=library_law(laws.independent_joint_pid))

    size = max(np.size(kp), np.size(kv), np.size(ki))
    name = "classical PID" if np.any(np.asarray(ki, dtype=float) != 0) else "classical PD"
    ctl = build(size)
    if size == 1:                      # scalar gains: sized for the arm by simulate
        ctl.options["rebuild"] = build
    return ctl


def zero_torque():
    """No control at all (tau = 0): free motion of the arm."""
    return Controller(laws.no_torque, [], name="zero torque",
                      implementation=library_law(laws.no_torque))


def cartesian_computed_torque(model, kp, kv, ki=0.0, damping=0.0):
    """Cartesian computed torque (4.7.7)-(4.7.10) on the end-effector output y = h(q).

    ``tau = M J^-1 (y_d'' - J' q' + Kv e_y' + Kp e_y (+ Ki eps)) + N`` with
    ``e_y = y_d - y``.  The reference given to :func:`ctlib.simulate` is then a
    *task-space* path (e.g. :func:`ctlib.paths.circle`), and the result's
    ``e`` is the Cartesian error.  The model's task must be square: ``xy``
    for two joints, ``xyphi`` for three planar joints.  ``damping`` > 0 uses
    the damped least-squares inverse ``J^T (J J^T + damping^2 I)^-1`` near
    singular configurations.  (:mod:`ctlib.cartesian` has the family.)
    """
    from . import cartesian

    return cartesian.cartesian_law_controller(model, "ct", kp, kv, ki=ki, damping=damping)


def digital_computed_torque(model, kp, kv, velocity_filter=None, ki=0.0, inner_every=1,
                            anti_windup=False):
    """Digital PD computed torque (4.5.3), run every ``Ts`` by :func:`ctlib.simulate`.

    ``tau_k = M(q_k)(qdd_d_k + Kv e'_k + Kp e_k) + N(q_k, v_k)`` held
    constant over each sample period (zero-order hold).  ``v_k`` is the
    measured velocity, or its estimate when ``velocity_filter`` is given
    (Example 4.5-1b); the estimate also feeds N.  ``inner_every > 1``
    updates M and N only every that many samples (multirate).  The
    integrator (``ki``) is eps_k = eps_{k-1} + Ts e_k; ``anti_windup`` stops
    it for a joint whose torque is saturated.
    """
    _check_model(model, "digital computed torque")
    if int(inner_every) < 1:
        raise ValueError(f"inner_every must be >= 1, got {inner_every}")
    n = model.n
    vf = velocity_filter
    if vf is not None and not isinstance(vf, VelocityFilter):
        raise TypeError("velocity_filter must be None or a ctlib.controllers.VelocityFilter(nu, ...), "
                        f"got {vf!r}")
    velocity = 0.0 if vf is None else (1.0 if vf.error_filter else 2.0)
    settings = [0.0,                                         # Ts, set by simulate
                vf.nu if vf else 0.0, (1.0 - vf.nu) if vf and vf.unit_gain else 1.0, velocity,
                vf.quantum if vf else 0.0, 1.0 if (vf is None or vf.initialise) else 0.0,
                float(int(inner_every))]
    p = np.concatenate(_pk(model, kp, kv, ki) + [settings, _theta(model)])
    return Controller(laws.digital_computed_torque, p, state=5 * n + 1 + n * n + n, digital=True,
                      anti_windup=anti_windup, model=model, name="digital computed torque",
                      sample_period_slot=3 * n,
                      implementation=library_law(laws.digital_computed_torque, model.structure))


# --------------------------------------------------------------------------
# Gains
# --------------------------------------------------------------------------
def gains_array(value, n, name="gain"):
    """Broadcast a scalar or per-joint gain to a float vector of length n.

    A diagonal n x n matrix gives its diagonal.  ``name`` is the argument's
    name, used in the messages of the ValueError raised for anything else
    (non-numbers, wrong sizes, full matrices, NaN or inf).
    """
    arr = _float_array(value, name)
    if arr.ndim == 2 and arr.shape == (n, n):
        if np.count_nonzero(arr - np.diag(np.diag(arr))):
            raise ValueError(f"{name} must be diagonal here (got a full {n}x{n} matrix); "
                             "coupled gains are not supported by the simulator")
        arr = np.diag(arr)
    try:
        out = np.broadcast_to(arr, (n,)).astype(float)
    except ValueError:
        raise ValueError(f"{name} must be a scalar or have {n} entries, got shape {arr.shape}") from None
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite, got {out}")
    return out


def _float_array(value, name):
    """``value`` as a float array; a ValueError naming ``name`` if it holds no numbers."""
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or an array of numbers, got {value!r}") from None


def critical_gains(omega_n, zeta=1.0):
    """PD gains for natural frequency ``omega_n`` and damping ``zeta`` (4.4.21).

    ``kp = omega_n^2``, ``kv = 2 zeta omega_n``; critical damping (zeta = 1)
    gives (4.4.22), ``kv = 2 sqrt(kp)``.  Works on scalars and arrays.

    Raises
    ------
    ValueError
        Unless ``omega_n`` is finite and > 0 (rad/s) and ``zeta`` finite and >= 0.
    """
    omega_n, zeta = _float_array(omega_n, "omega_n"), _float_array(zeta, "zeta")
    if not np.all(np.isfinite(omega_n) & (omega_n > 0)):
        raise ValueError(f"omega_n must be a finite positive frequency in rad/s, got {omega_n}")
    if not np.all(np.isfinite(zeta) & (zeta >= 0)):
        raise ValueError(f"zeta must be a finite damping ratio >= 0, got {zeta}")
    try:
        kp, kv = np.broadcast_arrays(omega_n**2, 2.0 * zeta * omega_n)
    except ValueError:
        raise ValueError(f"omega_n and zeta have different sizes: {omega_n.shape} and {zeta.shape}") from None
    return (float(kp), float(kv)) if kp.ndim == 0 else (kp.copy(), kv.copy())


def _weights(Qp, Qv, R):
    """The three LQ weights as finite float arrays, each a scalar, a vector or a square matrix."""
    weights = {"Qp": Qp, "Qv": Qv, "R": R}
    for name, x in weights.items():
        x = weights[name] = _float_array(x, name)
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name} must be finite, got {x}")
        if x.ndim > 2 or (x.ndim == 2 and x.shape[0] != x.shape[1]):
            raise ValueError(f"{name} must be a scalar, a per-joint sequence or a square matrix, "
                             f"got shape {x.shape}")
    return weights


def _is_diagonal(x):
    return x.ndim < 2 or not np.count_nonzero(x - np.diag(np.diag(x)))


def lq_gains(Qp, Qv, R):
    """Closed-form LQ outer-loop PD gains (4.6.15) for diagonal weights.

    ``Kp = sqrt(Qp / R)``, ``Kv = sqrt(2 Kp + Qv / R)``, element by element.
    Each weight is a scalar, a per-joint sequence or a diagonal matrix such
    as ``np.diag([...])`` (its diagonal is used); the gains are floats, or
    per-joint arrays.

    When a weight is a full (coupled) symmetric matrix there is no closed
    form: the weights go to :func:`lq_gains_riccati` (a scalar as a multiple
    of I, a sequence as a diagonal) and the gains are n x n *matrices*.

    Raises
    ------
    ValueError
        For NaN or inf weights, R <= 0, Qp or Qv < 0, mismatched sizes, or a
        non-symmetric matrix; the message names the weight.
    """
    w = _weights(Qp, Qv, R)
    if not all(_is_diagonal(x) for x in w.values()):
        return lq_gains_riccati(w["Qp"], w["Qv"], w["R"])
    Qp, Qv, R = (np.diag(x) if x.ndim == 2 else x for x in w.values())
    if np.any(R <= 0):
        raise ValueError(f"R must be positive, got {R}")
    for name, x in (("Qp", Qp), ("Qv", Qv)):
        if np.any(x < 0):
            raise ValueError(f"{name} must be >= 0, got {x}")
    try:
        np.broadcast_shapes(Qp.shape, Qv.shape, R.shape)
    except ValueError:
        raise ValueError(f"Qp, Qv and R must have one entry per joint (or one for all), got "
                         f"{Qp.size}, {Qv.size} and {R.size} entries") from None
    kp = np.sqrt(Qp / R)
    kv = np.sqrt(2.0 * kp + Qv / R)
    return (float(kp), float(kv)) if kp.ndim == 0 else (kp, kv)


def lq_gains_riccati(Qp, Qv, R):
    """LQ gains of the double-integrator error system (4.6.11) from the Riccati equation.

    Solves (4.6.6) with ``A = [[0, I], [0, 0]]``, ``B = [[0], [I]]``,
    ``Q = blockdiag(Qp, Qv)`` and returns ``(Kp, Kv)`` as n x n matrices,
    ``K = R^-1 B^T P = [Kp Kv]`` (4.6.5).  Full (coupled) weights allowed; a
    scalar weight means that multiple of I, a sequence that diagonal.

    Raises
    ------
    ValueError
        Unless Qp and Qv are symmetric positive semidefinite and R symmetric
        positive definite (all finite, all n x n); the message names the weight.
        Also when the Riccati equation has no finite solution.
    """
    from scipy.linalg import solve_continuous_are

    w = _weights(Qp, Qv, R)
    sizes = {name: x.shape[0] for name, x in w.items() if x.ndim}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"Qp, Qv and R must all be n x n (or scalars), got sizes {sizes}")
    n = next(iter(sizes.values()), 1)
    for name, x in w.items():
        W = w[name] = x * np.eye(n) if x.ndim == 0 else np.diag(x) if x.ndim == 1 else x
        scale = max(1.0, np.abs(W).max())
        if not np.allclose(W, W.T, rtol=0.0, atol=1e-12 * scale):
            raise ValueError(f"{name} must be symmetric, got {W.tolist()}")
        low = np.linalg.eigvalsh(W).min()
        if name == "R" and low <= 1e-12 * scale:
            raise ValueError(f"R must be positive definite, its smallest eigenvalue is {low:g}")
        if name != "R" and low < -1e-12 * scale:
            raise ValueError(f"{name} must be positive semidefinite, its smallest eigenvalue "
                             f"is {low:g}")
    Qp, Qv, R = w.values()
    A = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, n)), np.zeros((n, n))]])
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    Q = np.block([[Qp, np.zeros((n, n))], [np.zeros((n, n)), Qv]])
    try:
        P = solve_continuous_are(A, B, Q, R)
    except np.linalg.LinAlgError as exc:           # e.g. a position direction weighted nowhere
        raise ValueError(f"the Riccati equation (4.6.6) has no finite solution for these weights "
                         f"({exc}); weight every joint in Qp") from None
    K = np.linalg.solve(R, B.T @ P)
    return K[:, :n], K[:, n:]
