"""Control laws written as plain Python (ctlib.jit, ctlib.controllers): each built-in law
against an independent numpy version of its book equation, a student's law against the
built-in one, agreement with independent loops, and the messages for bad laws."""
import inspect
import math

import numpy as np
import pytest

import ctlib
from ctlib import cartesian as cart
from ctlib import controllers as C
from ctlib.jit import LawCompileWarning, LawError, prepare

BOOK_REF = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def arm():
    return ctlib.arms.two_link_planar()


def compiled_call(ctl, t, q, qd, ref, z=None, Ts=None):
    """Call the compiled law itself (not its Python form) once."""
    args = [np.ascontiguousarray(a, dtype=float) for a in (q, qd, *ref)]
    law = ctl.prepared(args[0].size, args[2].size)
    assert law.compiled is not None
    z = ctl.state.copy() if z is None else np.array(z, dtype=float)
    tau = law.compiled(float(t), *args, ctl.param_vector(Ts), z, np.zeros(z.size))
    return tau, z


def random_state(n=2):
    return RNG.uniform(-2, 2, n), RNG.uniform(-2, 2, n), tuple(RNG.uniform(-1, 1, (3, n)))


# --- the arm's compiled primitives ------------------------------------------------------
def test_arm_jit_primitives_equal_the_arm_methods(arm):
    other = arm.with_params(m2=2.5, a1=0.7)
    for _ in range(5):
        q, qd, (a, _, _) = random_state()
        J = arm.jit
        assert np.allclose(J.M(q), arm.M(q)) and np.allclose(J.C(q, qd), arm.C(q, qd))
        assert np.allclose(J.G(q), arm.G(q)) and np.allclose(J.F(qd), arm.F(qd))
        assert np.allclose(J.N(q, qd), arm.N(q, qd)) and np.allclose(J.fk(q), arm.fk(q))
        assert np.allclose(J.J(q), arm.jacobian(q))
        assert np.allclose(J.Jdot_qd(q, qd), arm.jdot_qdot(q, qd))
        assert np.allclose(J.inverse_dynamics(q, qd, a), arm.M(q) @ a + arm.N(q, qd))
        # an explicit parameter vector overrides the arm's own values
        assert np.allclose(J.M(q, other.p), other.M(q))
    assert np.allclose(other.jit.M(q), other.M(q))


@pytest.mark.slow
def test_puma_has_jit_primitives():
    puma = ctlib.arms.puma560()
    q, qd = RNG.uniform(-1, 1, 6), RNG.uniform(-1, 1, 6)
    assert np.allclose(puma.jit.M(q), puma.M(q)) and np.allclose(puma.jit.N(q, qd), puma.N(q, qd))
    assert puma.jit.fk(q).shape == (4, 4) and np.allclose(puma.jit.J(q), puma.jacobian(q))
    a = RNG.uniform(-1, 1, 6)
    assert np.allclose(puma.jit.inverse_dynamics(q, qd, a), puma.M(q) @ a + puma.N(q, qd))


# --- each built-in law against its book equation ------------------------------------------
def test_table_441_laws_equal_their_equations(arm):
    model = arm.with_params(m2=1.7)
    kp, kv, ki = np.array([100.0, 64.0]), np.array([20.0, 16.0]), np.array([30.0, 5.0])
    for _ in range(5):
        q, qd, ref = random_state()
        eps = RNG.uniform(-1, 1, 2)
        e, ed = ref[0] - q, ref[1] - qd
        v = kv * ed + kp * e
        M_hat, N_hat, G_hat = model.M(q), model.N(q, qd), model.G(q)       # numpy arm methods
        cases = [
            (C.computed_torque(model, kp, kv), None, M_hat @ (ref[2] + v) + N_hat),    # (4.4.14)
            (C.computed_torque(model, kp, kv, ki), eps,
             M_hat @ (ref[2] + v + ki * eps) + N_hat),                                 # (4.4.36)
            (C.approximate_computed_torque(model, kp, kv), None, M_hat @ (ref[2] + v) + N_hat),
            (C.pd_gravity(model, kp, kv), np.zeros(2), v + G_hat),                     # (4.4.49)
            (C.independent_joint(kp, kv, ki), eps, v + ki * eps),                      # Table 4.4.1
            (C.zero_torque(), None, np.zeros(2)),
        ]
        for ctl, z, expected in cases:
            tau, z_after = compiled_call(ctl, 0.3, q, qd, ref, z)
            assert np.allclose(tau, expected, rtol=1e-12, atol=1e-12), ctl.name
            dz = np.zeros(ctl.n_state)
            if ctl.n_state:                     # the integrator's derivative is the error
                law = ctl.prepared(2, 2)
                law.compiled(0.3, q, qd, *ref, ctl.params, z_after, dz)
                assert np.allclose(dz, e)


def test_digital_computed_torque_sample_by_sample(arm):
    """(4.5.3) with the filter (4.5.7): the law's memory, checked over three samples."""
    kp, kv, ki, Ts, nu = 100.0, 20.0, 40.0, 0.01, 0.3
    ctl = C.digital_computed_torque(arm, kp, kv, ki=ki, velocity_filter=C.VelocityFilter(nu=nu))
    z = ctl.state.copy()
    v = ev = np.zeros(2)
    q_prev, e_prev, eps = np.zeros(2), np.zeros(2), np.zeros(2)
    for k in range(3):
        q, qd, ref = random_state()
        tau, z = compiled_call(ctl, k * Ts, q, qd, ref, z, Ts=Ts)
        e = ref[0] - q
        v = nu * v + (q - q_prev) / Ts if k else np.zeros(2)
        ev = nu * ev + (e - e_prev) / Ts if k else np.zeros(2)
        expected = arm.M(q) @ (ref[2] + kv * ev + kp * e + ki * eps) + arm.N(q, v)
        assert np.allclose(tau, expected, rtol=1e-12, atol=1e-10), k
        q_prev, e_prev, eps = q, e, eps + Ts * e


def test_digital_encoder_rounds_like_digital_quantise(arm):
    counts = 512
    ctl = C.digital_computed_torque(arm, 100.0, 20.0,
                                    velocity_filter=C.VelocityFilter(counts_per_rev=counts))
    q, qd, ref = random_state()
    tau, _ = compiled_call(ctl, 0.0, q, qd, ref, Ts=0.005)
    qq = ctlib.digital.quantise(q, counts, "round")
    expected = arm.M(qq) @ (ref[2] + 100.0 * (ref[0] - qq)) + arm.N(qq, np.zeros(2))
    assert np.allclose(tau, expected)


def test_cartesian_laws_equal_their_equations():
    arm = ctlib.arms.two_link_planar(a1=2.0, a2=2.0)
    kp, kv = np.array([100.0, 81.0]), np.array([20.0, 18.0])
    for _ in range(4):
        q = np.array([RNG.uniform(-1, 1), RNG.uniform(0.4, 2.5)])     # away from J singular
        qd, ref = RNG.uniform(-1, 1, 2), tuple(RNG.uniform(-1, 1, (3, 2)))
        J, y = arm.jacobian(q), arm.fk(q)
        e, ed = ref[0] - y, ref[1] - J @ qd
        a = ref[2] - arm.jdot_qdot(q, qd) + kv * ed + kp * e
        for damping in (0.0, 0.3):
            ctl = C.cartesian_computed_torque(arm, kp, kv, damping=damping)
            x = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(2), a)      # (4.7.10)
            tau, _ = compiled_call(ctl, 0.0, q, qd, ref)
            assert np.allclose(tau, arm.M(q) @ x + arm.N(q, qd), rtol=1e-10, atol=1e-10)
        q0 = np.array([0.2, 1.2])
        approx = cart.approximate_cartesian_computed_torque(arm, None, kp, kv, q0)
        tau, _ = compiled_call(approx, 0.0, q, qd, ref)                       # (4.7.11)
        expected = arm.M(q) @ np.linalg.solve(arm.jacobian(q0), a) + arm.N(q, qd)
        assert np.allclose(tau, expected, rtol=1e-10, atol=1e-10)
        for form, map_ in (("transpose", J.T), ("identity", np.eye(2))):
            pdg = cart.cartesian_pd_gravity(arm, None, kp, kv, form=form)
            tau, _ = compiled_call(pdg, 0.0, q, qd, ref)                      # (4.7.13)
            assert np.allclose(tau, map_ @ (kv * ed + kp * e) + arm.G(q))


def test_orientation_error_of_the_three_link_law():
    arm3 = ctlib.arms.three_link_planar()
    q, qd = np.array([0.3, 0.8, -0.4]), np.array([0.1, -0.2, 0.3])
    ref = (np.array([1.2, 1.1, 2.9]), np.zeros(3), np.zeros(3))
    for orientation, e_phi in (("sin", math.sin(2.9 - 0.7)),
                               ("angle", (2.9 - 0.7 + math.pi) % (2 * math.pi) - math.pi)):
        pdg = cart.cartesian_pd_gravity(arm3, None, 10.0, 0.0, form="identity",
                                        orientation=orientation)
        tau, _ = compiled_call(pdg, 0.0, q, np.zeros(3), ref)
        assert tau[2] - arm3.G(q)[2] == pytest.approx(10.0 * e_phi)
    del qd


# --- a student's law ---------------------------------------------------------------------
def test_student_law_as_written_in_the_issue_equals_the_built_in(arm):
    M, N = arm.jit.M, arm.jit.N          # the arm's compiled primitives, callable inside a law

    def computed_torque(t, q, qd, q_d, qd_d, qdd_d, p):
        kp, kv = p[0], p[1]
        e, ed = q_d - q, qd_d - qd
        return M(q) @ (qdd_d + kv * ed + kp * e) + N(q, qd)

    res = ctlib.simulate(arm, computed_torque, BOOK_REF, t_final=10.0, dt=1e-3,
                         params=[100.0, 20.0])
    ref = ctlib.simulate(arm, C.computed_torque(arm, 100.0, 20.0), BOOK_REF, 10.0, dt=1e-3)
    assert res.compiled and res.ok
    assert np.abs(res.q - ref.q).max() < 1e-12 and np.abs(res.tau - ref.tau).max() < 1e-9
    # new gains: the same compiled law, nothing recompiled
    first = prepare(computed_torque, 2, 2, 2, 0)
    again = ctlib.simulate(arm, computed_torque, BOOK_REF, 1.0, params=[400.0, 40.0])
    assert prepare(computed_torque, 2, 2, 2, 0) is first and again.ok


def test_built_in_law_source_is_the_real_thing(arm):
    ctl = C.computed_torque(arm, 100, 20)
    src = ctl.source()
    assert "def pd_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p):" in src
    assert "return inverse_dynamics(q, qd, a, p[3 * n:])" in src
    assert "def independent_joint_pid" in inspect.getsource(C.independent_joint(1, 1).law)
    # what runs is that text: the generated module holds the same function, compiled
    gen = ctl.prepared(2, 2).python.__closure__
    assert inspect.getsourcefile(ctl.law).endswith("laws.py") and gen is not None


def test_a_stateful_student_law_pid(arm):
    ID = arm.jit.inverse_dynamics

    def pid(t, q, qd, q_d, qd_d, qdd_d, p, eps, deps):
        deps[:] = q_d - q
        return ID(q, qd, qdd_d + p[1] * (qd_d - qd) + p[0] * (q_d - q) + p[2] * eps)

    mine = ctlib.simulate(arm, C.Controller(pid, [100.0, 20.0, 300.0], state=2), BOOK_REF, 3.0,
                          tau_d=[2.0, 1.0])
    book = ctlib.simulate(arm, C.computed_torque(arm, 100.0, 20.0, ki=300.0), BOOK_REF, 3.0,
                          tau_d=[2.0, 1.0])
    assert np.abs(mine.q - book.q).max() < 1e-12 and np.abs(mine.eps - book.eps).max() < 1e-12
    with pytest.raises(TypeError, match="takes a state"):
        ctlib.simulate(arm, pid, BOOK_REF, 0.1, params=[1.0, 1.0, 1.0])


def test_a_changed_global_is_not_ignored(arm):
    ID = arm.jit.inverse_dynamics
    gains = {"kp": 100.0}
    KP = 100.0

    def law(t, q, qd, q_d, qd_d, qdd_d, p):
        return ID(q, qd, qdd_d + 20.0 * (qd_d - qd) + KP * (q_d - q))

    first = ctlib.simulate(arm, law, BOOK_REF, 1.0)
    KP = 400.0                                              # noqa: F841 (read by law)
    second = ctlib.simulate(arm, law, BOOK_REF, 1.0)
    expected = ctlib.simulate(arm, C.computed_torque(arm, 400.0, 20.0), BOOK_REF, 1.0)
    assert np.abs(second.q - expected.q).max() < 1e-12
    assert np.abs(first.q - second.q).max() > 1e-4
    del gains


# --- against independent loops: Examples 4.4-1 and 4.5-1 ---------------------------------
def test_examples_agree_with_an_independent_numpy_loop(arm):
    from benchmarks.contenders import numpy_rk4

    runs = numpy_rk4.build()
    cont = runs["continuous"][0][1](t_final=2.0)
    dig = runs["digital"][0][1](Ts=0.005, kp=100.0, kv=20.0, t_final=2.0)
    mine = ctlib.simulate(arm, C.computed_torque(arm, 100.0, 20.0), BOOK_REF, 2.0, dt=1e-3)
    mine_dig = ctlib.simulate(arm, C.digital_computed_torque(arm, 100.0, 20.0), BOOK_REF, 2.0,
                              dt=1e-3, Ts=0.005)
    assert np.abs(mine.q - cont.q).max() < 1e-12
    assert np.abs(mine_dig.q - dig.q).max() < 1e-12


# --- bad laws ----------------------------------------------------------------------------
def test_law_returning_none(arm):
    def forgot(t, q, qd, q_d, qd_d, qdd_d, p):
        tau = 100.0 * (q_d - q)         # noqa: F841

    with pytest.raises(LawError, match=r"the law 'forgot' returns None.*`return`"):
        ctlib.simulate(arm, forgot, BOOK_REF, 1.0)


def test_law_returning_nan(arm):
    def nan_later(t, q, qd, q_d, qd_d, qdd_d, p):
        if t > 0.25:
            return np.full(2, np.nan)
        return 100.0 * (q_d - q)

    res = ctlib.simulate(arm, nan_later, BOOK_REF, 1.0)
    assert "the law 'nan_later' returned a torque that is not finite" in res.status
    assert "t = 0.25" in res.status and res.t[-1] == pytest.approx(0.25)


@pytest.mark.parametrize("jit", [True, False])
def test_law_returning_the_wrong_shape(arm, jit):
    def three(t, q, qd, q_d, qd_d, qdd_d, p):
        return np.zeros(3)

    def column(t, q, qd, q_d, qd_d, qdd_d, p):
        return np.zeros((2, 1))

    with pytest.raises(LawError, match=r"'three' returned 3 torque\(s\) at t = 0 s.*2 joints"):
        ctlib.simulate(arm, three, BOOK_REF, 1.0, jit=jit)
    with pytest.raises(LawError, match=r"'column' return.*shape \(n,\)"):
        ctlib.simulate(arm, column, BOOK_REF, 1.0, jit=jit)


@pytest.mark.parametrize("jit", [True, False])
def test_law_that_raises(arm, jit):
    def strict(t, q, qd, q_d, qd_d, qdd_d, p):
        if t >= 0.5:
            raise ValueError("gains out of range")
        return 100.0 * (q_d - q)

    with pytest.raises(LawError, match=r"'strict' raised ValueError at t = 0.5 s: gains out"):
        ctlib.simulate(arm, strict, BOOK_REF, 1.0, jit=jit)


def test_law_numba_cannot_compile_runs_as_python_with_one_warning(arm):
    def uses_a_dict(t, q, qd, q_d, qd_d, qdd_d, p):
        gains = {"kp": 100.0}
        return ctlib.arms.two_link_planar().M(q) @ (gains["kp"] * (q_d - q))

    def plain(t, q, qd, q_d, qd_d, qdd_d, p):
        return arm.M(q) @ (100.0 * (q_d - q))

    with pytest.warns(LawCompileWarning, match=r"'plain'.*line \d+.*runs as plain Python") as rec:
        res = ctlib.simulate(arm, plain, BOOK_REF, 0.2)
    text = str(rec[0].message)
    assert len(rec) == 1 and not res.compiled and res.ok
    assert "Traceback" not in text and "`return arm.M(q) @ (100.0 * (q_d - q))`" in text
    assert "bind what it needs before the def" in text
    same = ctlib.simulate(arm, C.Controller(plain, []), BOOK_REF, 0.2, jit=False)
    assert np.abs(same.q - res.q).max() == 0.0
    del uses_a_dict


def test_law_with_a_wrong_signature(arm):
    with pytest.raises(TypeError, match=r"law\(t, q, qd, q_d, qd_d, qdd_d, p\)"):
        ctlib.simulate(arm, lambda t, q: q, BOOK_REF, 0.1)


# --- a student's law is kept on disk, and never stale ----------------------------------
LAW_SCRIPT = """
import math, sys
import numpy as np, ctlib
arm = ctlib.arms.two_link_planar()
ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
ID = arm.jit.inverse_dynamics
KP = float(sys.argv[1])

def my_law(t, q, qd, q_d, qd_d, qdd_d, p):
    return ID(q, qd, qdd_d + p[0] * (qd_d - qd) + KP * (q_d - q))

res = ctlib.simulate(arm, my_law, ref, 1.0, params=[20.0])
law = ctlib.controllers.Controller(my_law, [20.0]).prepared(2, 2)
print(sum(law.compiled.stats.cache_hits.values()), repr(float(res.q[-1, 0])))
"""


def test_a_students_law_is_loaded_from_disk_in_a_new_kernel(tmp_path):
    import os
    import subprocess
    import sys

    env = dict(os.environ, CTLIB_CACHE_DIR=str(tmp_path / "cache"))
    script = tmp_path / "student.py"
    script.write_text(LAW_SCRIPT)

    def run(kp):
        out = subprocess.run([sys.executable, str(script), str(kp)], env=env, check=True,
                             capture_output=True, text=True).stdout.split()
        return int(out[-2]), float(out[-1])

    hits1, q1 = run(100.0)
    hits2, q2 = run(100.0)
    hits3, q3 = run(400.0)                     # a changed global: compiled anew, not stale
    assert hits1 == 0 and hits2 >= 1 and q1 == q2
    assert hits3 == 0 and q3 != q1
    assert len(list((tmp_path / "cache").glob("userlaw_*.py"))) == 2


# --- the law's text in the loop's form (ctlib.jit._in_loop_form) -----------------------
LOOP_FORM_LAW = '''def law(t, q, qd, q_d, qd_d, qdd_d, p):
    """ω_n: a docstring with non-ASCII text, τ."""
    kp, kv = p[0], p[1]   # ω_n² and 2 ω_n (non-ASCII before a return on a later line)
    def helper(x):
        return x * 2
    if kp > 1:  # τ
        return (kv * (qd_d - qd)
                + kp * (q_d - q))
    y = lambda x: x
    ωn = kp
    return helper(y(q)) * ωn  # a non-ASCII name: AST columns count bytes
'''


def test_the_loop_form_changes_only_the_signature_and_the_returns():
    import ast

    from ctlib.jit import _in_loop_form

    out = _in_loop_form(LOOP_FORM_LAW, 7)
    fn = ast.parse(out).body[0]
    assert [a.arg for a in fn.args.args][-2:] == ["_ctlib_z", "_ctlib_dz"]
    wrapped = [r for r in ast.walk(fn) if isinstance(r, ast.Return)
               and isinstance(r.value, ast.Call) and getattr(r.value.func, "id", "") == "_ctlib_as_torque"]
    assert len(wrapped) == 2                          # the law's two returns, not the helper's
    assert "    return _ctlib_as_torque((helper(y(q)) * ωn))  # a non-ASCII" in out
    # the same program as the law with its returns wrapped ...
    class Wrap(ast.NodeTransformer):
        def visit_FunctionDef(self, node):
            return node if node is not law_def else self.generic_visit(node)

        def visit_Lambda(self, node):
            return node

        def visit_Return(self, node):
            call = ast.Call(ast.Name("_ctlib_as_torque", ast.Load()), [node.value], [])
            return ast.copy_location(ast.Return(call), node)

    law_def = ast.parse(LOOP_FORM_LAW).body[0]
    law_def.args.args += [ast.arg("_ctlib_z"), ast.arg("_ctlib_dz")]
    assert ast.dump(Wrap().visit(law_def)) == ast.dump(fn)
    # ... and the text as written: lines the same but for the inserted words and closing brackets
    for mine, theirs in zip(out.splitlines(), LOOP_FORM_LAW.splitlines(), strict=True):
        mine = mine.replace("_ctlib_as_torque((", "").replace(", _ctlib_z, _ctlib_dz", "")
        assert mine.replace(")", "") == theirs.replace(")", "") and mine.count(")") - theirs.count(")") in (0, 2)
    # a law with a state keeps its signature; what cannot be edited is left to the in-memory path
    stateful = "def pid(t, q, qd, q_d, qd_d, qdd_d, p, z, dz):\n    dz[:] = q_d - q\n    return z\n"
    assert _in_loop_form(stateful, 9) == stateful.replace("return z", "return _ctlib_as_torque((z))")
    assert _in_loop_form("def f(t, q, *rest):\n    return q\n", 7) is None
    # a character str.splitlines() breaks at but Python does not, before a return
    odd = "def f(t, q, qd, q_d, qd_d, qdd_d, p):\n    s = 'a\u2028b'; return q\n"
    assert _in_loop_form(odd, 7).endswith("s = 'a\u2028b'; return _ctlib_as_torque((q))\n")
    assert _in_loop_form("x = 1\n", 7) is None


def test_a_law_in_the_loop_form_gives_what_it_gives_as_python(arm):
    from ctlib.jit import _disk_source

    ID = arm.jit.inverse_dynamics

    def two_returns(t, q, qd, q_d, qd_d, qdd_d, p):
        kp, kv = p[0], p[1]
        if t < 0.5:                       # two returns, the second written over two lines
            return ID(q, qd, qdd_d + kv * (qd_d - qd) + kp * (q_d - q))
        return (kv * (qd_d - qd)
                + kp * (q_d - q) + ID(q, 0.0 * qd, 0.0 * q))

    assert "_ctlib_as_torque((" in _disk_source(two_returns, 7)
    fast = ctlib.simulate(arm, two_returns, BOOK_REF, 1.0, params=[100.0, 20.0])
    slow = ctlib.simulate(arm, two_returns, BOOK_REF, 1.0, params=[100.0, 20.0], jit=False)
    assert fast.compiled and not slow.compiled
    assert np.abs(fast.q - slow.q).max() < 1e-12 and np.abs(fast.tau - slow.tau).max() < 1e-9


def test_a_law_returning_a_tuple_is_compiled_from_its_text(arm, tmp_path, monkeypatch):
    from ctlib import codegen
    from ctlib.jit import _disk_source

    monkeypatch.setenv("CTLIB_CACHE_DIR", str(tmp_path))

    def two_numbers(t, q, qd, q_d, qd_d, qdd_d, p):
        e1, e2 = q_d[0] - q[0], q_d[1] - q[1]
        return p[0] * e1 + p[1] * (qd_d[0] - qd[0]), p[0] * e2 + p[1] * (qd_d[1] - qd[1])

    source = _disk_source(two_numbers, 7)
    assert "_ctlib_as_torque((p[0] * e1" in source
    fast = ctlib.simulate(arm, two_numbers, BOOK_REF, 1.0, params=[100.0, 20.0])
    assert fast.compiled and codegen.generated_path("userlaw", source).exists()   # the text compiled
    slow = ctlib.simulate(arm, two_numbers, BOOK_REF, 1.0, params=[100.0, 20.0], jit=False)
    assert np.abs(fast.q - slow.q).max() < 1e-12
