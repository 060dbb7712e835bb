# test_section46.py - tests of ctlib.section46 (notebook 4.6, optimal outer loop)
"""LQ design of the computed-torque outer loop: Riccati solutions, margins, runs, checks."""
import math
import time

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

import ctlib
from ctlib import section46 as s46
from ctlib.controllers import lq_gains, lq_gains_riccati

WEIGHTS = [(1.0, 0.0, 1.0), (1e4, 200.0, 1.0), (2.0, 3.0, 5.0), (400.0, 10.0, 0.1)]


def test_rank_tests():
    assert s46.rank_tests(1.0, 0.0)["rank_V"] == 2
    assert s46.rank_tests(0.0, 1.0)["rank_V"] == 1          # position error not observed
    t = s46.rank_tests(np.eye(2), np.zeros((2, 2)))
    assert t["rank_U"] == 4 and t["rank_V"] == 4 and t["states"] == 4
    np.testing.assert_allclose(s46.sqrt_psd(np.diag([4.0, 9.0])), np.diag([2.0, 3.0]))
    with pytest.raises(ValueError, match="semidefinite"):
        s46.sqrt_psd(np.diag([1.0, -1.0]))


def test_riccati_blocks_are_the_three_equations():
    b = s46.riccati_blocks().blocks
    assert str(b[0, 0]) == "-P2*R**(-1)*P2.T + Q_p"
    assert str(b[0, 1]) == "P1 - P2*R**(-1)*P4"
    assert str(b[1, 1]) == "P2 - P4*R**(-1)*P4 + Q_v + P2.T"


def test_riccati_scalar_solution_is_4_6_15_and_solves_the_riccati_equation():
    sol = s46.riccati_scalar_solution()
    qp, qv, r = sol["symbols"]
    A, B = s46.double_integrator(1)
    for w in WEIGHTS:
        subs = dict(zip((qp, qv, r), w))
        P = np.array(sol["P"].subs(subs).evalf(), dtype=float)
        np.testing.assert_allclose(P, solve_continuous_are(A, B, np.diag(w[:2]), [[w[2]]]),
                                   rtol=1e-10, atol=1e-12)
        kp, kv = float(sol["kp"].subs(subs)), float(sol["kv"].subs(subs))
        np.testing.assert_allclose([kp, kv], [math.sqrt(w[0] / w[2]),
                                              math.sqrt(2 * math.sqrt(w[0] / w[2]) + w[1] / w[2])])
    assert len(sol["solutions"]) == 4


@pytest.mark.parametrize("Qp, Qv, R", WEIGHTS + [([1e6, 1e4], [0.0, 50.0], [1.0, 2.0])])
def test_closed_form_and_riccati_equal_control_lqr(Qp, Qv, R):
    Kp_l, Kv_l = s46.lqr_gains(np.diag(np.atleast_1d(Qp)), np.diag(np.atleast_1d(Qv)),
                               np.diag(np.atleast_1d(R)))
    kp, kv = lq_gains(Qp, Qv, R)
    np.testing.assert_allclose(np.diag(np.atleast_1d(kp)), Kp_l, atol=1e-9)
    np.testing.assert_allclose(np.diag(np.atleast_1d(kv)), Kv_l, atol=1e-9)


def test_matrix_closed_form_holds_only_for_commuting_weights():
    Qp = np.array([[100.0, 30.0], [30.0, 50.0]])
    for Qv, R, holds in [(10 * np.eye(2), np.eye(2), True), (np.zeros((2, 2)), 3 * np.eye(2), True),
                         (np.diag([1.0, 40.0]), np.eye(2), False),
                         (10 * np.eye(2), np.diag([1.0, 4.0]), False)]:
        Kp_m, Kv_m = s46.matrix_closed_form(Qp, Qv, R)
        Kp_r, Kv_r = lq_gains_riccati(Qp, Qv, R)
        Kp_l, Kv_l = s46.lqr_gains(Qp, Qv, R)
        np.testing.assert_allclose(Kp_r, Kp_l, atol=1e-8)
        np.testing.assert_allclose(Kv_r, Kv_l, atol=1e-8)
        gap = max(np.abs(Kp_m - Kp_r).max(), np.abs(Kv_m - Kv_r).max())
        assert (gap < 1e-9) == holds
    assert s46.commute(Qp, np.diag([1.0, 40.0])) == pytest.approx(1170.0)


def test_margins_and_return_difference():
    gm, pm, wc = s46.margins(100.0, 20.0)
    assert math.isinf(gm)
    assert (pm, wc) == pytest.approx(s46.phase_margin_formula(100.0, 20.0), abs=1e-8)
    # closed form by hand: w_c^2 = (400 + sqrt(160000 + 40000)) / 2
    wc2 = (400 + math.sqrt(2e5)) / 2
    assert wc == pytest.approx(math.sqrt(wc2))
    assert pm == pytest.approx(math.degrees(math.atan(20 * math.sqrt(wc2) / 100)))
    pm_min = math.degrees(math.atan(math.sqrt(2 * (1 + math.sqrt(2)))))
    for kp in (1.0, 100.0, 1e4):
        assert s46.phase_margin_formula(*lq_gains(kp**2, 0.0, 1.0))[0] == pytest.approx(pm_min)
    assert s46.return_difference_min(100.0, 20.0) >= 1 - 1e-9
    assert s46.return_difference_min(100.0, 6.0) < 0.6
    Kp, Kv = lq_gains_riccati(np.array([[100.0, 30.0], [30.0, 50.0]]), np.diag([1.0, 40.0]), np.eye(2))
    assert s46.return_difference_min(Kp, Kv) >= 1 - 1e-9


def test_lq_optimal_weights_invert_4_6_15():
    for kp, kv in [(100.0, 20.0), (625.0, 50.0), (100.0, math.sqrt(200.0))]:
        w = s46.lq_optimal_weights(kp, kv, R=2.0)
        np.testing.assert_allclose(lq_gains(w[0], max(w[1], 0.0), 2.0), (kp, kv), rtol=1e-9)
    assert s46.lq_optimal_weights(100.0, 6.0) is None
    assert s46.damping_ratio(100.0, 20.0) == pytest.approx(1.0)


def test_lq_cost_along_the_run_equals_half_x0_P_x0():
    Qp, Qv, R = 1e4, 200.0, 1.0
    kp, kv = lq_gains(Qp, Qv, R)
    res = s46.ct_run(kp, kv, t_final=3.0)
    A, B = s46.double_integrator(1)
    P = solve_continuous_are(A, B, np.diag([Qp, Qv]), [[R]])
    x0 = [np.array([0.0, 0.1 * math.pi]), np.array([0.1, 0.0])]   # e(0), e'(0) per joint
    assert s46.lq_cost(res, Qp, Qv, R, kp, kv) == pytest.approx(sum(0.5 * x @ P @ x for x in x0), rel=1e-4)


def test_robustness_runs():
    rows = s46.robustness_table([("critical", 100.0, 20.0), ("underdamped", 100.0, 6.0)])
    err = {(r["design"], r["law"]): r["max_error"] for r in rows}
    assert err["underdamped", "pd_gravity"] > err["critical", "pd_gravity"]
    assert all(r["status"] == "ok" for r in rows)
    assert [r["lq_optimal"] for r in rows] == [True, True, False, False]
    plant = s46.mismatched_plant(1.0, 0.1)
    assert plant.values["m2"] == 2.0 and plant.values["fd1"] == 0.1
    # the plain-function coupled law with diagonal gains equals the compiled PD-gravity
    kp, kv = lq_gains([1e6, 1e4], [0.0, 0.0], 1.0)
    slow = ctlib.simulate(plant, s46.coupled_pd_gravity(np.diag(kp), np.diag(kv)),
                          s46.example_reference(), 0.5, dt=0.005)
    fast = s46.gain_run(kp, kv, t_final=0.5, dt=0.005)
    np.testing.assert_allclose(slow.q, fast.q, atol=1e-10)


# --- dashboards --------------------------------------------------------------------------

def timed(update, **params):
    start = time.perf_counter()
    text = update(**params)
    return text, (time.perf_counter() - start) * 1e3


def test_tradeoff_dashboard():
    update, fig, controls = s46.tradeoff_dashboard()
    assert set(controls) == {"Qp", "Qv", "R"}
    for params in ({}, {"R": 0.01}, {"R": 100.0}, {"Qv": 0.01}, {"Qp": 1e8, "R": 0.001}):
        text, ms = timed(update, **params)
        print(f"tradeoff dashboard {params}: {ms:.1f} ms")
        kp, kv = lq_gains(params.get("Qp", 1e4), params.get("Qv", 200.0), params.get("R", 1.0))
        poles = fig.axes[0].get_lines()[0]
        got = np.sort_complex(np.asarray(poles.get_xdata()) + 1j * np.asarray(poles.get_ydata()))
        np.testing.assert_allclose(got, np.sort_complex(np.roots([1.0, kv, kp])), atol=1e-9)
        assert f"Kp = {kp:.4g}" in text
    text = update()
    assert "Kp = 100, Kv = 20 (zeta = 1.000)" in text and "phase margin 76.3 deg" in text
    e2 = fig.axes[1].get_lines()[1].get_ydata()
    assert e2[0] == pytest.approx(0.1)                    # e_2(0) = 0.1 rad


def test_robustness_dashboard():
    update, fig, controls = s46.robustness_dashboard()
    for params in ({}, {"law": "approximate_ct"}, {"payload": 0.0, "friction": 0.0},
                   {"kp_hand": 100.0, "kv_hand": 20.0}, {"Qp": 1e6, "Qv": 500.0}):
        text, ms = timed(update, **params)
        print(f"robustness dashboard {params}: {ms:.1f} ms")
    assert "not LQ-optimal for any weights: kv^2 = 36 < 2 kp = 200" in update()
    assert "LQ-optimal for Qp = 1e+04, Qv = 200" in update(kp_hand=100.0, kv_hand=20.0)
    update(payload=0.0, friction=0.0, law="approximate_ct")    # no mismatch: approximate CT is exact
    e_lq = fig.axes[0].get_lines()[1].get_ydata()
    assert e_lq[-1] < 1e-3 and e_lq[0] == pytest.approx(0.1)


# --- exercise checks -----------------------------------------------------------------------

def right_riccati(qp, qv, r):
    p2 = math.sqrt(qp * r)
    p4 = math.sqrt(r * (2 * p2 + qv))
    return p2 * p4 / r, p2, p4


def test_check_4_6_1(capsys):
    assert not ctlib.exercises.check_4_6_1(None)
    assert "not done yet" in capsys.readouterr().out
    assert ctlib.exercises.check_4_6_1(right_riccati)
    capsys.readouterr()
    def other_root(qp, qv, r):                  # also solves (4.6.6), but P is indefinite
        p1, p2, p4 = right_riccati(qp, qv, r)
        return -p1, p2, -p4

    assert not s46.check_4_6_1(other_root)
    out = capsys.readouterr().out
    assert "✓ A^T P + P A" in out and "not positive definite" in out
    assert not s46.check_4_6_1(lambda qp, qv, r: (1.0, 1.0))
    assert "raised ValueError" in capsys.readouterr().out


def test_check_4_6_2(capsys):
    good = {"inverse": (625.0**2, 1250.0, 1.0), "robust": ([1e6, 1e4], [0.0, 0.0], 1.0)}
    assert ctlib.exercises.check_4_6_2(good)
    capsys.readouterr()
    assert not s46.check_4_6_2({"inverse": (625.0, 50.0, 1.0), "robust": (1e4, 200.0, 1.0)})
    out = capsys.readouterr().out
    assert "invert (4.6.15)" in out and "weight the position error more" in out
    assert not s46.check_4_6_2({"inverse": (625.0**2, 1250.0, 1.0), "robust": (1e8, 0.0, 1e-2)})
    assert "raise R or lower Qp" in capsys.readouterr().out
    assert not s46.check_4_6_2({"robust": None})
    assert "keys" in capsys.readouterr().out
    assert not s46.check_4_6_2(None)
