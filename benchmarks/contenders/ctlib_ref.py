# benchmarks/contenders/ctlib_ref.py - ctlib itself: the reference every contender is compared with
"""ctlib as the course uses it: ``ctlib.simulate`` with a built-in controller.

The arm is derived with sympy and its dynamics plus the RK4 loop of
``ctlib/simloop.py`` run as numba machine code.  Each timed run builds its
reference path afresh, so it pays for evaluating q_d, qd_d, qdd_d on the
half-step grid, as the other contenders do inside their loops; ctlib keeps
the last few reference tables, which a second row ("reference table reused")
shows -- that is what ``benchmarks/core.py`` and a repeated call with the same
path object measure.
"""
from __future__ import annotations

import math
import os

from .. import problem as P

NAME = "ctlib"
DISTRIBUTION = "ctlib"


def build(check_against=None):
    import ctlib
    from ctlib import controllers as C

    arm = ctlib.arms.two_link_planar(m1=P.M1, m2=P.M2, a1=P.A1, a2=P.A2, g=P.G)

    def reference():
        # theta_d = 0.1 (sin(pi t), cos(pi t)): period 2 s, phases 0 and pi/2
        return ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])

    kept = reference()

    def rk4(t_final=P.T_FINAL, kp=P.KP, kv=P.KV):
        return ctlib.simulate(arm, C.computed_torque(arm, kp, kv), reference(), t_final, dt=P.DT)

    def rk4_kept(t_final=P.T_FINAL, kp=P.KP, kv=P.KV):
        return ctlib.simulate(arm, C.computed_torque(arm, kp, kv), kept, t_final, dt=P.DT)

    def adaptive(t_final=P.T_FINAL, kp=P.KP, kv=P.KV):
        # scipy LSODA around the Python form of the law (rtol 1e-9, atol 1e-11 defaults)
        return ctlib.simulate(arm, C.computed_torque(arm, kp, kv), reference(), t_final,
                              dt=P.DT, method="adaptive")

    def digital(Ts, kp, kv, t_final=P.T_FINAL, bound=P.BOUND):
        return ctlib.simulate(arm, C.digital_computed_torque(arm, kp, kv), reference(), t_final,
                              dt=P.DT, Ts=Ts, bound=bound)

    def sweep(jobs, t_final=P.T_FINAL, workers=None):
        # simulate_many runs the compiled loop in threads (it releases the GIL):
        # both cores by default.  One reference object serves all 400 runs.
        ref = reference()
        return ctlib.simulate_many(
            [dict(arm=arm, controller=C.digital_computed_torque(arm, kp, kv), reference=ref,
                  t_final=t_final, dt=P.DT, Ts=Ts, bound=P.BOUND) for Ts, kp, kv in jobs],
            workers=workers)

    return {
        "continuous": [("ctlib.simulate, RK4 (compiled)", rk4),
                       ("ctlib.simulate, RK4, reference table reused", rk4_kept),
                       ("ctlib.simulate, adaptive (LSODA, rtol 1e-9)", adaptive)],
        "digital": [("ctlib.simulate, Ts given (compiled)", digital)],
        "sweep": [(f"ctlib.simulate_many ({os.cpu_count()} threads)",
                   lambda jobs, t_final=P.T_FINAL: sweep(jobs, t_final)),
                  ("ctlib.simulate_many, workers=1",
                   lambda jobs, t_final=P.T_FINAL: sweep(jobs, t_final, workers=1))],
    }
