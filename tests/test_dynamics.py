"""Arm dynamics: closed forms, properties of Table 3.3.1, an independent Newton-Euler check."""
import numpy as np
import pytest
import sympy as sp

import ctlib
from ctlib import symbolic

RNG = np.random.default_rng(1)


@pytest.fixture(scope="module")
def planar():
    return ctlib.arms.two_link_planar(m1=1.3, m2=0.7, a1=1.1, a2=0.8, g=9.8)


# ---------------------------------------------------------------- closed forms
def test_two_link_equals_example_4_4_1_corrected():
    arm = ctlib.arms.two_link_planar()
    dyn = arm.symbolic
    m1, m2, a1, a2, g = sp.symbols("m1 m2 a1 a2 g", positive=True)
    t1, t2 = dyn.q
    d1, d2 = dyn.qd
    # Example 4.4-1, eq. (1), typed from the book with sin(theta2_dot) read as sin(theta2)
    M_book = sp.Matrix([[(m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * sp.cos(t2),
                         m2 * a2**2 + m2 * a1 * a2 * sp.cos(t2)],
                        [m2 * a2**2 + m2 * a1 * a2 * sp.cos(t2), m2 * a2**2]])
    V_book = sp.Matrix([-m2 * a1 * a2 * (2 * d1 * d2 + d2**2) * sp.sin(t2),
                        m2 * a1 * a2 * d1**2 * sp.sin(t2)])
    G_book = sp.Matrix([(m1 + m2) * g * a1 * sp.cos(t1) + m2 * g * a2 * sp.cos(t1 + t2),
                        m2 * g * a2 * sp.cos(t1 + t2)])
    M, C, G = (dyn.closed_form(k) for k in ("M", "C", "G"))
    assert sp.simplify(M - M_book) == sp.zeros(2, 2)
    assert sp.simplify(C * sp.Matrix(dyn.qd) - V_book) == sp.zeros(2, 1)
    assert sp.simplify(G - G_book) == sp.zeros(2, 1)
    # the misprint as printed, sin(theta2_dot), is not the dynamics
    V_misprint = V_book.subs(sp.sin(t2), sp.sin(d2))
    assert sp.simplify(C * sp.Matrix(dyn.qd) - V_misprint) != sp.zeros(2, 1)


def test_polar_arm_equals_hand_derivation():
    arm = ctlib.arms.two_link_polar()
    dyn = arm.symbolic
    m1, m2, g = sp.symbols("m1 m2 g", positive=True)
    th, r = dyn.q
    thd, rd = dyn.qd
    m = m1 + m2
    # Lagrange by hand: K = m/2 (rd^2 + r^2 thd^2), P = m g r sin(th)
    M_hand = sp.diag(m * r**2, m)
    V_hand = sp.Matrix([2 * m * r * rd * thd, -m * r * thd**2])
    G_hand = sp.Matrix([m * g * r * sp.cos(th), m * g * sp.sin(th)])
    M, C, G = (dyn.closed_form(k) for k in ("M", "C", "G"))
    assert sp.simplify(M - M_hand) == sp.zeros(2, 2)
    assert sp.simplify(C * sp.Matrix(dyn.qd) - V_hand) == sp.zeros(2, 1)
    assert sp.simplify(G - G_hand) == sp.zeros(2, 1)
    assert np.allclose(arm.fk([0.3, 2.0]), [2 * np.cos(0.3), 2 * np.sin(0.3)])


@pytest.mark.parametrize("make", [ctlib.arms.two_link_planar, ctlib.arms.two_link_polar])
def test_skew_symmetry_symbolic(make):
    dyn = make().symbolic
    M, C = dyn.closed_form("M"), dyn.closed_form("C")
    Mdot = sum((M.diff(qi) * vi for qi, vi in zip(dyn.q, dyn.qd)), sp.zeros(2, 2))
    assert symbolic.is_skew_symmetric(Mdot - 2 * C)
    assert not symbolic.is_skew_symmetric(Mdot - C)      # the test can fail


# ------------------------------------------------------------ numeric checks
def _random_states(arm, k=6):
    q = RNG.uniform(-np.pi, np.pi, (k, arm.n))
    qd = RNG.uniform(-2, 2, (k, arm.n))
    if arm.name == "two-link polar arm":
        q[:, 1] = RNG.uniform(0.3, 2.0, k)
    return q, qd


ARMS = {"two-link": lambda: ctlib.arms.two_link_planar(m1=1.3, m2=0.7, a1=1.1, a2=0.8),
        "polar": ctlib.arms.two_link_polar,
        "three-link rods": lambda: ctlib.arms.three_link_planar(mass_model="rod"),
        "three-link points": ctlib.arms.three_link_planar}


@pytest.mark.parametrize("name", sorted(ARMS))
def test_mass_matrix_spd_and_skew_symmetry(name):
    arm = ARMS[name]()
    q, qd = _random_states(arm)
    M = arm.M(q)
    assert np.allclose(M, np.swapaxes(M, -1, -2))
    assert np.all(np.linalg.eigvalsh(M) > 0)
    h = 1e-6
    Mdot = (arm.M(q + h * qd) - arm.M(q - h * qd)) / (2 * h)
    S = Mdot - 2 * arm.C(q, qd)
    assert np.abs(S + np.swapaxes(S, -1, -2)).max() < 1e-6
    # V = C qd, N = C qd + G (no friction here)
    assert np.allclose(arm.N(q, qd), np.einsum("kij,kj->ki", arm.C(q, qd), qd) + arm.G(q))


@pytest.mark.parametrize("name", sorted(ARMS))
def test_forward_inverse_round_trip(name):
    arm = ARMS[name]()
    q, qd = _random_states(arm)
    tau = RNG.normal(size=q.shape)
    qdd = arm.forward_dynamics(q, qd, tau)
    assert np.allclose(arm.inverse_dynamics(q, qd, qdd), tau, atol=1e-10)
    # single points equal batch rows
    assert np.allclose(arm.forward_dynamics(q[0], qd[0], tau[0]), qdd[0])


def test_gravity_is_gradient_of_potential(planar):
    q, _ = _random_states(planar)
    h = 1e-6
    grad = np.stack([(planar.potential_energy(q + h * e) - planar.potential_energy(q - h * e)) / (2 * h)
                     for e in np.eye(2)], axis=-1)
    assert np.allclose(grad, planar.G(q), atol=1e-6)


def test_jacobian_and_jdot_qdot_by_differences(planar):
    q, qd = _random_states(planar)
    h = 1e-6
    J = planar.jacobian(q)
    Jfd = np.stack([(planar.fk(q + h * e) - planar.fk(q - h * e)) / (2 * h) for e in np.eye(2)], -1)
    assert np.allclose(J, Jfd, atol=1e-6)
    Jdot = (planar.jacobian(q + h * qd) - planar.jacobian(q - h * qd)) / (2 * h)
    assert np.allclose(planar.jdot_qdot(q, qd), np.einsum("kij,kj->ki", Jdot, qd), atol=1e-6)


def test_parameters_and_batches(planar):
    heavy = planar.with_params(m2=2.0)
    assert heavy.values["m2"] == 2.0 and planar.values["m2"] == 0.7
    assert heavy.same_structure(planar)
    q = np.zeros((3, 4, 2))
    assert planar.M(q).shape == (3, 4, 2, 2)
    P = np.stack([planar.p, heavy.p])
    M2 = planar.M(np.zeros(2), p=P)
    assert np.allclose(M2[1], heavy.M(np.zeros(2)))
    with pytest.raises(ValueError, match="unknown parameter"):
        planar.with_params(mass=3.0)
    with pytest.raises(ValueError, match="last axis of length 2"):
        planar.M([0.0, 0.0, 0.0])


def test_friction_enters_N():
    arm = ctlib.arms.two_link_planar(fv=0.1, fd=0.2)
    q, qd = np.zeros(2), np.array([1.0, -2.0])
    assert np.allclose(arm.F(qd), 0.1 * qd + 0.2 * np.sign(qd))
    assert np.allclose(arm.N(q, qd) - arm.with_params(fv1=0, fv2=0, fd1=0, fd2=0).N(q, qd),
                       arm.F(qd))


# ------------------------------------------- independent Newton-Euler check
def dh(a, alpha, d, theta):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                     [0, sa, ca, d], [0, 0, 0, 1.0]])


def rne(table, gravity, q, qd, qdd):
    """Recursive Newton-Euler in base coordinates (Luh-Walker-Paul form).

    ``table`` rows: (joint, a, alpha, d, theta, mass, com (3,), inertia (3x3)).
    Moments are taken about each joint's origin o_{i-1}; gravity enters as an
    upward acceleration of the base.
    """
    n = len(table)
    T = np.eye(4)
    frames = [T]
    for (joint, a, alpha, d, theta, *_), qi in zip(table, q):
        T = T @ dh(a, alpha, d + (qi if joint == "P" else 0.0), theta + (qi if joint == "R" else 0.0))
        frames.append(T)
    w = np.zeros(3)
    wd = np.zeros(3)
    acc = -np.asarray(gravity, float)          # acceleration of o_0
    links = []
    for i in range(n):
        joint, *_, mass, com, inertia = table[i]
        z = frames[i][:3, 2]
        o_prev, o = frames[i][:3, 3], frames[i + 1][:3, 3]
        r = o - o_prev
        if joint == "R":
            wd = wd + z * qdd[i] + np.cross(w, z * qd[i])
            w = w + z * qd[i]
            acc = acc + np.cross(wd, r) + np.cross(w, np.cross(w, r))
        else:
            acc = (acc + np.cross(wd, r) + np.cross(w, np.cross(w, r))
                   + 2 * np.cross(w, z * qd[i]) + z * qdd[i])
        R = frames[i + 1][:3, :3]
        pc = o + R @ com
        ac = acc + np.cross(wd, pc - o) + np.cross(w, np.cross(w, pc - o))
        links.append((z, o_prev, o, pc, mass * ac, R @ inertia @ R.T, w.copy(), wd.copy(), joint))
    tau = np.zeros(n)
    f_next, n_next, o_next = np.zeros(3), np.zeros(3), None
    for i in reversed(range(n)):
        z, o_prev, o, pc, F, I0, w, wd, joint = links[i]
        f = F + f_next
        moment = (n_next + np.cross(o - o_prev, f_next) + np.cross(pc - o_prev, F)
                  + I0 @ wd + np.cross(w, I0 @ w))
        tau[i] = z @ moment if joint == "R" else z @ f
        f_next, n_next = f, moment
    return tau


def _table(arm):
    rows = []
    subs = {sp.Symbol(k, positive=True): v for k, v in arm.values.items()}
    subs.update({sp.Symbol(k, real=True): v for k, v in arm.values.items()})
    num = lambda x: float(sp.sympify(x).subs(subs))        # noqa: E731
    for lk in arm.chain.links:
        inertia = np.zeros((3, 3)) if lk.inertia is None else np.array(
            sp.Matrix(lk.inertia).subs(subs), dtype=float)
        rows.append(("R" if lk.joint == "revolute" else "P", num(lk.a), num(lk.alpha), num(lk.d),
                     num(lk.theta), num(lk.mass), np.array([num(c) for c in lk.com]), inertia))
    gravity = [num(g) for g in arm.chain.gravity]
    return rows, gravity


@pytest.mark.parametrize("name", ["three-link rods", "three-link points", "polar", "two-link"])
def test_inverse_dynamics_matches_newton_euler(name):
    arm = ARMS[name]()
    table, gravity = _table(arm)
    q, qd = _random_states(arm)
    qdd = RNG.normal(size=q.shape)
    for k in range(q.shape[0]):
        assert np.allclose(arm.inverse_dynamics(q[k], qd[k], qdd[k]),
                           rne(table, gravity, q[k], qd[k], qdd[k]), atol=1e-9)


def test_newton_euler_check_can_fail():
    arm = ARMS["three-link rods"]()
    table, gravity = _table(arm)
    table[1] = table[1][:5] + (table[1][5] * 1.01,) + table[1][6:]   # 1 % heavier link 2
    q, qd = _random_states(arm, 1)
    assert not np.allclose(arm.inverse_dynamics(q[0], qd[0], qd[0]),
                           rne(table, gravity, q[0], qd[0], qd[0]), atol=1e-6)


@pytest.mark.slow
def test_puma560_inverse_dynamics_and_properties():
    arm = ctlib.arms.puma560()
    table, gravity = _table(arm)
    q, qd = _random_states(arm, 4)
    qdd = RNG.normal(size=q.shape)
    for k in range(q.shape[0]):
        assert np.allclose(arm.inverse_dynamics(q[k], qd[k], qdd[k]),
                           rne(table, gravity, q[k], qd[k], qdd[k]), atol=1e-9)
    M = arm.M(q)
    assert np.all(np.linalg.eigvalsh(M) > 0) and np.allclose(M, np.swapaxes(M, -1, -2))
    h = 1e-6
    S = (arm.M(q + h * qd) - arm.M(q - h * qd)) / (2 * h) - 2 * arm.C(q, qd)
    assert np.abs(S + np.swapaxes(S, -1, -2)).max() < 1e-6
    # N is its own straight-line function (codegen): the same as C qd + G (no friction here)
    assert np.allclose(arm.N(q, qd), np.einsum("kij,kj->ki", arm.C(q, qd), qd) + arm.G(q), rtol=1e-9, atol=1e-9)
    T = arm.fk(np.zeros(6))
    assert T.shape == (4, 4) and np.allclose(T[3], [0, 0, 0, 1])
    assert arm.jacobian(q[0]).shape == (6, 6)
