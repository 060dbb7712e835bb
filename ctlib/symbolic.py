# ctlib/symbolic.py - serial-chain description -> sympy M(q), C(q, qd), G(q), friction
"""Symbolic dynamics of serial manipulators (Chapter 3 of the book, used by Chapter 4).

A chain is a list of :class:`Link` objects in standard Denavit-Hartenberg form
(Appendix A): link ``i`` moves frame ``i-1`` to frame ``i`` by

    A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i),

with the joint variable added to ``theta_i`` (revolute) or ``d_i``
(prismatic).  Each link carries a mass, the position of its centre of mass
in frame ``i`` and its inertia tensor about the centre of mass, expressed in
frame ``i``.  A planar arm is the special case ``alpha = d = 0``.

From that description :func:`derive` builds, with sympy,

* the inertia matrix from the link Jacobians (the kinetic energy of Lagrange's
  equations, K = 1/2 qd^T M qd):
  ``M = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i``;
* the Coriolis/centripetal matrix from the Christoffel symbols of M
  (Table 3.3.1, property 2), so that ``V(q, qd) = C(q, qd) qd`` and
  ``dM/dt - 2 C`` is skew symmetric;
* gravity ``G = -sum_i Jv_i^T m_i g_vec``;
* viscous and Coulomb friction ``F_v qd + F_d sgn(qd)``;
* for a spatial chain, ``N = C qd + G`` once more by the recursive Newton-Euler
  equations (:func:`newton_euler_bias`), the efficient form Section 4.4 recommends
  for computing the law: the compiled code uses it (for the PUMA 560, about 520
  arithmetic operations against 3,200 through the Christoffel symbols), the tests hold it
  equal to ``C qd + G``.

Why not simply write the Lagrangian and call ``sympy.diff``?  For two or three
links that is fine, but for a six-joint arm the fully expanded expressions
explode (hundreds of thousands of nodes for M, millions for C).  Here every
non-trivial intermediate quantity (an entry of a transform, a Jacobian
column, ...) gets its own symbol ``w_k`` -- exactly what one does by hand --
so the derivation is a *straight-line program* whose length grows gently with
the number of links.  Derivatives with respect to q (needed for the
Christoffel symbols and for Jdot*qd) are taken by the chain rule through that
program (forward-mode differentiation).  :meth:`Program.inline` substitutes
the intermediates back when a closed form is wanted, as for the two-link arm
of Example 4.4-1.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

__all__ = ["Link", "Chain", "Program", "Dynamics", "derive", "planar_chain",
           "dh_transform", "christoffel_coriolis", "newton_euler_bias", "is_skew_symmetric"]


# --------------------------------------------------------------------------
# Chain description
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Link:
    """One link of a serial chain, standard DH convention (Appendix A).

    Parameters
    ----------
    joint : {"revolute", "prismatic"}
    a, alpha, d, theta : sympy expression or number
        DH parameters.  The joint variable is added to ``theta`` (revolute)
        or to ``d`` (prismatic), so these are constant offsets.
    mass : expression or number
    com : 3-tuple
        Centre of mass in the link's own frame ``i``.
    inertia : 3x3 sequence or None
        Inertia tensor about the centre of mass, in frame ``i``
        (None: a point mass).
    viscous, coulomb : expression or number
        Friction coefficients F_v, F_d of this joint (Table 3.3.1, prop. 3).
    """

    joint: str = "revolute"
    a: object = 0
    alpha: object = 0
    d: object = 0
    theta: object = 0
    mass: object = 0
    com: tuple = (0, 0, 0)
    inertia: object = None
    viscous: object = 0
    coulomb: object = 0

    def __post_init__(self):
        if self.joint not in ("revolute", "prismatic"):
            raise ValueError(f"joint must be 'revolute' or 'prismatic', not {self.joint!r}")


@dataclass(frozen=True)
class Chain:
    """A serial chain: links, gravity and the end-effector output.

    Parameters
    ----------
    links : tuple of Link
    gravity : 3-tuple
        Gravity acceleration vector in base coordinates, e.g. ``(0, -g, 0)``
        for a planar arm in the vertical x-y plane.
    task : {"xy", "xyphi", "pose"}
        What ``fk`` returns: the planar tip position, the planar position and
        orientation angle, or the 4x4 arm T matrix (spatial arms; the
        Jacobian is then the 6 x n geometric one, linear velocity on top).
    name : str
    values : dict
        Default numerical values of the chain's parameter symbols.
    tool : 3-tuple
        Tool point in the last frame (default its origin).
    """

    links: tuple
    gravity: tuple = (0, 0, 0)
    task: str = "xy"
    name: str = "chain"
    values: dict = field(default_factory=dict)
    tool: tuple = (0, 0, 0)

    @property
    def n(self):
        return len(self.links)

    def key(self):
        """A string that identifies the chain's structure (for caching)."""
        return repr((tuple(_link_key(link) for link in self.links),
                     tuple(map(sp.srepr, map(sp.sympify, self.gravity))),
                     self.task, tuple(map(sp.srepr, map(sp.sympify, self.tool)))))


def _link_key(link):
    inertia = None if link.inertia is None else tuple(map(sp.srepr, sp.Matrix(link.inertia)))
    return (link.joint, *(sp.srepr(sp.sympify(v)) for v in
                          (link.a, link.alpha, link.d, link.theta, link.mass,
                           link.viscous, link.coulomb)),
            tuple(sp.srepr(sp.sympify(c)) for c in link.com), inertia)


def planar_chain(lengths, masses, mass_model="point", g=None, task="xy",
                 name="planar arm", values=None):
    """A planar chain of revolute joints in the vertical x-y plane, gravity -y.

    Joint angles are relative (theta_i measured from link i-1), the first
    from the x axis, as in Figure 4.2.1.  Prismatic joints and spatial arms
    are described directly with :class:`Link` DH rows (see
    :func:`ctlib.arms.two_link_polar`).

    Parameters
    ----------
    lengths, masses : sequences of expressions or numbers
    mass_model : {"point", "rod"}
        ``point``: each mass at the distal end of its link (the book's arms);
        ``rod``: uniform rods, centre of mass at mid-length, I = m a^2 / 12.
    g : expression or number, default symbol ``g``
    """
    if mass_model not in ("point", "rod"):
        raise ValueError(f"mass_model must be 'point' or 'rod', not {mass_model!r}")
    g = sp.Symbol("g", positive=True) if g is None else g
    links = []
    for a, m in zip(lengths, masses):
        if mass_model == "point":
            links.append(Link("revolute", a=a, mass=m))
        else:
            links.append(Link("revolute", a=a, mass=m, com=(-sp.sympify(a) / 2, 0, 0),
                              inertia=sp.diag(0, m * a**2 / 12, m * a**2 / 12)))
    return Chain(tuple(links), gravity=(0, -g, 0), task=task, name=name,
                 values=dict(values or {}))


# --------------------------------------------------------------------------
# Straight-line programs
# --------------------------------------------------------------------------
class Program:
    """A list of assignments ``w_k = expr`` built up during a derivation.

    Expressions refer to the joint symbols, the parameters and earlier
    ``w`` symbols.  :meth:`let` names a quantity, :meth:`diff` differentiates
    through the program by the chain rule, :meth:`inline` substitutes
    everything back into one expression.
    """

    def __init__(self, prefix="w"):
        self.assignments = []          # list of (symbol, expression)
        self.definition = {}           # symbol -> expression
        self._prefix = prefix
        self._derivatives = {}         # (symbol, variable) -> expression
        self._inlined = {}
        self._memo = {}                # expression -> symbol (no quantity named twice)

    def let(self, expr):
        """Return ``expr`` itself when trivial, else a new symbol bound to it."""
        expr = sp.sympify(expr)
        if expr.is_Atom or (expr.is_Mul and len(expr.args) == 2 and expr.args[0].is_Number
                            and expr.args[1].is_Atom):
            return expr
        if expr in self._memo:
            return self._memo[expr]
        if (-expr) in self._memo:
            return -self._memo[-expr]
        sym = sp.Symbol(f"{self._prefix}{len(self.assignments)}", real=True)
        self.assignments.append((sym, expr))
        self.definition[sym] = expr
        self._memo[expr] = sym
        return sym

    def let_trig(self, angle, var):
        """Symbols for cos(angle), sin(angle), with their derivatives along ``var``.

        ``angle`` is ``var`` plus a constant, so d cos/d var = -sin and
        d sin/d var = cos.  Naming them once means each is computed once.
        """
        c, s = self.let(sp.cos(angle)), self.let(sp.sin(angle))
        if c.is_Symbol and c in self.definition:
            self._derivatives[(c, var)] = -s
        if s.is_Symbol and s in self.definition:
            self._derivatives[(s, var)] = c
        return c, s

    def let_matrix(self, mat):
        return sp.Matrix(mat.rows, mat.cols, [self.let(v) for v in mat])

    def diff(self, expr, var):
        """d expr / d var, where the intermediates depend on var through the program."""
        expr = sp.sympify(expr)
        result = expr.diff(var)
        for sym in expr.free_symbols:
            if sym in self.definition:
                dsym = self._diff_symbol(sym, var)
                if dsym != 0:
                    result += expr.diff(sym) * dsym
        return result

    def _diff_symbol(self, sym, var):
        key = (sym, var)
        if key not in self._derivatives:
            self._derivatives[key] = self.let(self.diff(self.definition[sym], var))
        return self._derivatives[key]

    def inline(self, expr):
        """Substitute all intermediates back (use only for small chains)."""
        expr = sp.sympify(expr)
        subs = {s: self._inline_symbol(s) for s in expr.free_symbols if s in self.definition}
        return expr.xreplace(subs)

    def _inline_symbol(self, sym):
        if sym not in self._inlined:
            self._inlined[sym] = self.inline(self.definition[sym])
        return self._inlined[sym]

    def needed(self, outputs):
        """The assignments the given output expressions depend on, in order."""
        need = set()
        stack = [s for e in outputs for s in sp.sympify(e).free_symbols if s in self.definition]
        while stack:
            s = stack.pop()
            if s not in need:
                need.add(s)
                stack.extend(t for t in self.definition[s].free_symbols if t in self.definition)
        return [(s, e) for s, e in self.assignments if s in need]


# --------------------------------------------------------------------------
# Kinematics and dynamics
# --------------------------------------------------------------------------
def dh_transform(a, alpha, d, theta, trig=None):
    """Homogeneous transform Rz(theta) Tz(d) Tx(a) Rx(alpha) (Appendix A).

    ``trig``: optional (cos theta, sin theta), e.g. symbols standing for them.
    """
    ct, st = trig if trig is not None else (sp.cos(theta), sp.sin(theta))
    ca, sa = sp.cos(alpha), sp.sin(alpha)
    return sp.Matrix([[ct, -st * ca, st * sa, a * ct],
                      [st, ct * ca, -ct * sa, a * st],
                      [0, sa, ca, d],
                      [0, 0, 0, 1]])


def _dh_inverse(link, qi, trig):
    """A^-1 = [[R^T, -R^T p], [0, 1]] of a DH link, with R^T p = (a, d sin alpha, d cos alpha).

    Written out so that the joint angle stays out of the translation.
    """
    theta = link.theta + (qi if link.joint == "revolute" else 0)
    d = link.d + (qi if link.joint == "prismatic" else 0)
    ct, st = trig if trig is not None else (sp.cos(theta), sp.sin(theta))
    ca, sa = sp.cos(link.alpha), sp.sin(link.alpha)
    return sp.Matrix([[ct, st, 0, -link.a],
                      [-st * ca, ct * ca, sa, -d * sa],
                      [st * sa, -ct * sa, ca, -d * ca],
                      [0, 0, 0, 1]])


@dataclass
class Dynamics:
    """Result of :func:`derive`: symbols, program and output expressions.

    ``M``, ``C``, ``G``, ``F`` (friction vector), ``fk``, ``J``,
    ``Jdot_qd`` and ``P`` (potential energy, 1x1) are sympy matrices written in terms of the program's
    intermediate symbols; :meth:`closed_form` substitutes them back.  ``N``, when not None, is
    ``C qd + G`` computed by the recursive Newton-Euler equations (:func:`newton_euler_bias`):
    the same vector in about a quarter of the operations, for the compiled code.
    """

    chain: Chain
    q: list
    qd: list
    params: list
    program: Program
    M: sp.Matrix
    C: sp.Matrix
    G: sp.Matrix
    F: sp.Matrix
    fk: sp.Matrix
    J: sp.Matrix
    Jdot_qd: sp.Matrix
    P: sp.Matrix
    N: sp.Matrix | None = None
    _closed: dict = field(default_factory=dict, repr=False)

    def closed_form(self, name, simplify=True):
        """The named output (``"M"``, ``"C"``, ``"G"``, ...) as one expression.

        Substitutes every intermediate symbol back and, by default,
        simplifies each entry with ``sympy.trigsimp``.  Meant for small arms
        (two or three links); for a six-joint arm it is slow and huge.
        """
        key = (name, simplify)
        if key not in self._closed:
            mat = getattr(self, name)
            out = mat.applyfunc(self.program.inline)
            if simplify:
                out = out.applyfunc(lambda e: sp.factor_terms(sp.trigsimp(sp.expand(e))))
            self._closed[key] = out
        return self._closed[key]


def christoffel_coriolis(M, q, qd, diff=None):
    """Coriolis/centripetal matrix from the Christoffel symbols of M.

    ``C[k, j] = sum_i 1/2 (dM[k,j]/dq_i + dM[k,i]/dq_j - dM[i,j]/dq_k) qd_i``
    (Table 3.3.1, property 2), so that V(q, qd) = C(q, qd) qd.

    ``diff(expr, var)`` differentiates; by default ``sympy.diff``.
    """
    diff = diff or (lambda e, v: sp.diff(e, v))
    n = len(q)
    dM = [[[diff(M[k, j], q[i]) for i in range(n)] for j in range(n)] for k in range(n)]
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sum(sp.Rational(1, 2) * (dM[k][j][i] + dM[k][i][j] - dM[i][j][k]) * qd[i]
                          for i in range(n))
    return C


def is_skew_symmetric(S):
    """True when the sympy matrix S + S^T simplifies to zero."""
    return all(sp.simplify(e) == 0 for e in (S + S.T))


def newton_euler_bias(chain, q, qd, trigs, prog):
    """N(q, qd) = C(q, qd) qd + G(q) by the recursive Newton-Euler equations, with qdd = 0.

    The book (Section 4.4) recommends Newton-Euler for computing the computed-torque law;
    here it is a straight-line program of ``prog`` (each vector entry named once), in each
    link's own frame (the Luh-Walker-Paul form).  Outward, frame i's angular velocity
    ``w``, angular acceleration ``wd`` and the acceleration ``vd`` of its origin, gravity
    entering as an upward acceleration of the base; inward, the force ``f`` and moment
    ``m`` (about joint i) that link i-1 exerts on link i, whose component along joint i's
    axis is the joint's torque (or force).  ``trigs[i]`` is (cos, sin) of joint i's angle
    (None for a prismatic joint).  Checked against C qd + G from the Christoffel symbols
    and against a numeric Newton-Euler in ``tests/test_dynamics.py``.
    """
    z0 = sp.Matrix([0, 0, 1])
    w, wd = sp.zeros(3, 1), sp.zeros(3, 1)
    vd = -sp.Matrix(chain.gravity)
    rot, arm, load = [], [], []
    for i, link in enumerate(chain.links):
        revolute = link.joint == "revolute"
        ct, st = trigs[i] if revolute else (sp.cos(link.theta), sp.sin(link.theta))
        ca, sa = sp.cos(link.alpha), sp.sin(link.alpha)
        R = sp.Matrix([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0, sa, ca]])   # frame i in i-1
        d = link.d + (q[i] if not revolute else 0)
        p = sp.Matrix([link.a, d * sa, d * ca])                 # o_{i-1} -> o_i, in frame i
        if revolute:
            w_prev = w
            w = prog.let_matrix(R.T * (w_prev + z0 * qd[i]))
            wd = prog.let_matrix(R.T * (wd + w_prev.cross(z0 * qd[i])))
            vd = prog.let_matrix(R.T * vd + wd.cross(p) + w.cross(w.cross(p)))
        else:
            w, wd = prog.let_matrix(R.T * w), prog.let_matrix(R.T * wd)
            vd = prog.let_matrix(R.T * vd + wd.cross(p) + 2 * w.cross(R.T * z0 * qd[i])
                                 + w.cross(w.cross(p)))
        s = sp.Matrix(link.com)
        I = sp.zeros(3, 3) if link.inertia is None else sp.Matrix(link.inertia)
        force = prog.let_matrix(link.mass * (vd + wd.cross(s) + w.cross(w.cross(s))))
        moment = prog.let_matrix(I * wd + w.cross(I * w))
        rot.append(R)
        arm.append((p, s))
        load.append((force, moment))
    N = [0] * chain.n
    f, m = sp.zeros(3, 1), sp.zeros(3, 1)
    for i in reversed(range(chain.n)):
        p, s = arm[i]
        force, moment = load[i]
        if i + 1 < chain.n:                                     # what link i+1 exerts, in frame i
            f, m = prog.let_matrix(rot[i + 1] * f), prog.let_matrix(rot[i + 1] * m)
        m = prog.let_matrix(m + p.cross(f) + (p + s).cross(force) + moment)
        f = prog.let_matrix(f + force)
        axis = rot[i].T * z0                                    # joint i's axis, in frame i
        N[i] = prog.let((m if chain.links[i].joint == "revolute" else f).dot(axis))
    return sp.Matrix(N)


def derive(chain: Chain) -> Dynamics:
    """Derive M(q), C(q, qd), G(q), friction, forward kinematics and Jacobian.

    See the module docstring for the formulation.  All quantities are
    expressions of the joint symbols ``q1..qn``, ``qd1..qdn``, the chain's
    parameter symbols and the program's intermediate symbols ``w_k``.
    """
    n = chain.n
    q = list(sp.symbols(f"q1:{n + 1}", real=True))
    qd = list(sp.symbols(f"qd1:{n + 1}", real=True))
    if _is_planar(chain):
        return _derive_planar(chain, q, qd)
    prog = Program()

    # Forward kinematics: frames 0..n, with an intermediate symbol per entry.
    frames = [sp.eye(4)]
    trigs = []
    for link, qi in zip(chain.links, q):
        theta = link.theta + (qi if link.joint == "revolute" else 0)
        d = link.d + (qi if link.joint == "prismatic" else 0)
        trig = prog.let_trig(theta, qi) if link.joint == "revolute" else None
        trigs.append(trig)
        T = frames[-1] * dh_transform(link.a, link.alpha, d, theta, trig)
        frames.append(prog.let_matrix(T))

    def joint_axis(j):                     # z axis of frame j-1 and its origin
        return frames[j][:3, 2], frames[j][:3, 3]

    def point_jacobian(p, upto):           # linear-velocity Jacobian of a point of link `upto`
        Jv = sp.zeros(3, n)
        for j in range(upto):
            z, o = joint_axis(j)
            col = z.cross(p - o) if chain.links[j].joint == "revolute" else z
            Jv[:, j] = prog.let_matrix(col)
        return Jv

    def angular_jacobian(upto):
        Jw = sp.zeros(3, n)
        for j in range(upto):
            if chain.links[j].joint == "revolute":
                Jw[:, j] = joint_axis(j)[0]
        return Jw

    # Dynamics in each link's own frame i (body Jacobians).  The axis of
    # joint j and the origin o_{j-1}, seen from frame i, come from the inverse
    # chain iT_{j-1} = A_i^-1 ... A_j^-1, which does not involve q_j's angle:
    # so M, for instance, never depends on q_1 even before simplification,
    # and the derivatives needed by the Christoffel symbols stay sparse.
    gvec = sp.Matrix(chain.gravity)
    M = sp.zeros(n, n)
    G = sp.zeros(n, 1)
    P = sp.zeros(1, 1)                     # potential energy -sum m_i g^T p_ci
    inverses = [_dh_inverse(lk, qi, tr) for lk, qi, tr in zip(chain.links, q, trigs)]
    for i, link in enumerate(chain.links, start=1):
        com = sp.Matrix(link.com)
        B = sp.eye(4)                      # iT_j, for j = i, i-1, ..., 0
        Jv, Jw = sp.zeros(3, n), sp.zeros(3, n)
        for j in range(i, 0, -1):
            B = prog.let_matrix(B * inverses[j - 1])       # now iT_{j-1}
            z, o = B[:3, 2], B[:3, 3]
            if chain.links[j - 1].joint == "revolute":
                Jv[:, j - 1] = prog.let_matrix(z.cross(com - o))
                Jw[:, j - 1] = z
            else:
                Jv[:, j - 1] = z
        g_i = prog.let_matrix(B[:3, :3] * gvec)            # gravity in frame i
        if link.mass != 0:
            M += link.mass * (Jv.T * Jv)
            G -= Jv.T * (link.mass * g_i)
            P -= link.mass * (g_i.T * (com - B[:3, 3]))
        if link.inertia is not None and sp.Matrix(link.inertia) != sp.zeros(3, 3):
            M += Jw.T * sp.Matrix(link.inertia) * Jw
    upper = {(r, c): prog.let(M[r, c]) for r in range(n) for c in range(r, n)}
    M = sp.Matrix(n, n, lambda r, c: upper[(min(r, c), max(r, c))])
    G = prog.let_matrix(G)

    C = christoffel_coriolis(M, q, qd, diff=prog.diff)
    C = C.applyfunc(prog.let)
    F = sp.Matrix([link.viscous * v + link.coulomb * sp.sign(v)
                   for link, v in zip(chain.links, qd)])

    # End-effector output y = h(q), its Jacobian and Jdot*qd (4.7.5)-(4.7.6).
    T = frames[-1]
    tip = prog.let_matrix(T[:3, :3] * sp.Matrix(chain.tool) + T[:3, 3])
    if chain.task == "pose":
        fk = sp.Matrix(4, 4, lambda r, c: tip[r] if (c == 3 and r < 3) else T[r, c])
        J = point_jacobian(tip, n).col_join(angular_jacobian(n))
    elif chain.task in ("xy", "xyphi"):
        rows = [tip[0], tip[1]]
        if chain.task == "xyphi":
            rows.append(sum(lk.theta + qi for lk, qi in zip(chain.links, q)
                            if lk.joint == "revolute"))
        fk = sp.Matrix(rows)
        J = sp.Matrix(len(rows), n, lambda r, c: prog.let(prog.diff(rows[r], q[c])))
    else:
        raise ValueError(f"task must be 'xy', 'xyphi' or 'pose', not {chain.task!r}")
    Jqd = J * sp.Matrix(qd)
    Jdot_qd = sp.Matrix([prog.let(sum(prog.diff(Jqd[r], q[i]) * qd[i] for i in range(n)))
                         for r in range(J.rows)])

    P = prog.let_matrix(P)
    outputs = list(M) + list(C) + list(G) + list(F) + list(fk) + list(J) + list(Jdot_qd) + list(P)
    used = set().union(*(sp.sympify(e).free_symbols for e in outputs))
    used |= set().union(*(e.free_symbols for _, e in prog.assignments)) if prog.assignments else set()
    params = sorted((s for s in used if s not in prog.definition and s not in q and s not in qd),
                    key=lambda s: s.name)
    N = newton_euler_bias(chain, q, qd, trigs, prog)
    return Dynamics(chain, q, qd, params, prog, M, C, G, F, fk, J, Jdot_qd, P, N)


# --------------------------------------------------------------------------
# Planar revolute chains: closed forms directly
# --------------------------------------------------------------------------
def _is_planar(chain):
    return (chain.task in ("xy", "xyphi") and sp.sympify(chain.gravity[2]) == 0
            and all(lk.joint == "revolute" and sp.sympify(lk.alpha) == 0
                    and sp.sympify(lk.d) == 0 and sp.sympify(lk.theta) == 0
                    and sp.sympify(lk.com[2]) == 0 for lk in chain.links))


def _derive_planar(chain, q, qd):
    """Closed-form dynamics of a planar revolute chain, with no simplification step.

    A point of link i is a sum of terms ``c * u(theta_k + phi)`` with the
    absolute angle ``theta_k = q_1 + ... + q_k`` and ``u(a) = (cos a, sin a)``.
    Its derivative along q_j turns each term with k >= j into
    ``c * u(theta_k + phi + pi/2)``, and the dot product of two terms is
    ``c c' cos(theta_k - theta_l + phi - phi')``: the identity
    cos a cos b + sin a sin b = cos(a - b) is used by construction, so the
    results come out in the book's form, e.g. M_11 of Example 4.4-1.
    """
    n = chain.n
    theta = [sum(q[:k + 1]) for k in range(n)]
    gx, gy = sp.sympify(chain.gravity[0]), sp.sympify(chain.gravity[1])

    def point(i, offset):                   # terms of a point of link i (0-based)
        terms = [(chain.links[k].a, k, 0) for k in range(i + 1)]
        cx, cy = sp.sympify(offset[0]), sp.sympify(offset[1])
        if cx != 0:
            terms.append((cx, i, 0))
        if cy != 0:
            terms.append((cy, i, sp.pi / 2))
        return terms

    def d_terms(terms, j):                  # derivative along q_j
        return [(c, k, phi + sp.pi / 2) for c, k, phi in terms if k >= j]

    def dot(t1, t2):
        return sp.Add(*[c1 * c2 * sp.cos(theta[k1] - theta[k2] + p1 - p2)
                        for c1, k1, p1 in t1 for c2, k2, p2 in t2])

    def along_gravity(terms):               # g_vec . point
        return sp.Add(*[c * (gx * sp.cos(theta[k] + phi) + gy * sp.sin(theta[k] + phi))
                        for c, k, phi in terms])

    def value(terms, axis):
        f = sp.cos if axis == 0 else sp.sin
        return sp.Add(*[c * f(theta[k] + phi) for c, k, phi in terms])

    M = sp.zeros(n, n)
    G = sp.zeros(n, 1)
    P = sp.zeros(1, 1)
    for i, link in enumerate(chain.links):
        pc = point(i, link.com)
        if link.mass != 0:
            cols = [d_terms(pc, j) for j in range(n)]
            for r in range(n):
                G[r] -= link.mass * along_gravity(cols[r])
                for c in range(r, n):
                    M[r, c] += link.mass * dot(cols[r], cols[c])
            P[0] -= link.mass * along_gravity(pc)
        if link.inertia is not None:
            izz = sp.Matrix(link.inertia)[2, 2]
            for r in range(i + 1):
                for c in range(r, i + 1):
                    M[r, c] += izz
    M = sp.Matrix(n, n, lambda r, c: sp.expand(M[min(r, c), max(r, c)]))
    G = G.applyfunc(sp.expand)
    C = christoffel_coriolis(M, q, qd).applyfunc(sp.expand)
    F = sp.Matrix([link.viscous * v + link.coulomb * sp.sign(v)
                   for link, v in zip(chain.links, qd)])
    tip = point(n - 1, chain.tool)
    rows = [value(tip, 0), value(tip, 1)]
    if chain.task == "xyphi":
        rows.append(theta[-1])
    fk = sp.Matrix(rows)
    J = fk.jacobian(q)
    Jdot_qd = sp.Matrix([sum(sp.diff((J * sp.Matrix(qd))[r], q[i]) * qd[i] for i in range(n))
                         for r in range(J.rows)]).applyfunc(sp.expand)
    outputs = list(M) + list(C) + list(G) + list(F) + list(fk) + list(J) + list(Jdot_qd) + list(P)
    used = set().union(*(sp.sympify(e).free_symbols for e in outputs))
    params = sorted((s for s in used if s not in q and s not in qd), key=lambda s: s.name)
    return Dynamics(chain, q, qd, params, Program(), M, C, G, F, fk, J, Jdot_qd,
                    P.applyfunc(sp.expand))
