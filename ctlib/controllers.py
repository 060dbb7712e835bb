# ctlib/controllers.py - the computed-torque family of Table 4.4.1, and gain design
"""Controllers of Table 4.4.1 and Section 4.5, and the choice of their gains.

Every controller here is a small, frozen description (which law, which
gains, which model) that :func:`ctlib.simulate` runs in compiled code.  Each
also has a :meth:`Controller.torque` method, the same law in plain numpy,
for reading, for notebooks and for the slower simulation path.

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
e.g. ``arm.with_params(m2=1.0)`` while the plant carries a payload.

A controller may also be a plain function ``tau = f(t, q, qd, ref)`` that a
student writes; :func:`ctlib.simulate` then takes a slower, pure-Python path.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Controller", "VelocityFilter", "computed_torque", "approximate_computed_torque",
           "cartesian_computed_torque",
           "pd_gravity", "independent_joint", "digital_computed_torque", "zero_torque",
           "critical_gains", "lq_gains", "lq_gains_riccati", "gains_array"]

KINDS = ("computed_torque", "pd_gravity", "independent_joint", "cartesian_computed_torque")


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
    measured positions like an encoder (None: exact positions).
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


@dataclass(frozen=True)
class Controller:
    """A controller of Table 4.4.1 (use the factory functions to build one).

    Attributes
    ----------
    kind : {"computed_torque", "pd_gravity", "independent_joint"}
    kp, kv, ki : float or sequence
        Gains (scalars apply to every joint).
    model : Arm or None
        The controller's model (M_hat, N_hat or G_hat); None for
        independent joint control.
    digital : bool
        True for controllers meant to run sampled (``simulate(..., Ts=...)``).
    velocity_filter : VelocityFilter or None
        Digital only: estimate velocities from positions.
    inner_every : int
        Digital only: update the inner loop's M_hat, N_hat every this many
        samples (multirate control, Section 4.5).
    anti_windup : bool
        Stop integrating a joint's error while its torque is saturated
        (conditional integration).
    damping : float
        Cartesian only: lambda of the damped least-squares inverse
        J^T (J J^T + lambda^2 I)^-1 used in place of J^-1 (0: exact inverse).
    """

    kind: str
    kp: object
    kv: object
    ki: object = 0.0
    model: object = None
    digital: bool = False
    velocity_filter: VelocityFilter | None = None
    inner_every: int = 1
    anti_windup: bool = False
    damping: float = 0.0
    name: str = field(default="", compare=False)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, not {self.kind!r}")
        if self.kind != "independent_joint" and self.model is None:
            raise ValueError(f"a {self.kind.replace('_', ' ')} controller needs a model arm")
        if int(self.inner_every) < 1:
            raise ValueError(f"inner_every must be >= 1, got {self.inner_every}")

    def gains(self, n):
        """(kp, kv, ki) as float vectors of length n (computed once per n)."""
        cache = self.__dict__.setdefault("_gains", {})
        if n not in cache:
            cache[n] = (gains_array(self.kp, n, "kp"), gains_array(self.kv, n, "kv"),
                        gains_array(self.ki, n, "ki"))
        return cache[n]

    @property
    def has_integrator(self):
        return bool(np.any(np.asarray(self.ki, dtype=float) != 0))

    def torque(self, t, q, qd, ref, eps=None):
        """The control law in plain numpy (continuous form).

        Parameters
        ----------
        t : float
        q, qd : arrays (n,)
            Measured joint positions and velocities.
        ref : tuple (q_d, qd_d, qdd_d)
        eps : array (n,) or None
            Integral of the tracking error (PID); None means zero.
        """
        q = np.asarray(q, float)
        n = q.shape[-1]
        kp, kv, ki = self.gains(n)
        q_d, qd_d, qdd_d = (np.asarray(r, float) for r in ref)
        e, ed = q_d - q, qd_d - np.asarray(qd, float)
        v = kv * ed + kp * e + (0.0 if eps is None else ki * eps)
        if self.kind == "cartesian_computed_torque":
            return self._cartesian_torque(q, np.asarray(qd, float), (q_d, qd_d, qdd_d), eps, kp, kv, ki)
        if self.kind == "computed_torque":
            return self.model.M(q) @ (qdd_d + v) + self.model.N(q, np.asarray(qd, float))
        if self.kind == "pd_gravity":
            return v + self.model.G(q)
        return v

    def _cartesian_torque(self, q, qd, ref, eps, kp, kv, ki):
        """(4.7.10) with ``ref`` the task-space reference (y_d, y_d', y_d'')."""
        model = self.model
        J = model.jacobian(q)
        e_y = ref[0] - model.fk(q)
        ed_y = ref[1] - J @ qd
        b = ref[2] - model.jdot_qdot(q, qd) + kv * ed_y + kp * e_y + (0.0 if eps is None else ki * eps)
        A = J @ J.T + self.damping**2 * np.eye(J.shape[0])
        x = J.T @ np.linalg.solve(A, b)
        return model.M(q) @ x + model.N(q, qd)


def computed_torque(model, kp, kv, ki=0.0, anti_windup=False):
    """PD or PID computed-torque control (4.4.14), (4.4.36).

    ``model`` is the arm the controller believes in; when it is the plant
    itself the error obeys ``e'' + Kv e' + Kp e (+ Ki eps) = M^-1 tau_d``.
    """
    return Controller("computed_torque", kp, kv, ki, model=model, anti_windup=anti_windup,
                      name="PID computed torque" if np.any(np.asarray(ki) != 0) else "PD computed torque")


def approximate_computed_torque(model_hat, kp, kv, ki=0.0):
    """Approximate computed torque (4.4.43) with M_hat, N_hat from ``model_hat``.

    Error system (4.4.44): ``e'' = u - Delta u + d`` with
    ``Delta = I - M^-1 M_hat`` and ``d = M^-1 tau_d + Delta qdd_d + delta``.
    """
    return Controller("computed_torque", kp, kv, ki, model=model_hat,
                      name="approximate computed torque")


def pd_gravity(model, kp, kv, ki=0.0):
    """PD-plus-gravity control (4.4.49): ``tau = Kv e' + Kp e + G(q)``."""
    return Controller("pd_gravity", kp, kv, ki, model=model, name="PD plus gravity")


def independent_joint(kp, kv, ki=0.0, anti_windup=False):
    """Classical independent-joint PD or PID control (Table 4.4.1)."""
    return Controller("independent_joint", kp, kv, ki, anti_windup=anti_windup,
                      name="classical PID" if np.any(np.asarray(ki) != 0) else "classical PD")


def cartesian_computed_torque(model, kp, kv, ki=0.0, damping=0.0):
    """Cartesian computed torque (4.7.7)-(4.7.10) on the end-effector output y = h(q).

    ``tau = M J^-1 (y_d'' - J' q' + Kv e_y' + Kp e_y) + N`` with
    ``e_y = y_d - y``.  The reference given to :func:`ctlib.simulate` is then a
    *task-space* path (e.g. :func:`ctlib.paths.circle`), and the result's
    ``e`` is the Cartesian error.  The model's task must be square: ``xy``
    for two joints, ``xyphi`` for three planar joints.  ``damping`` > 0 uses
    the damped least-squares inverse near singular configurations.
    """
    if damping < 0:
        raise ValueError(f"damping must be >= 0, got {damping}")
    return Controller("cartesian_computed_torque", kp, kv, ki, model=model,
                      damping=float(damping), name="Cartesian computed torque")


def zero_torque():
    """No control at all (tau = 0): free motion of the arm."""
    return Controller("independent_joint", 0.0, 0.0, name="zero torque")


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
    return Controller("computed_torque", kp, kv, ki, model=model, digital=True,
                      velocity_filter=velocity_filter, inner_every=int(inner_every),
                      anti_windup=anti_windup, name="digital computed torque")


# --------------------------------------------------------------------------
# Gains
# --------------------------------------------------------------------------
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
