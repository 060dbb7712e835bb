"""Input checking of ctlib.simulate and ctlib.simulate_many (issue 12)."""
import importlib
import math
import time
import tracemalloc

import numpy as np
import pytest

import ctlib
from ctlib import controllers as C

sim = importlib.import_module("ctlib.simulate")     # the module (ctlib.simulate is the function)

BOOK_REF = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])


@pytest.fixture(scope="module")
def arm():
    return ctlib.arms.two_link_planar()


@pytest.fixture(scope="module")
def ctl(arm):
    return C.computed_torque(arm, 100.0, 20.0)


# --- 1. the reference table is never stale -------------------------------------------------

AMP = 0.1


def global_reference(t):
    """A student's reference that reads the global AMP."""
    return BOOK_REF_SCALED(AMP)(t)


def BOOK_REF_SCALED(amp):
    return ctlib.paths.sinusoid([amp, amp], 2.0, [0.0, math.pi / 2])


def test_reference_reading_a_changed_global_is_evaluated_again(arm, ctl, monkeypatch):
    small = ctlib.simulate(arm, ctl, global_reference, 1.0)
    monkeypatch.setattr(f"{__name__}.AMP", 0.5)
    large = ctlib.simulate(arm, ctl, global_reference, 1.0)
    np.testing.assert_allclose(large.q_desired, 5 * small.q_desired, rtol=1e-12, atol=1e-15)
    expected = ctlib.simulate(arm, ctl, BOOK_REF_SCALED(0.5), 1.0)
    np.testing.assert_array_equal(large.q, expected.q)


def test_path_changed_in_place_is_evaluated_again(arm, ctl):
    path = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
    before = ctlib.simulate(arm, ctl, path, 1.0)
    path.amplitude[0] = 0.5                                   # in place: same object
    after = ctlib.simulate(arm, ctl, path, 1.0)
    q, qd, qdd = path(after.t)
    np.testing.assert_array_equal(after.q_desired, q)
    np.testing.assert_array_equal(after.qdd_desired, qdd)
    assert after.q_desired[:, 0] == pytest.approx(5 * before.q_desired[:, 0], abs=1e-15)
    path.omega = np.full(2, 2 * math.pi)                      # an attribute rebound
    np.testing.assert_array_equal(ctlib.simulate(arm, ctl, path, 1.0).qd_desired, path(after.t)[1])


def test_equal_paths_share_one_cached_table_and_functions_are_not_cached(arm, ctl):
    sim._REFERENCE_CACHE.clear()
    ctlib.simulate(arm, ctl, ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2]), 1.0)
    ctlib.simulate(arm, ctl, ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2]), 1.0)
    assert len(sim._REFERENCE_CACHE) == 1
    ctlib.simulate(arm, ctl, lambda t: BOOK_REF(t), 1.0)

    class Mine(ctlib.paths.SinusoidPath):                   # not a ctlib class: may read anything
        pass
    ctlib.simulate(arm, ctl, Mine(np.array([0.1, 0.1]), np.array([2.0, 2.0]), np.zeros(2)), 1.0)
    assert len(sim._REFERENCE_CACHE) == 1


def test_reference_cache_is_bounded_in_bytes(arm, ctl, monkeypatch):
    sim._REFERENCE_CACHE.clear()
    one = 8 * (2001 * 3 * 2 + 2001)                           # table + half-step times, 1 s run
    monkeypatch.setattr(sim, "_REFERENCE_CACHE_BYTES", int(2.5 * one))
    for amp in (0.1, 0.2, 0.3, 0.4):
        ctlib.simulate(arm, ctl, BOOK_REF_SCALED(amp), 1.0)
    assert len(sim._REFERENCE_CACHE) == 2
    ctlib.simulate(arm, ctl, BOOK_REF_SCALED(0.1), 3.0)       # larger than the budget: not kept
    assert len(sim._REFERENCE_CACHE) == 2
    sim._REFERENCE_CACHE.clear()


# --- 2. memory -------------------------------------------------------------------------------

def test_huge_run_is_refused_before_allocating(arm, ctl):
    tracemalloc.start()
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"needs about 3\.27 TiB of memory .* limit of 2 GiB"
                                         r".*t_final <= 59\d\d s or use a larger step dt >= "):
        ctlib.simulate(arm, ctl, BOOK_REF, 1e7)
    elapsed = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert elapsed < 0.5 and peak < 1e6


def test_memory_limit_is_a_module_constant(arm, ctl, monkeypatch):
    monkeypatch.setattr(sim, "MAX_RUN_BYTES", 10**6)
    with pytest.raises(ValueError, match=r"needs about 1\.03 MiB .*limit of 977 KiB .*t_final "
                                         r"<= 2\.777 s or use a larger step dt >= 0\.00108 s"):
        ctlib.simulate(arm, ctl, BOOK_REF, 3.0)
    assert ctlib.simulate(arm, ctl, BOOK_REF, 1.0).ok


# --- 3. clear messages -----------------------------------------------------------------------

@pytest.mark.parametrize("tau_d, shape", [([1.0, 2.0, 3.0], r"\(3,\)"),
                                          (np.ones((2, 1)), r"\(2, 1\)")])
def test_disturbance_of_the_wrong_shape(arm, ctl, tau_d, shape):
    with pytest.raises(ValueError, match=r"tau_d must be a scalar or an array of shape \(2,\) "
                                         rf".*2-joint arm.*got shape {shape}"):
        ctlib.simulate(arm, ctl, BOOK_REF, 1.0, tau_d=tau_d)


def test_disturbance_function_of_the_wrong_shape(arm, ctl):
    with pytest.raises(ValueError, match=r"tau_d\(t\) must return a scalar or an array of shape "
                                         r"\(2,\).*got shape \(3,\) at t = 0 s"):
        ctlib.simulate(arm, ctl, BOOK_REF, 1.0, tau_d=lambda t: np.ones(3))
    with pytest.raises(TypeError, match=r"tau_d must be .* got 'x'"):
        ctlib.simulate(arm, ctl, BOOK_REF, 1.0, tau_d="x")


def test_disturbance_scalar_function_and_constant_agree(arm, ctl):
    const = ctlib.simulate(arm, ctl, BOOK_REF, 1.0, tau_d=[1.0, 0.5])
    per_time = ctlib.simulate(arm, ctl, BOOK_REF, 1.0, tau_d=lambda t: [1.0, 0.5] if t >= 0 else 0)
    np.testing.assert_array_equal(const.q, per_time.q)


def scalar_reference(t):
    """Example 4.4-1's path written for one time t, with math."""
    w = math.pi
    return ([0.1 * math.sin(w * t), 0.1 * math.cos(w * t)],
            [0.1 * w * math.cos(w * t), -0.1 * w * math.sin(w * t)],
            [-0.1 * w**2 * math.sin(w * t), -0.1 * w**2 * math.cos(w * t)])


def test_reference_written_for_a_scalar_time_is_accepted(arm, ctl):
    vector = ctlib.simulate(arm, ctl, BOOK_REF, 2.0)
    scalar = ctlib.simulate(arm, ctl, scalar_reference, 2.0)
    np.testing.assert_allclose(scalar.q_desired, vector.q_desired, rtol=0, atol=1e-15)
    np.testing.assert_allclose(scalar.qdd_desired, vector.qdd_desired, rtol=0, atol=1e-13)
    np.testing.assert_allclose(scalar.q, vector.q, rtol=0, atol=1e-12)
    with_if = ctlib.simulate(arm, ctl, lambda t: BOOK_REF(t) if t >= 0 else None, 1.0)
    np.testing.assert_array_equal(with_if.q_desired, vector.q_desired[:1001])


def test_reference_failing_at_a_later_time_says_when(arm, ctl):
    def ref(t):
        if t > 0.5:
            raise ValueError("out of the workspace")
        return scalar_reference(t)
    with pytest.raises(ValueError, match=r"the reference failed at t = 0\.5005 s: ValueError: "
                                         "out of the workspace"):
        ctlib.simulate(arm, ctl, ref, 1.0)


@pytest.mark.parametrize("reference, message", [
    (lambda t: None, r"the reference returned None; .*three arrays .*`return` missing"),
    (lambda t: BOOK_REF(t)[:2], r"three arrays \(q_d, qd_d, qdd_d\), got a tuple of length 2"),
    (lambda t: 1.0, r"three arrays \(q_d, qd_d, qdd_d\), got float"),
    (lambda t: (np.zeros((t.size, 3)),) * 3, r"gives q_d of shape \(2001, 3\) for 2001 times; "
                                             r"expected \(2001, 2\) for a 2-joint arm"),
])
def test_reference_returning_the_wrong_thing(arm, ctl, reference, message):
    with pytest.raises(ValueError, match=message):
        ctlib.simulate(arm, ctl, reference, 1.0)


def test_reference_failing_for_arrays_and_scalars_keeps_its_error(arm, ctl):
    def broken(t):
        raise TypeError("something else")
    with pytest.raises(TypeError, match=r"failed when called with the array of 2001 times .*"
                                        r"TypeError: something else"):
        ctlib.simulate(arm, ctl, broken, 1.0)
    with pytest.raises(ValueError, match=r"q_d\[0\] = nan at t = 0 s"):
        ctlib.simulate(arm, ctl, lambda t: (np.full((t.size, 2), np.nan),) * 3, 1.0)


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(t_final="10"), TypeError, r"t_final \(the length of the run in s\) must be a number, "
                                    r"got '10' \(str\)"),
    (dict(t_final=1.0, dt=True), TypeError, r"the step dt \(in s\) must be a number, got True"),
    (dict(t_final=1.0, dt=-1), ValueError, "the step dt must be a positive number of seconds"),
    (dict(t_final=1.0, Ts="0.1"), TypeError, r"sample period Ts \(in s\) must be a number"),
    (dict(t_final=1.3, dt=0.2), ValueError, r"t_final = 1\.3 s is not a whole number of steps "
                                            r"dt = 0\.2 s .*use t_final = 1\.2 or 1\.4 s"),
    (dict(t_final=1.0, dt=0.01, Ts=2.0), ValueError, r"sample period Ts = 2 s is longer than "
                                                     r"the run t_final = 1 s"),
    (dict(t_final=1.0, bound=0.0), ValueError, "bound must be positive"),
    (dict(t_final=1.0, bound=math.nan), ValueError, "bound must be positive.*got nan"),
    (dict(t_final=1.0, bound="big"), TypeError, "bound .* must be a number"),
    (dict(t_final=1.0, x0=[0.0, math.nan, 0.0, 0.0]), ValueError, r"x0 must be finite, but "
                                                                  r"x0\[1\] = nan"),
    (dict(t_final=1.0, x0=["a", 0, 0, 0]), TypeError, "x0 must be the flat state"),
])
def test_bad_scalar_arguments(arm, ctl, kwargs, error, message):
    with pytest.raises(error, match=message):
        ctlib.simulate(arm, ctl, BOOK_REF, **kwargs)


def test_numpy_numbers_are_accepted(arm, ctl):
    plain = ctlib.simulate(arm, ctl, BOOK_REF, 1.0, dt=1e-3)
    for dt in (np.float32(1e-3), np.float64(1e-3), np.array(1e-3)):
        res = ctlib.simulate(arm, ctl, BOOK_REF, np.float32(1.0), dt=dt)
        assert res.dt == 1e-3 and res.t[-1] == 1.0
        np.testing.assert_array_equal(res.q, plain.q)
    res = ctlib.simulate(arm, ctl, BOOK_REF, np.int64(2), dt=np.int32(1), bound=np.int64(10**9))
    assert res.t.tolist() == [0.0, 1.0, 2.0]
    digital = ctlib.simulate(arm, C.digital_computed_torque(arm, 100.0, 20.0), BOOK_REF, 1.0,
                             dt=np.float32(0.005), Ts=np.float32(0.02))
    assert digital.ok and digital.sample_times.size == 51
    assert ctlib.simulate(arm, ctl, BOOK_REF, 10.0, dt=1e-3).t.size == 10001   # 10/1e-3 fine


# --- 4. simulate_many with bad jobs --------------------------------------------------------

@pytest.mark.parametrize("workers", [1, 2])
def test_simulate_many_names_the_failed_jobs_and_keeps_the_others(arm, ctl, workers):
    good = dict(arm=arm, controller=ctl, reference=BOOK_REF, t_final=0.5)
    jobs = [good, {**good, "dt": -1}, {**good, "t_final": 0.2},
            {k: v for k, v in good.items() if k != "t_final"}]
    with pytest.raises(sim.SimulationBatchError,
                       match=r"2 of 4 simulations failed -- job 1: ValueError: the step dt must "
                             r"be a positive .*; job 3: TypeError: .*t_final") as info:
        ctlib.simulate_many(jobs, workers=workers)
    err = info.value
    assert sorted(err.errors) == [1, 3] and isinstance(err.__cause__, ValueError)
    assert err.results[1] is None and err.results[3] is None
    np.testing.assert_array_equal(err.results[0].q, ctlib.simulate(**good).q)
    assert err.results[2].t[-1] == pytest.approx(0.2)


def test_simulate_many_keeps_its_threads_and_works_in_the_caller_too(arm):
    import threading

    seen = set()

    def law(t, q, qd, q_d, qd_d, qdd_d, p):          # plain Python (jit=False): it can record
        seen.add(threading.get_ident())
        return 0.0 * q

    jobs = [dict(arm=arm, controller=law, reference=BOOK_REF, t_final=0.3, jit=False)] * 6
    ctlib.simulate_many(jobs, workers=2)
    before = threading.active_count()
    for _ in range(3):
        ctlib.simulate_many(jobs, workers=2)
    assert threading.active_count() == before          # no new threads for later calls
    assert threading.get_ident() in seen and len(seen) == 2


def test_an_interrupted_simulate_many_starts_no_more_runs(arm, monkeypatch):
    import threading
    import time

    started = []

    def slow(t, q, qd, q_d, qd_d, qdd_d, p):           # plain Python: about 30 ms a run
        return 0.0 * q

    jobs = [dict(arm=arm, controller=slow, reference=BOOK_REF, t_final=0.3, jit=False)] * 30
    original = sim.simulate

    def counted(**kwargs):                               # Ctrl-C reaches the calling thread
        started.append(threading.current_thread())
        if threading.current_thread() is threading.main_thread():
            raise KeyboardInterrupt
        return original(**kwargs)

    monkeypatch.setattr(sim, "simulate", counted)
    with pytest.raises(KeyboardInterrupt):
        ctlib.simulate_many(jobs, workers=2)
    time.sleep(0.3)                                      # the helper finishes the run it had
    n = len(started)
    time.sleep(0.3)
    assert n == len(started) and n <= 4                  # no new runs, not the other 28


def test_simulate_many_checks_workers(arm, ctl):
    with pytest.raises(ValueError, match="workers must be a positive whole number"):
        ctlib.simulate_many([], workers=-1)
    with pytest.raises(sim.SimulationBatchError, match="job 0: TypeError"):
        ctlib.simulate_many([[1, 2]])
    assert ctlib.simulate_many([]) == []


def test_t_final_close_to_the_grid_is_rounded_far_from_it_refused(arm, ctl):
    circle_period = ctlib.simulate(arm, ctl, BOOK_REF, 2 * math.pi, dt=1e-3)   # 6283.19 steps
    assert circle_period.t[-1] == pytest.approx(6.283)
    assert ctlib.simulate(arm, ctl, BOOK_REF, 1.004, dt=0.1).t[-1] == pytest.approx(1.0)
    with pytest.raises(ValueError, match=r"t_final = 1\.01 s is not a whole number of steps "
                                         r"dt = 0\.1 s \(t_final/dt = 10\.1\).*1 or 1\.1 s"):
        ctlib.simulate(arm, ctl, BOOK_REF, 1.01, dt=0.1)
