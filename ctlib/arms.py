# ctlib/arms.py - the Arm object and the ready-made arms of the course
"""Robot arms with symbolic dynamics and compiled numeric functions.

An :class:`Arm` wraps a chain description (:mod:`ctlib.symbolic`), its
generated numeric code (:mod:`ctlib.codegen`) and numerical parameter
values.  Its methods take plain arrays, or batches with leading axes:

>>> import ctlib
>>> arm = ctlib.arms.two_link_planar()
>>> arm.M([0.0, 0.0]).round(3).tolist()
[[5.0, 2.0], [2.0, 1.0]]

The dynamics are those of Table 3.3.1 / (4.4.1):
``M(q) qdd + C(q, qd) qd + F_v qd + F_d sgn(qd) + G(q) + tau_d = tau``
with ``N = C qd + F + G``.

The ready-made arms below are described by a :class:`Recipe` (the function
that builds their sympy chain), so an arm whose code is cached loads without
importing sympy; sympy comes in when the chain is first needed
(``arm.chain``, ``arm.symbolic``, or generating the code the first time).
"""
from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import codegen

__all__ = ["Arm", "Recipe", "two_link_planar", "two_link_polar", "three_link_planar", "puma560"]


def _as_array(x, tail_ndim=1):
    return np.ascontiguousarray(np.asarray(x, dtype=float))


#: What a parameter must be, by name: (pattern, test, description).  Every
#: value must also be a finite number; other names need nothing more.
PARAMETER_RULES = (
    (r"m\d+", lambda x: x >= 0, "a mass >= 0 in kg"),
    (r"a\d+", lambda x: x > 0, "a positive link length in m"),
    (r"f[vd]\d+", lambda x: x >= 0, "a friction coefficient >= 0"),
    (r"g", lambda x: True, "a finite gravity constant in m/s^2"),
)


def _parameter_value(name, value, arm_name):
    """``value`` of parameter ``name`` as a float; ValueError if it is physically impossible."""
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"parameter {name} of {arm_name} must be a number, got {value!r}") from None
    for pattern, test, what in PARAMETER_RULES:
        if re.fullmatch(pattern, name):
            if not (math.isfinite(x) and test(x)):
                raise ValueError(f"{name} of {arm_name} must be {what}, got {x:g}")
            return x
    if not math.isfinite(x):
        raise ValueError(f"parameter {name} of {arm_name} must be a finite number, got {x:g}")
    return x


def _sympy():
    """sympy and :mod:`ctlib.symbolic`, imported when a chain is built or derived."""
    import sympy

    from . import symbolic
    return sympy, symbolic


@dataclass(frozen=True)
class Recipe:
    """A chain given by the function that builds it: ``build(**dict(args))``.

    Its :meth:`key` (for the cache of generated code, :func:`ctlib.codegen.load_module`)
    is the function's name, ``args`` and the text of this file, so it needs no
    sympy; an edit of this file regenerates the ready-made arms.
    """

    build: object
    args: tuple = ()

    def key(self):
        """A string that identifies the chain this recipe builds."""
        text = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
        return repr((self.build.__name__, self.args, text))

    def chain(self):
        """The :class:`ctlib.symbolic.Chain` (built with sympy)."""
        return self.build(**dict(self.args))


def _derive(chain):
    """:func:`ctlib.symbolic.derive` of a chain, or of the chain a :class:`Recipe` builds."""
    return _sympy()[1].derive(chain.chain() if isinstance(chain, Recipe) else chain)


class Arm:
    """A serial arm: symbolic model, compiled functions and parameter values.

    Parameters
    ----------
    chain : ctlib.symbolic.Chain or Recipe
        The chain, or a :class:`Recipe` that builds it on first use of :attr:`chain`.
    values : dict, optional
        Numerical values for the chain's parameter symbols, by name; missing
        ones are taken from ``chain.values``.  They are checked by name
        (:data:`PARAMETER_RULES`): masses ``m1, m2, ...`` >= 0, lengths
        ``a1, a2, ...`` > 0, friction ``fv*``, ``fd*`` >= 0, all finite.

    Raises
    ------
    ValueError
        For an unknown, missing, non-numeric or physically impossible value,
        naming the parameter and the value.
    """

    def __init__(self, chain, values=None, _module=None):
        if values is not None and not hasattr(values, "items"):
            raise ValueError(f"values must be a dict of parameter values by name, got {values!r}")
        self._chain = chain
        self._module = _module or codegen.load_module(chain, _derive)
        self.param_names = list(self._module.PARAMS)
        given = {str(k): v for k, v in (values or {}).items()}
        unknown = sorted(set(given) - set(self.param_names))
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown} for "
                             f"{self.name}; its parameters are {self.param_names}")
        merged = {} if isinstance(chain, Recipe) else {str(k): v for k, v in chain.values.items()}
        merged.update(given)
        checked = {k: _parameter_value(k, merged[k], self.name)
                   for k in self.param_names if k in merged}
        missing = [k for k in self.param_names if k not in merged]
        if missing:
            raise ValueError(f"no value given for parameter(s) {missing} of {self.name}")
        self.values = checked
        self.p = np.array([self.values[k] for k in self.param_names], dtype=float)
        self._dynamics = None
        self._jit = None

    # ------------------------------------------------------------------ info
    @property
    def n(self):
        """Number of joints."""
        return self._module.N_JOINTS

    @property
    def name(self):
        return self._module.ARM_NAME if isinstance(self._chain, Recipe) else self._chain.name

    @property
    def chain(self):
        """The :class:`ctlib.symbolic.Chain` (for a :class:`Recipe`, built on first use)."""
        if isinstance(self._chain, Recipe):
            self._chain = self._chain.chain()
        return self._chain

    def __repr__(self):
        vals = ", ".join(f"{k}={v:g}" for k, v in self.values.items())
        return f"<Arm {self.name!r}: {self.n} joints; {vals}>"

    @property
    def symbolic(self):
        """The sympy derivation (:class:`ctlib.symbolic.Dynamics`), derived on first use.

        ``arm.symbolic.closed_form("M")`` gives M(q) as one sympy matrix.
        """
        if self._dynamics is None:
            self._dynamics = _derive(self.chain)
        return self._dynamics

    def with_params(self, **changes):
        """A copy with some parameter values changed (same compiled code).

        Used for payload changes and model mismatch, e.g.
        ``arm.with_params(m2=2.0)`` or ``arm.with_params(fv1=0, fv2=0)``.
        The new values are checked as in :class:`Arm` (``m2=-1`` is refused).
        """
        unknown = set(changes) - set(self.param_names)
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)}; "
                             f"{self.name} has {self.param_names}")
        values = dict(self.values, **changes)
        return Arm(self._chain, values, _module=self._module)

    @property
    def jit(self):
        """The arm's dynamics as compiled functions that return arrays, for control laws.

        ``arm.jit.M(q)``, ``C(q, qd)``, ``G(q)``, ``F(qd)``, ``N(q, qd)``,
        ``fk(q)``, ``J(q)``, ``Jdot_qd(q, qd)`` and
        ``inverse_dynamics(q, qd, qdd)`` (= M qdd + N) use this arm's parameter
        values; each also takes a parameter vector as an optional last
        argument.  They can be called inside a law that
        :func:`ctlib.simulate` compiles, and from plain Python too:

        >>> import ctlib
        >>> arm = ctlib.arms.two_link_planar()
        >>> arm.jit.M(np.zeros(2)).tolist()
        [[5.0, 2.0], [2.0, 1.0]]
        """
        if self._jit is None:
            self._jit = codegen.load_jit_module(self._module, self.p)
        return self._jit

    @property
    def structure(self):
        """The generated module this arm runs on (shared by arms of the same structure)."""
        return self._module

    def same_structure(self, other):
        """True when ``other`` runs on the same generated code (any parameters)."""
        return isinstance(other, Arm) and other._module is self._module

    # ------------------------------------------------------- numeric helpers
    def _call(self, name, arrays, shape, p=None):
        """Evaluate generated function ``name`` on points or batches."""
        p = self.p if p is None else _as_array(p)
        arrays = [_as_array(a) for a in arrays]
        if p.ndim == 1 and all(a.shape == (self.n,) for a in arrays):   # one point: fast path
            out = np.zeros(shape)
            getattr(self._module, name)(*arrays, p, out)
            return out
        for a in arrays:
            if a.shape[-1:] != (self.n,):
                raise ValueError(f"expected arrays with last axis of length {self.n} "
                                 f"for {self.name}, got shape {a.shape}")
        batch = np.broadcast_shapes(*(a.shape[:-1] for a in arrays), p.shape[:-1])
        if batch == ():
            out = np.zeros(shape)
            getattr(self._module, name)(*arrays, p, out)
            return out
        flat = [np.ascontiguousarray(np.broadcast_to(a, batch + a.shape[-1:]).reshape(-1, a.shape[-1]))
                for a in arrays + [p]]
        out = np.zeros((flat[0].shape[0],) + shape)
        getattr(self._module, name + "_batch")(*flat, out)
        return out.reshape(batch + shape)

    def M(self, q, p=None):
        """Inertia matrix M(q) (symmetric positive definite, Table 3.3.1)."""
        return self._call("mass_matrix", [q], (self.n, self.n), p)

    def C(self, q, qd, p=None):
        """Coriolis/centripetal matrix from Christoffel symbols: V = C(q, qd) qd."""
        return self._call("coriolis_matrix", [q, qd], (self.n, self.n), p)

    def G(self, q, p=None):
        """Gravity vector G(q)."""
        return self._call("gravity", [q], (self.n,), p)

    def F(self, qd, p=None):
        """Friction F_v qd + F_d sgn(qd)."""
        return self._call("friction", [qd], (self.n,), p)

    def N(self, q, qd, p=None):
        """Nonlinear terms N(q, qd) = C qd + F + G (4.4.2)."""
        return self._call("bias", [q, qd], (self.n,), p)

    def potential_energy(self, q, p=None):
        return self._call("potential_energy", [q], (1,), p)[..., 0]

    def kinetic_energy(self, q, qd, p=None):
        """1/2 qd^T M(q) qd."""
        qd = _as_array(qd)
        return 0.5 * np.einsum("...i,...ij,...j->...", qd, self.M(q, p), qd)

    def energy(self, q, qd, p=None):
        """Total energy K + P (conserved with tau = 0 and no friction)."""
        return self.kinetic_energy(q, qd, p) + self.potential_energy(q, p)

    def fk(self, q, p=None):
        """End-effector output: (x, y), (x, y, phi) or the 4x4 arm T matrix."""
        return self._call("fk", [q], tuple(self._module.FK_SHAPE) if self._module.FK_SHAPE[1] > 1
                          else (self._module.FK_SHAPE[0],), p)

    def jacobian(self, q, p=None):
        """Jacobian of the end-effector output (4.7.6): y' = J(q) q'."""
        return self._call("jacobian", [q], (self._module.TASK_DIM, self.n), p)

    def jdot_qdot(self, q, qd, p=None):
        """The term J'(q, q') q' of y'' = J q'' + J' q' (4.7.7)."""
        return self._call("jdot_qdot", [q, qd], (self._module.TASK_DIM,), p)

    def forward_dynamics(self, q, qd, tau, tau_d=None, p=None):
        """Joint accelerations from M(q) qdd = tau - N(q, qd) - tau_d (4.3.5).

        Solved by a Cholesky factorisation of M, never an explicit inverse.
        """
        tau_d = np.zeros(self.n) if tau_d is None else tau_d
        q, qd, tau, tau_d = (_as_array(a) for a in (q, qd, tau, tau_d))
        p = self.p if p is None else _as_array(p)
        if p.ndim == 1 and q.shape == qd.shape == tau.shape == tau_d.shape == (self.n,):
            out = np.zeros((1, self.n))
            self._module.forward_dynamics_batch(q[None], qd[None], tau[None], tau_d[None],
                                                p[None], out)
            if np.isnan(out).any():
                raise np.linalg.LinAlgError("the mass matrix is not positive definite at the given q")
            return out[0]
        batch = np.broadcast_shapes(q.shape[:-1], qd.shape[:-1], tau.shape[:-1],
                                    tau_d.shape[:-1], p.shape[:-1])
        flat = [np.ascontiguousarray(np.broadcast_to(a, batch + a.shape[-1:]).reshape(-1, a.shape[-1]))
                for a in (q, qd, tau, tau_d, p)]
        out = np.zeros((flat[0].shape[0], self.n))
        self._module.forward_dynamics_batch(*flat, out)
        if np.isnan(out).any():
            raise np.linalg.LinAlgError("the mass matrix is not positive definite at the given q")
        return out.reshape(batch + (self.n,))

    def inverse_dynamics(self, q, qd, qdd, p=None):
        """Torque tau = M(q) qdd + N(q, qd): the exact inverse of forward_dynamics."""
        q, qd, qdd = (_as_array(a) for a in (q, qd, qdd))
        p = self.p if p is None else _as_array(p)
        batch = np.broadcast_shapes(q.shape[:-1], qd.shape[:-1], qdd.shape[:-1], p.shape[:-1])
        flat = [np.ascontiguousarray(np.broadcast_to(a, batch + a.shape[-1:]).reshape(-1, a.shape[-1]))
                for a in (q, qd, qdd, p)]
        out = np.zeros((flat[0].shape[0], self.n))
        self._module.inverse_dynamics_batch(*flat, out)
        return out.reshape(batch + (self.n,))


# --------------------------------------------------------------------------
# Ready-made arms
# --------------------------------------------------------------------------
def _friction_symbols(links, n):
    sp, symbolic = _sympy()
    fv = sp.symbols(f"fv1:{n + 1}", real=True)
    fd = sp.symbols(f"fd1:{n + 1}", real=True)
    return tuple(symbolic.Link(**{**lk.__dict__, "viscous": v, "coulomb": d})
                 for lk, v, d in zip(links, fv, fd))


def _per_joint(value, n, name):
    """A friction coefficient for each of n joints, from a scalar or n values."""
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        arr = np.empty(0)
    if arr.size not in (1, n):
        raise ValueError(f"{name} must be one number or {n} numbers (one per joint), got {value!r}")
    return np.broadcast_to(arr, (n,))


def _values(n, given):
    vals = {f"fv{i}": 0.0 for i in range(1, n + 1)}
    vals.update({f"fd{i}": 0.0 for i in range(1, n + 1)})
    vals.update(given)
    return vals


def two_link_planar(m1=1.0, m2=1.0, a1=1.0, a2=1.0, g=9.8, fv=0.0, fd=0.0):
    """The two-link planar elbow arm of Figure 4.2.1 and Example 4.4-1.

    Point masses m1, m2 at the distal ends of links of lengths a1, a2;
    theta1 from the horizontal x axis, theta2 relative to link 1; gravity
    along -y.  Its dynamics, derived here, equal the closed form printed in
    Example 4.4-1 (where our copy, an OCR scan, reads ``sin(theta2_dot)`` for
    ``sin(theta2)``).  ``fv``, ``fd``: viscous and Coulomb friction of both
    joints (scalars or pairs), zero by default.
    """
    fv, fd = _per_joint(fv, 2, "fv"), _per_joint(fd, 2, "fd")
    return Arm(Recipe(_two_link_planar_chain), _values(2, dict(m1=m1, m2=m2, a1=a1, a2=a2, g=g, fv1=fv[0], fv2=fv[1],
                                      fd1=fd[0], fd2=fd[1])))


def _two_link_planar_chain():
    sp, symbolic = _sympy()
    m1s, m2s, a1s, a2s = sp.symbols("m1 m2 a1 a2", positive=True)
    chain = symbolic.planar_chain([a1s, a2s], [m1s, m2s], name="two-link planar elbow arm")
    return symbolic.Chain(_friction_symbols(chain.links, 2), chain.gravity, chain.task, chain.name)


def two_link_polar(m1=1.0, m2=1.0, g=9.8, fv=0.0, fd=0.0):
    """The two-link polar arm (Example 3.2.1; Problem 4.4-13).

    Joint 1 is a revolute angle theta in the vertical x-y plane, measured
    from x; joint 2 is the prismatic extension r along the arm, so q =
    (theta, r).  Our model: both masses are point masses at the arm's end,
    at radius r, which gives M = diag((m1 + m2) r^2, m1 + m2).  In DH form
    link 1 turns frame 0 so that its z axis points along the arm
    (theta offset pi/2, alpha = pi/2) and link 2 slides along that axis.
    """
    fv, fd = _per_joint(fv, 2, "fv"), _per_joint(fd, 2, "fd")
    return Arm(Recipe(_two_link_polar_chain), _values(2, dict(m1=m1, m2=m2, g=g, fv1=fv[0], fv2=fv[1],
                                                             fd1=fd[0], fd2=fd[1])))


def _two_link_polar_chain():
    sp, symbolic = _sympy()
    m1s, m2s = sp.symbols("m1 m2", positive=True)
    g_s = sp.Symbol("g", positive=True)
    links = (symbolic.Link("revolute", theta=sp.pi / 2, alpha=sp.pi / 2, mass=0),
             symbolic.Link("prismatic", mass=m1s + m2s))
    return symbolic.Chain(_friction_symbols(links, 2), gravity=(0, -g_s, 0), task="xy",
                          name="two-link polar arm")


def three_link_planar(m=(1.0, 1.0, 1.0), a=(1.0, 1.0, 0.5), g=9.8, mass_model="point",
                      task="xyphi"):
    """A three-link planar arm (revolute joints, gravity along -y).

    Used in Section 4.7 to control position *and* orientation (x, y, phi),
    with phi = theta1 + theta2 + theta3 the angle of the last link.
    ``mass_model="rod"`` gives uniform links instead of point masses.
    """
    vals = {f"m{i + 1}": v for i, v in enumerate(m)}
    vals.update({f"a{i + 1}": v for i, v in enumerate(a)})
    recipe = Recipe(_three_link_planar_chain, (("mass_model", mass_model), ("task", task)))
    return Arm(recipe, _values(3, dict(vals, g=g)))


def _three_link_planar_chain(mass_model, task):
    sp, symbolic = _sympy()
    ms = sp.symbols("m1:4", positive=True)
    as_ = sp.symbols("a1:4", positive=True)
    chain = symbolic.planar_chain(as_, ms, mass_model=mass_model, task=task,
                                  name=f"three-link planar arm ({mass_model} masses)")
    return symbolic.Chain(_friction_symbols(chain.links, 3), chain.gravity, chain.task, chain.name)


#: PUMA 560 standard DH table and link inertias (SI units), as published by
#: Armstrong, Khatib & Burdick (1986), "The explicit dynamic model and
#: inertial parameters of the PUMA 560 arm", and collected by Corke &
#: Armstrong-Helouvry (1994), "A search for consensus among model parameters
#: reported for the PUMA 560 robot" (the values of Corke's Robotics Toolbox
#: model ``mdl_puma560``).  Rows: a, alpha, d, mass, centre of mass in the
#: link frame, principal inertias (Ixx, Iyy, Izz) about the centre of mass.
PUMA560_TABLE = (
    (0.0, "pi/2", 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.35, 0.0)),
    (0.4318, "0", 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539)),
    (0.0203, "-pi/2", 0.15005, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125)),
    (0.0, "pi/2", 0.4318, 0.82, (0.0, 0.019, 0.0), (1.8e-3, 1.3e-3, 1.8e-3)),
    (0.0, "-pi/2", 0.0, 0.34, (0.0, 0.0, 0.0), (0.3e-3, 0.4e-3, 0.3e-3)),
    (0.0, "0", 0.0, 0.09, (0.0, 0.0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3)),
)


def puma560(g=9.81):
    """The six-joint PUMA 560 (standard DH; link inertias only, no motor inertia).

    Parameters are in :data:`PUMA560_TABLE` (sources cited there).  Gravity
    acts along -z of the base frame; ``fk`` returns the 4x4 arm T matrix and
    ``jacobian`` the 6x6 geometric Jacobian (linear velocity rows first).
    The derivation takes seconds and compiling its code takes longer; both
    are cached on disk, so later uses are fast.
    """
    return Arm(Recipe(_puma560_chain), {"g": g})


def _puma560_chain():
    sp, symbolic = _sympy()
    links = []
    for a, alpha, d, mass, com, inertia in PUMA560_TABLE:
        links.append(symbolic.Link("revolute", a=sp.Float(a), alpha=sp.sympify(alpha),
                                   d=sp.Float(d), mass=sp.Float(mass),
                                   com=tuple(sp.Float(c) for c in com),
                                   inertia=sp.diag(*(sp.Float(i) for i in inertia))))
    g_s = sp.Symbol("g", positive=True)
    return symbolic.Chain(tuple(links), gravity=(0, 0, -g_s), task="pose", name="PUMA 560")
