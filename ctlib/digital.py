# digital.py - digital robot control: velocity estimates, digital PID, anti-windup (Section 4.5)
"""Digital robot control (Section 4.5 of Lewis, Dawson & Abdallah).

A robot controller runs on a computer: it reads the joint encoders every ``T``
seconds, computes a torque and holds it until the next sample.  This module
holds the pieces of such a controller, each small enough to read in one go.

Velocity estimation from sampled positions
    :func:`difference_velocity` (4.5.6), :func:`filtered_velocity` and
    :class:`FilteredVelocity` (4.5.7, with a unit-gain variant),
    :func:`quantise` (an optical encoder), :class:`AlphaBetaTracker` with
    :func:`alpha_beta_from_tracking_index` and
    :func:`alpha_beta_critically_damped`.

Digital PID by the bilinear transform (4.5.8)-(4.5.20)
    :func:`pid_continuous`, :func:`derive_blt_pid`,
    :func:`blt_pid_coefficients`, :func:`pid_discrete`, :class:`DigitalPID`.

Actuator limits and anti-windup (4.5.21)-(4.5.24), Example 4.5-2
    :func:`saturate`, :func:`pi_discrete_mpz`, :class:`DigitalPI`,
    :func:`dc_motor_zoh`, :func:`simulate_dc_motor_pi` returning a
    :class:`DCMotorPIResponse`.

The sampled error of digital PD computed torque, Example 4.5-1a
    :func:`sampled_pd_error_matrix` (derived in sympy in the notebook),
    :func:`sampled_pd_error_ss`, :func:`largest_stable_period`,
    :func:`sampled_pd_modes`.

Conventions: arrays of samples run along axis 0 (time), so a signal is shape
``(K,)`` for one joint or ``(K, n)`` for ``n`` joints.  The per-sample classes
accept a scalar or a length-``n`` array in ``update`` and have ``reset()``.
Only numpy and math are imported here; sympy and python-control are imported
inside the functions that use them.
"""
import math

import numpy as np

__all__ = [
    # velocity estimation (4.5.6)-(4.5.7)
    "difference_velocity",
    "filtered_velocity",
    "FilteredVelocity",
    "quantise",
    "AlphaBetaTracker",
    "alpha_beta_track",
    "alpha_beta_from_tracking_index",
    "alpha_beta_critically_damped",
    # digital PID (4.5.8)-(4.5.20)
    "pid_continuous",
    "derive_blt_pid",
    "blt_pid_coefficients",
    "pid_discrete",
    "DigitalPID",
    # anti-windup (4.5.21)-(4.5.24), Example 4.5-2
    "saturate",
    "pi_discrete_mpz",
    "DigitalPI",
    "dc_motor_zoh",
    "simulate_dc_motor_pi",
    "DCMotorPIResponse",
    # sampled PD computed torque, Example 4.5-1a
    "sampled_pd_error_matrix",
    "sampled_pd_error_ss",
    "largest_stable_period",
    "sampled_pd_modes",
    "SampledModes",
]


# ---------------------------------------------------------------------------
# Argument checks (shared, so every function words its errors the same way)
# ---------------------------------------------------------------------------
def _check_period(T, name="T"):
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"the sampling period {name} must be a finite number > 0, got {T!r}")
    return float(T)


def _check_unit_interval(value, name, closed_right=False):
    upper_ok = value <= 1 if closed_right else value < 1
    if not (np.isfinite(value) and value >= 0 and upper_ok):
        interval = "[0, 1]" if closed_right else "[0, 1)"
        raise ValueError(f"{name} must lie in {interval}, got {value!r}")
    return float(value)


def _check_limits(limits):
    """Return ``None`` or a pair ``(u_low, u_high)``; a scalar ``c`` means ``(-c, c)``."""
    if limits is None:
        return None
    if np.ndim(limits) == 0:
        limits = (-float(limits), float(limits))
    if len(limits) != 2:
        raise ValueError("limits must be None, a number c (meaning -c..c) or (u_low, u_high), "
                         f"got {limits!r}")
    u_low, u_high = float(limits[0]), float(limits[1])
    if not u_low < u_high:
        raise ValueError(f"the limits need u_low < u_high, got u_low={u_low}, u_high={u_high}")
    return u_low, u_high


def _check_pid(k, T_I, T_D, N):
    if not np.isfinite(k):
        raise ValueError(f"the gain k must be finite, got {k!r}")
    if not T_I > 0:
        raise ValueError("the reset time T_I must be > 0 (math.inf for no integral action), "
                         f"got {T_I!r}")
    if not (np.isfinite(T_D) and T_D >= 0):
        raise ValueError(f"the derivative time T_D must be finite and >= 0, got {T_D!r}")
    if not (np.isfinite(N) and N > 0):
        raise ValueError(f"the derivative filter factor N must be finite and > 0, got {N!r}")


# ---------------------------------------------------------------------------
# Velocity estimation from sampled positions (4.5.6)-(4.5.7)
# ---------------------------------------------------------------------------
class FilteredVelocity:
    """Per-sample filtered-derivative velocity estimate (4.5.7).

    The printed filter is ``v_k = nu v_{k-1} + (q_k - q_{k-1}) / T``.  It is a
    backward difference followed by a first-order low-pass with its pole at
    ``z = nu``; a larger ``nu`` smooths more and lags more.  Its transfer
    function is ``V/Q = (1 - z^-1) / (T (1 - nu z^-1))``, so on a ramp of slope
    ``c`` it settles at ``c / (1 - nu)``: the printed form over-estimates speed
    by the DC gain ``1 / (1 - nu)`` (11 % for the book's ``nu = 0.1``).  With
    ``unit_gain=True`` the difference is scaled by ``(1 - nu)``, which gives
    the same pole with DC gain 1.  ``nu = 0`` is the plain difference (4.5.6).
    (The book calls the effect of a small ``nu`` "high-pass filtering"; the
    pole is in fact a low-pass on the noisy difference, and that is what
    rejects encoder noise.)

    Parameters
    ----------
    T : float
        Sampling period in seconds, > 0.
    nu : float
        Filter pole, in [0, 1).
    unit_gain : bool, optional
        Use ``v_k = nu v_{k-1} + (1 - nu)(q_k - q_{k-1}) / T`` (default False,
        the printed form).
    initialise : bool, optional
        If True (default, as in the book's code of Example 4.5-1b) the first
        call returns ``v_0 = 0``.  If False the recursion is also run at
        ``k = 0``; it then needs ``q_{-1}`` and ``v_{-1}``, which do not exist,
        and a controller's memory starts at zero, so ``q_{-1} = 0`` and
        ``v_{-1} = 0`` are used.  The first estimate is then the "kick"
        ``v_0 = q_0 / T`` (times ``1 - nu`` for unit gain), huge for a joint
        that does not start at zero: 100 rad/s for ``q_0 = 0.5`` rad,
        ``T = 5`` ms.  Problem 4.5-1(b) asks what this does to the arm.

    Examples
    --------
    >>> f = FilteredVelocity(T=0.1, nu=0.5)
    >>> [round(float(f.update(0.1 * k)), 3) for k in range(4)]
    [0.0, 1.0, 1.5, 1.75]
    """

    def __init__(self, T, nu, unit_gain=False, initialise=True):
        self.T = _check_period(T)
        self.nu = _check_unit_interval(nu, "the filter pole nu")
        self.unit_gain = bool(unit_gain)
        self.initialise = bool(initialise)
        self.reset()

    @property
    def dc_gain(self):
        """Gain from true speed to the estimate on a ramp: ``1/(1 - nu)`` or 1."""
        return 1.0 if self.unit_gain else 1.0 / (1.0 - self.nu)

    def reset(self):
        """Forget all past samples (the next call is sample ``k = 0``)."""
        self._q_prev = None
        self.velocity = None

    def update(self, q_k):
        """Take the position sample ``q_k`` and return the velocity estimate ``v_k``."""
        q_k = np.array(q_k, dtype=float)
        if self._q_prev is None:                        # sample k = 0
            if self.initialise:
                self._q_prev, self.velocity = q_k, np.zeros_like(q_k)
                return self.velocity.copy()
            self._q_prev, self.velocity = np.zeros_like(q_k), np.zeros_like(q_k)
        scale = (1.0 - self.nu) if self.unit_gain else 1.0
        self.velocity = self.nu * self.velocity + scale * (q_k - self._q_prev) / self.T
        self._q_prev = q_k
        return self.velocity.copy()


def _run_along_time(estimator, q):
    """Feed the rows of ``q`` (axis 0 = time) to ``estimator.update``; stack the outputs."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 0:
        raise ValueError("q must be an array of samples along axis 0, got a scalar")
    return np.array([estimator.update(q_k) for q_k in q]).reshape(q.shape)


def difference_velocity(q, T):
    """Backward-difference velocity ``(q_k - q_{k-1}) / T`` (4.5.6).

    Parameters
    ----------
    q : array_like, shape (K,) or (K, n)
        Position samples, time along axis 0.
    T : float
        Sampling period, > 0.

    Returns
    -------
    ndarray, same shape as ``q``
        Velocity estimates; the first one is 0 because ``q_{-1}`` is unknown.

    Notes
    -----
    The difference is a high-pass filter: an encoder step of one count
    ``dq`` becomes a velocity spike ``dq / T`` (see :func:`quantise`).
    """
    return _run_along_time(FilteredVelocity(T, 0.0), q)


def filtered_velocity(q, T, nu, unit_gain=False, initialise=True):
    """Filtered-derivative velocity estimates (4.5.7) for a whole record.

    Runs :class:`FilteredVelocity` over the samples; see that class for the
    DC gain ``1/(1 - nu)`` of the printed filter, the unit-gain variant and
    what ``initialise`` does.

    Parameters
    ----------
    q : array_like, shape (K,) or (K, n)
        Position samples, time along axis 0.
    T : float
        Sampling period, > 0.
    nu : float
        Filter pole in [0, 1) (the book's Example 4.5-1b uses 0.1).
    unit_gain : bool, optional
        Scale the difference by ``1 - nu`` so that a ramp is estimated with
        gain 1.
    initialise : bool, optional
        Set ``v_0 = 0`` (default).  If False, ``q_{-1} = v_{-1} = 0`` are used
        and ``v_0 = q_0 / T`` is a kick.

    Returns
    -------
    ndarray, same shape as ``q``
    """
    return _run_along_time(FilteredVelocity(T, nu, unit_gain, initialise), q)


def quantise(q, counts_per_rev, mode="floor"):
    """Quantise joint angles as an optical encoder does.

    An encoder with ``counts_per_rev`` counts per revolution reports an
    integer count; the angle it stands for is a multiple of the step
    ``dq = 2 pi / counts_per_rev``.

    Parameters
    ----------
    q : array_like
        True angles in radians.
    counts_per_rev : int
        Counts per revolution, >= 1.
    mode : {"floor", "round"}, optional
        ``"floor"`` (default) is a counter: the count of lines passed, error
        in ``(-dq, 0]``, mean ``-dq/2``.  ``"round"`` is the nearest level,
        error in ``[-dq/2, dq/2]`` and zero mean.  Either way the error has
        standard deviation about ``dq / sqrt(12)``.

    Returns
    -------
    ndarray
        Quantised angles, same shape as ``q``.
    """
    whole = np.isfinite(counts_per_rev) and float(counts_per_rev).is_integer()
    if not (whole and counts_per_rev >= 1):
        raise ValueError(f"counts_per_rev must be an integer >= 1, got {counts_per_rev!r}")
    to_level = {"floor": np.floor, "round": np.round}
    if mode not in to_level:
        raise ValueError(f"mode must be 'floor' or 'round', got {mode!r}")
    step = 2.0 * math.pi / counts_per_rev
    return to_level[mode](np.asarray(q, dtype=float) / step) * step


class AlphaBetaTracker:
    """Alpha-beta tracker: a steady-state Kalman filter for position and velocity.

    The model is a constant velocity between samples.  Each sample the tracker
    predicts, compares with the measurement and corrects::

        predict:   x_pred = x_{k-1} + T v_{k-1}
        residual:  r_k = q_k - x_pred
        correct:   x_k = x_pred + alpha r_k,   v_k = v_{k-1} + (beta / T) r_k

    The estimation error obeys ``z^2 - (2 - alpha - beta) z + (1 - alpha) = 0``
    (the matrix ``(I - K H) A``), which is stable exactly when ``0 < alpha < 2``
    and ``0 < beta < 4 - 2 alpha``.  A ramp is tracked with no steady error.
    Choose the gains with :func:`alpha_beta_from_tracking_index` (optimal for
    a noise ratio) or :func:`alpha_beta_critically_damped` (fastest response
    with no overshoot of the estimate).

    Parameters
    ----------
    T : float
        Sampling period, > 0.
    alpha, beta : float
        Position and velocity gains, inside the stability region above.
    v0 : float or array_like, optional
        Velocity assumed at the first sample (default 0).  The first sample
        sets the position estimate to the measurement.

    Examples
    --------
    >>> a, b = alpha_beta_critically_damped(0.5)
    >>> tracker = AlphaBetaTracker(0.01, a, b)
    >>> v = [tracker.update(2.0 * 0.01 * k) for k in range(200)]
    >>> round(float(v[-1]), 6)
    2.0
    """

    def __init__(self, T, alpha, beta, v0=0.0):
        self.T = _check_period(T)
        if not (0 < alpha < 2 and 0 < beta < 4 - 2 * alpha):
            raise ValueError(
                "the tracker is stable only for 0 < alpha < 2 and 0 < beta < 4 - 2 alpha, "
                f"got alpha={alpha!r}, beta={beta!r}")
        self.alpha, self.beta = float(alpha), float(beta)
        self.v0 = v0
        self.reset()

    def reset(self):
        """Forget all past samples (the next call is sample ``k = 0``)."""
        self.position = None
        self.velocity = None

    def update(self, q_k):
        """Take the position sample ``q_k`` and return the velocity estimate ``v_k``.

        The position estimate is kept in ``self.position``.
        """
        q_k = np.array(q_k, dtype=float)
        if self.position is None:                       # sample k = 0
            self.position = q_k
            self.velocity = np.zeros_like(q_k) + self.v0
            return self.velocity.copy()
        x_pred = self.position + self.T * self.velocity
        residual = q_k - x_pred
        self.position = x_pred + self.alpha * residual
        self.velocity = self.velocity + (self.beta / self.T) * residual
        return self.velocity.copy()


def alpha_beta_track(q, T, alpha, beta, v0=0.0):
    """Run an :class:`AlphaBetaTracker` over a record of position samples.

    Parameters
    ----------
    q : array_like, shape (K,) or (K, n)
        Position samples, time along axis 0.
    T, alpha, beta, v0
        As for :class:`AlphaBetaTracker`.

    Returns
    -------
    position, velocity : ndarray, same shape as ``q``
        The filtered position and velocity estimates.
    """
    tracker = AlphaBetaTracker(T, alpha, beta, v0)
    q = np.asarray(q, dtype=float)
    if q.ndim == 0:
        raise ValueError("q must be an array of samples along axis 0, got a scalar")
    position, velocity = np.empty_like(q), np.empty_like(q)
    for k, q_k in enumerate(q):
        velocity[k] = tracker.update(q_k)
        position[k] = tracker.position
    return position, velocity


def alpha_beta_from_tracking_index(tracking_index):
    """Optimal alpha-beta gains for a noise ratio (Kalata's tracking index).

    For the model "constant velocity plus a random acceleration held over
    each sample" (standard deviation ``sigma_a``) and position noise of
    standard deviation ``sigma_q``, the steady-state Kalman filter is an
    alpha-beta tracker whose gains depend only on the tracking index
    ``Lambda = sigma_a T^2 / sigma_q``.  With ``r = sqrt(1 - alpha)`` the
    Riccati equation reduces to ``beta = 2 (1 - r)^2`` and
    ``beta^2 / (1 - alpha) = Lambda^2``, whose root in (0, 1) is
    ``r = (4 + Lambda - sqrt(Lambda^2 + 8 Lambda)) / 4``.

    Choose ``Lambda`` small when the encoder is noisy compared with how much
    the speed can change in one sample (more smoothing), large when it is
    precise (faster tracking).  For an encoder, ``sigma_q = dq / sqrt(12)``.

    Parameters
    ----------
    tracking_index : float
        ``Lambda > 0``.

    Returns
    -------
    alpha, beta : float
    """
    lam = float(tracking_index)
    if not (np.isfinite(lam) and lam > 0):
        raise ValueError(f"the tracking index must be finite and > 0, got {tracking_index!r}")
    r = (4.0 + lam - math.sqrt(lam * lam + 8.0 * lam)) / 4.0
    return 1.0 - r * r, 2.0 * (1.0 - r) ** 2


def alpha_beta_critically_damped(pole):
    """Alpha-beta gains putting both error poles at ``z = pole`` (critical damping).

    Matching ``z^2 - (2 - alpha - beta) z + (1 - alpha)`` with
    ``(z - pole)^2`` gives ``alpha = 1 - pole^2`` and ``beta = (1 - pole)^2``.
    The estimate then follows a speed change without overshoot, settling like
    ``pole^k``; a pole near 1 smooths noise more and responds more slowly.
    (The Kalman gains of :func:`alpha_beta_from_tracking_index` have twice
    this ``beta`` for the same ``alpha``: they are underdamped.)

    Parameters
    ----------
    pole : float
        Double pole, in [0, 1); 0 is deadbeat (``alpha = beta = 1``).

    Returns
    -------
    alpha, beta : float
    """
    pole = _check_unit_interval(pole, "the double pole")
    return 1.0 - pole ** 2, (1.0 - pole) ** 2


# ---------------------------------------------------------------------------
# Digital PID by the bilinear transform (4.5.8)-(4.5.20)
# ---------------------------------------------------------------------------
def pid_continuous(k, T_I, T_D, N):
    """Continuous PID with filtered derivative ``K^c(s)`` (4.5.8).

    ``K^c(s) = k [1 + 1/(T_I s) + T_D s / (1 + T_D s / N)]``; the control is
    ``u = -K^c(s) e`` in the book's sign convention.

    Parameters
    ----------
    k : float
        Proportional gain.
    T_I : float
        Reset (integral) time > 0; ``math.inf`` drops the integral term.
    T_D : float
        Derivative time >= 0; 0 drops the derivative term.
    N : float
        Derivative filter factor > 0: the filter pole is at ``s = -N/T_D``.

    Returns
    -------
    control.TransferFunction
    """
    import control

    _check_pid(k, T_I, T_D, N)
    s = control.tf("s")
    K = control.tf(1.0, 1.0)
    if np.isfinite(T_I):
        K = K + 1 / (T_I * s)
    if T_D > 0:
        K = K + T_D * s / (1 + T_D * s / N)
    return k * K


def derive_blt_pid():
    """Derive the bilinear-transform PID (4.5.12)-(4.5.15) with sympy.

    Substitutes ``s' = (2/T)(z - 1)/(z + 1)`` (4.5.10) into each term of
    (4.5.8), reads ``T_Id``, ``T_Dd`` and ``nu`` off the form (4.5.12), and
    compares them with the printed (4.5.13)-(4.5.15).

    Returns
    -------
    dict
        ``symbols``: the sympy symbols ``(k, T_I, T_D, N, T, s, z)``;
        ``K_c``: (4.5.8); ``K_z``: (4.5.12) with the derived coefficients;
        ``T_Id``, ``T_Dd``, ``nu``: the derived coefficients;
        ``printed``: the printed (4.5.13)-(4.5.15);
        ``matches_print``: whether each printed formula equals the derived one;
        ``K_z_equals_blt``: whether (4.5.12) equals ``K_c(s')`` identically;
        ``pole_maps_by_4_5_11``: whether ``nu`` is the image of the filter pole
        ``s = -N/T_D`` under (4.5.11).

    Notes
    -----
    All three printed formulas are correct: ``T_Id = 2 T_I``,
    ``T_Dd = N T / (1 + N T / (2 T_D)) = 2 N T T_D / (N T + 2 T_D)`` and
    ``nu = (1 - N T/(2 T_D)) / (1 + N T/(2 T_D))``.  Two cautions:
    ``nu`` is negative when ``T > 2 T_D / N`` (the derivative then rings
    at the Nyquist frequency), and this ``nu`` is not the velocity filter
    pole of (4.5.7), which the book writes with the same letter.
    """
    import sympy as sp

    k, T_I, T_D, N, T = sp.symbols("k T_I T_D N T", positive=True)
    s, z = sp.symbols("s z")
    s_blt = 2 / T * (z - 1) / (z + 1)                                   # (4.5.10)
    integral = 1 / (T_I * s)
    derivative = T_D * s / (1 + T_D * s / N)
    K_c = k * (1 + integral + derivative)                               # (4.5.8)

    # Integral term: (T / T_Id)(z + 1)/(z - 1)  =>  T_Id = T (z+1)/(z-1) / term.
    T_Id = sp.simplify(T * (z + 1) / (z - 1) / integral.subs(s, s_blt))
    # Derivative term: a rational function c (z - 1) / (a1 z + a0).
    num, den = sp.fraction(sp.cancel(derivative.subs(s, s_blt)))
    a1, a0 = sp.Poly(den, z).all_coeffs()
    nu = sp.simplify(-a0 / a1)
    T_Dd = sp.simplify(T * sp.cancel(num / (z - 1)) / a1)

    K_z = k * (1 + T / T_Id * (z + 1) / (z - 1) + T_Dd / T * (z - 1) / (z - nu))   # (4.5.12)
    printed = {
        "T_Id": 2 * T_I,                                                # (4.5.13)
        "T_Dd": N * T / (1 + N * T / (2 * T_D)),                        # (4.5.14)
        "nu": (1 - N * T / (2 * T_D)) / (1 + N * T / (2 * T_D)),        # (4.5.15)
    }
    derived = {"T_Id": T_Id, "T_Dd": T_Dd, "nu": nu}
    pole_image = ((1 + s * T / 2) / (1 - s * T / 2)).subs(s, -N / T_D)  # (4.5.11)
    return {
        "symbols": (k, T_I, T_D, N, T, s, z),
        "K_c": K_c,
        "K_z": K_z,
        **derived,
        "printed": printed,
        "matches_print": {key: sp.simplify(derived[key] - printed[key]) == 0 for key in printed},
        "K_z_equals_blt": sp.simplify(K_z - K_c.subs(s, s_blt)) == 0,
        "pole_maps_by_4_5_11": sp.simplify(nu - pole_image) == 0,
    }


def blt_pid_coefficients(k, T_I, T_D, N, T):
    """Discrete PID coefficients from the bilinear transform (4.5.13)-(4.5.15).

    Parameters
    ----------
    k, T_I, T_D, N
        As for :func:`pid_continuous`.  The BLT leaves ``k`` unchanged; it is
        taken (and checked) so that the three PID functions share a signature.
    T : float
        Sampling period, > 0.

    Returns
    -------
    T_Id, T_Dd, nu : float
        ``T_Id = 2 T_I`` (4.5.13), ``T_Dd = N T / (1 + N T/(2 T_D))`` (4.5.14)
        and the derivative filter pole ``nu = (1 - N T/(2 T_D)) /
        (1 + N T/(2 T_D))`` (4.5.15), which is the image of ``s = -N/T_D``
        under (4.5.11).  With no integral (``T_I = inf``) ``T_Id = inf``; with
        no derivative (``T_D = 0``) the limits ``T_Dd = 0``, ``nu = -1`` are
        returned.

    Notes
    -----
    The printed (4.5.13)-(4.5.15) agree with the sympy derivation in
    :func:`derive_blt_pid`.  ``nu < 0`` when ``T > 2 T_D / N``.
    """
    _check_pid(k, T_I, T_D, N)
    T = _check_period(T)
    T_Id = 2.0 * T_I
    if T_D == 0:
        return T_Id, 0.0, -1.0
    c = N * T / (2.0 * T_D)
    return T_Id, N * T / (1.0 + c), (1.0 - c) / (1.0 + c)


def pid_discrete(k, T_I, T_D, N, T):
    """Digital PID ``K(z)`` obtained by the bilinear transform (4.5.12).

    ``K(z) = k [1 + (T/T_Id)(z + 1)/(z - 1) + (T_Dd/T)(z - 1)/(z - nu)]``
    with the coefficients of :func:`blt_pid_coefficients`.

    Parameters
    ----------
    k, T_I, T_D, N, T
        As for :func:`blt_pid_coefficients`.

    Returns
    -------
    control.TransferFunction
        Discrete time, ``dt = T``.
    """
    import control

    T_Id, T_Dd, nu = blt_pid_coefficients(k, T_I, T_D, N, T)
    z = control.tf([1.0, 0.0], [1.0], T)
    K = control.tf([1.0], [1.0], T)
    if np.isfinite(T_Id):
        K = K + (T / T_Id) * (z + 1) / (z - 1)
    if T_Dd > 0:
        K = K + (T_Dd / T) * (z - 1) / (z - nu)
    return k * K


class DigitalPID:
    """Digital PID by difference equations (4.5.18)-(4.5.20).

    Each call of :meth:`update` with the error ``e_k`` computes::

        vI_k = vI_{k-1} + (T / T_Id)(e_k + e_{k-1})        (4.5.18)
        vD_k = nu vD_{k-1} + (T_Dd / T)(e_k - e_{k-1})     (4.5.19)
        y_k  = k (e_k + vI_k + vD_k)                       (4.5.20)

    Sign: the return value is ``y_k = K(z) e_k``.  The book writes
    ``-u_k = k(e_k + vI_k + vD_k)``, so ``y_k`` is the book's ``-u_k``; in
    computed torque it enters as ``tau_k = M(q_k)(qdd_d + y_k) + N``.

    All memories start at zero (``e_{-1} = 0``), matching the transfer
    function :func:`pid_discrete` with zero initial conditions; a nonzero
    ``e_0`` therefore gives the usual derivative kick at the first sample.

    Parameters
    ----------
    k, T_I, T_D, N, T
        As for :func:`pid_discrete`.
    """

    def __init__(self, k, T_I, T_D, N, T):
        self.k = float(k)
        self.T = _check_period(T)
        self.T_Id, self.T_Dd, self.nu = blt_pid_coefficients(k, T_I, T_D, N, T)
        self.reset()

    def reset(self):
        """Set the integral, derivative and past-error memories to zero."""
        self.v_I = 0.0
        self.v_D = 0.0
        self._e_prev = 0.0

    def update(self, e_k):
        """Take the error sample ``e_k`` and return ``y_k = K(z) e_k`` (the book's ``-u_k``)."""
        e_k = np.array(e_k, dtype=float)
        self.v_I = self.v_I + (self.T / self.T_Id) * (e_k + self._e_prev)
        self.v_D = self.nu * self.v_D + (self.T_Dd / self.T) * (e_k - self._e_prev)
        self._e_prev = e_k
        return self.k * (e_k + self.v_I + self.v_D)


# ---------------------------------------------------------------------------
# Actuator saturation and anti-windup (4.5.21)-(4.5.24), Example 4.5-2
# ---------------------------------------------------------------------------
def saturate(v, limits):
    """Actuator saturation ``u = sat(v)`` (Figure 4.5.2, (4.5.24)).

    Parameters
    ----------
    v : float or array_like
        Desired plant input.
    limits : None, float or (u_low, u_high)
        ``None`` means no limit; a number ``c`` means ``(-c, c)``.

    Returns
    -------
    float or ndarray
    """
    limits = _check_limits(limits)
    if limits is None:
        return v
    return np.clip(v, *limits)


def pi_discrete_mpz(k, T_I, T):
    """The MPZ digital PI of Example 4.5-2, eq. (1), as a transfer function.

    ``K(z) = k [1 + (T/T_I) / (z - 1)]``: the integrator has one sample of
    delay (time for the computation).  With no active limit,
    :class:`DigitalPI` realises exactly this, whatever ``alpha``.

    Returns
    -------
    control.TransferFunction
        Discrete time, ``dt = T``.
    """
    import control

    T = _check_period(T)
    if not T_I > 0:
        raise ValueError(f"the reset time T_I must be > 0, got {T_I!r}")
    z = control.tf([1.0, 0.0], [1.0], T)
    return k * (1 + (T / T_I) / (z - 1))


class DigitalPI:
    """Digital PI with actuator limits and anti-windup (Example 4.5-2, (4.5.23)-(4.5.24)).

    The PI of eq. (1), written as ``R u = S e`` with ``R = 1 - z^-1`` and
    ``S = k[1 + (-1 + T/T_I) z^-1]`` (eq. (2)), gets the observer polynomial
    ``A_0 = 1 - alpha z^-1`` (eq. (4)), and (4.5.23) becomes::

        v_k = alpha v_{k-1} + k e_k + k(-1 + T/T_I) e_{k-1} + (1 - alpha) u_{k-1}
        u_k = sat(v_k)

    This is eq. (7) with ``e_{k-1}`` and ``u_{k-1}``: our copy of (7) reads
    ``e_{k+1}`` and ``u_{k+1}``, which a causal controller cannot use, while
    eq. (5) and the FORTRAN of Figure 4.5.9 both have ``e_{k-1}`` and ``u_{k-1}``.

    ``alpha = 1`` is the position form (3): no protection, the integrator
    winds up while the input is saturated.  ``alpha = 0`` is the velocity
    form (10), deadbeat: ``v_k = u_{k-1} + (increment)``, so the controller
    state can never run away from the applied input.  In between, the
    controller state is pulled towards the applied input with pole
    ``alpha``.  While no limit is active, ``u = v`` and the equations reduce to
    ``(1 - z^-1) u_k = S e_k`` for every ``alpha`` (see :func:`pi_discrete_mpz`).

    Parameters
    ----------
    k : float
        Proportional gain.
    T_I : float
        Reset time, > 0.
    T : float
        Sampling period, > 0.
    limits : None, float or (u_low, u_high), optional
        Actuator limits (``c`` means ``(-c, c)``); None (default) is no limit.
    alpha : float, optional
        Observer pole in [0, 1] (default 1, the position form).

    Attributes
    ----------
    v, u : float or ndarray
        The latest controller output before and after saturation.
    """

    def __init__(self, k, T_I, T, limits=None, alpha=1.0):
        self.k = float(k)
        self.T = _check_period(T)
        if not T_I > 0:
            raise ValueError(f"the reset time T_I must be > 0, got {T_I!r}")
        self.T_I = float(T_I)
        self.limits = _check_limits(limits)
        self.alpha = _check_unit_interval(alpha, "the observer pole alpha", closed_right=True)
        self.reset()

    def reset(self):
        """Zero the controller memories ``v_{k-1}``, ``u_{k-1}``, ``e_{k-1}``."""
        self.v = 0.0
        self.u = 0.0
        self._e_prev = 0.0

    def update(self, e_k):
        """Take the error sample ``e_k`` and return the plant input ``u_k = sat(v_k)``."""
        e_k = np.array(e_k, dtype=float)
        k, a = self.k, self.alpha
        self.v = (a * self.v + k * e_k + k * (-1.0 + self.T / self.T_I) * self._e_prev
                  + (1.0 - a) * self.u)
        self.u = saturate(self.v, self.limits)
        self._e_prev = e_k
        return self.u


def dc_motor_zoh(a, b, tau):
    """Exact response of ``w' = -a w + b u`` to an input held over ``tau`` seconds.

    ``w(t + tau) = phi w(t) + gamma u`` with ``phi = exp(-a tau)`` and
    ``gamma = (b/a)(1 - exp(-a tau))`` (``gamma = b tau`` when ``a = 0``).
    This is the zero-order-hold discretisation of the motor of
    Example 4.5-2, eq. (11).

    Parameters
    ----------
    a, b : float
        Motor pole and input gain.
    tau : float or ndarray
        Hold time(s) >= 0.

    Returns
    -------
    phi, gamma : float or ndarray
    """
    tau = np.asarray(tau, dtype=float)
    if np.any(tau < 0):
        raise ValueError("the hold time tau must be >= 0")
    phi = np.exp(-a * tau)
    gamma = b * tau if a == 0 else b * (-np.expm1(-a * tau)) / a
    return phi, gamma


class DCMotorPIResponse:
    """Result of :func:`simulate_dc_motor_pi`.

    Attributes
    ----------
    t, omega : ndarray
        Fine time grid (``substeps`` points per sample period, plus the final
        time) and the exact motor speed on it.
    t_samples, omega_samples : ndarray
        Sample instants ``kT`` and the speed the controller measured there.
    u, v : ndarray
        Plant input held from each sample to the next, and the controller
        output before saturation.
    r : float
        Speed command (step).
    """

    def __init__(self, t, omega, t_samples, omega_samples, u, v, r):
        self.t, self.omega = t, omega
        self.t_samples, self.omega_samples = t_samples, omega_samples
        self.u, self.v, self.r = u, v, r

    def overshoot(self):
        """Percent overshoot ``100 max(omega - r, 0) / |r|`` over the fine grid.

        The final value is taken as the command ``r``, which the integral
        action reaches with no steady error.
        """
        if self.r == 0:
            raise ValueError("overshoot is undefined for a zero command r")
        excess = float(np.max((self.omega - self.r) * np.sign(self.r)))
        return 100.0 * max(excess, 0.0) / abs(self.r)

    def settling_time(self, band=0.02):
        """Time after which ``|omega - r| <= band |r|`` for the rest of the run.

        Default band 2 %.  Measured on the fine grid, so it is accurate to one
        grid step ``T / substeps``.  Returns ``inf`` if the speed is still
        outside the band at the end of the run (make ``t_final`` longer).
        """
        if self.r == 0:
            raise ValueError("settling time relative to r is undefined for a zero command r")
        outside = np.abs(self.omega - self.r) > band * abs(self.r)
        if not outside.any():
            return 0.0
        last = int(np.nonzero(outside)[0][-1])
        return math.inf if last == len(self.t) - 1 else float(self.t[last + 1])


def simulate_dc_motor_pi(k=3.318, T_I=1.0, T=0.05, u_limit=None, alpha=1.0, r=1.0,
                         t_final=6.0, a=1.0, b=1.0, substeps=20, omega0=0.0):
    """Step response of the DC motor under the digital PI of Example 4.5-2.

    The motor ``w' = -a w + b u`` (eq. (11)) is sampled every ``T``; the
    :class:`DigitalPI` computes ``u_k`` from ``e_k = r - w_k`` and a zero-order
    hold keeps it until the next sample.  Between samples the motor is
    integrated exactly (:func:`dc_motor_zoh`)::

        w(kT + tau) = exp(-a tau) w_k + (b/a)(1 - exp(-a tau)) u_k,  0 <= tau <= T

    The defaults are the book's: ``k = 3.318``, ``T_I = 1`` s (the PI zero
    cancels the motor pole, leaving a closed loop like ``exp(-3.318 t)``)
    and ``T = 0.05`` s.

    Parameters
    ----------
    k, T_I, T : float
        PI gain, reset time and sampling period.
    u_limit : None, float or (u_low, u_high), optional
        Actuator limits; the book's Figure 4.5.10(b, c) uses 1.5.
    alpha : float, optional
        Anti-windup observer pole in [0, 1]; 1 = no protection.
    r : float, optional
        Speed command (a step at t = 0).
    t_final : float, optional
        Length of the run; rounded to a whole number of samples.
    a, b : float, optional
        Motor parameters (book: 1 and 1).
    substeps : int, optional
        Points per sample period on the fine output grid.
    omega0 : float, optional
        Initial speed.

    Returns
    -------
    DCMotorPIResponse

    Notes
    -----
    With the defaults (``t_final = 8``, ``substeps = 50``), ``r = 1``:

    ==============  =========  ===================
    case            overshoot  2 % settling time
    ==============  =========  ===================
    no limit        0.12 %     1.06 s
    +-1.5, alpha=1  10.8 %     3.57 s  (windup)
    alpha = 0.95    0.11 %     1.37 s
    alpha = 0.9     0          2.41 s  (book's choice)
    alpha = 0.5     0          3.36 s
    alpha = 0       0          3.55 s  (deadbeat)
    ==============  =========  ===================

    The small overshoot with no limit is real: the PI zero at
    ``1 - T/T_I = 0.95`` does not quite cancel the sampled motor pole
    ``exp(-aT) = 0.951``.  With the limit and ``alpha = 1`` the input is still
    at 1.5 when the speed first reaches the command.
    """
    T = _check_period(T)
    _check_period(t_final, "t_final")
    if not (float(substeps).is_integer() and substeps >= 1):
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    substeps = int(substeps)
    controller = DigitalPI(k, T_I, T, u_limit, alpha)
    n_samples = max(int(round(t_final / T)), 1)
    tau = np.arange(substeps) * (T / substeps)        # fine grid inside one period
    phi_fine, gamma_fine = dc_motor_zoh(a, b, tau)
    phi, gamma = dc_motor_zoh(a, b, T)

    omega_k = float(omega0)
    omega_samples, u, v, omega_fine = [], [], [], []
    for _ in range(n_samples):
        u_k = float(controller.update(r - omega_k))
        omega_samples.append(omega_k)
        u.append(u_k)
        v.append(float(controller.v))
        omega_fine.append(phi_fine * omega_k + gamma_fine * u_k)
        omega_k = phi * omega_k + gamma * u_k          # exact ZOH step to the next sample
    t_samples = np.arange(n_samples) * T
    t = np.concatenate([(t_samples[:, None] + tau[None, :]).ravel(), [n_samples * T]])
    omega = np.concatenate(omega_fine + [[omega_k]])
    return DCMotorPIResponse(t, omega, t_samples, np.array(omega_samples),
                             np.array(u), np.array(v), float(r))


# ---------------------------------------------------------------------------
# Sampled error of digital PD computed torque (Example 4.5-1a)
# ---------------------------------------------------------------------------
def _check_pd_gains(kp, kv):
    if not (np.isfinite(kp) and kp > 0 and np.isfinite(kv) and kv > 0):
        raise ValueError(f"the PD gains must be finite and > 0, got kp={kp!r}, kv={kv!r}")


def sampled_pd_error_matrix(kp, kv, T):
    """Sampled error transition matrix of digital PD computed torque (Example 4.5-1a).

    ``[e, e']_{k+1} = Phi_cl [e, e']_k`` with::

        Phi_cl = [[1 - kp T^2/2,  T - kv T^2/2],
                  [-kp T,         1 - kv T    ]]

    the exact ZOH discretisation of ``e'' = -kp e_k - kv e'_k`` (see
    the notebook derives it in sympy).  It applies to each joint separately.

    Parameters
    ----------
    kp, kv : float
        Outer-loop PD gains, > 0.
    T : float
        Sampling period, > 0.

    Returns
    -------
    ndarray, shape (2, 2)
    """
    _check_pd_gains(kp, kv)
    T = _check_period(T)
    return np.array([[1.0 - kp * T**2 / 2, T - kv * T**2 / 2],
                     [-kp * T, 1.0 - kv * T]])


def sampled_pd_error_ss(kp, kv, T):
    """The sampled PD error map as a discrete ``control.StateSpace`` (``dt = T``).

    State ``[e, e']``, A = :func:`sampled_pd_error_matrix`; the input is an
    extra acceleration held over each sample (``B = [T^2/2, T]^T``, e.g. a
    feedforward error or disturbance); the output is the sampled position
    error (``C = [1, 0]``).
    """
    import control

    Phi_cl = sampled_pd_error_matrix(kp, kv, T)
    return control.ss(Phi_cl, [[T**2 / 2], [T]], [[1.0, 0.0]], [[0.0]], T)


def largest_stable_period(kp, kv):
    """Largest sampling period for which the sampled PD error map is stable.

    The characteristic polynomial of :func:`sampled_pd_error_matrix` is
    ``z^2 + (kp T^2/2 + kv T - 2) z + (1 - kv T + kp T^2/2)``.  The Jury
    conditions give ``P(1) = kp T^2 > 0`` (always), ``P(-1) = 4 - 2 kv T > 0``
    and ``det < 1``, i.e. ``T < 2 kv / kp`` (``det > -1`` cannot fail first:
    a real pair with product -1 would already violate ``P(1) > 0`` or
    ``P(-1) > 0``).  So the map is stable exactly for
    ``0 < T < min(2/kv, 2 kv/kp)``.  If ``2/kv`` is the smaller
    (``kv^2 > kp``, e.g. the book's kp = 100, kv = 20: T = 0.1 s) a real
    eigenvalue leaves through ``z = -1``: the period-2 oscillation (limit
    cycle) of Figure 4.5.6(c).  Otherwise a complex pair crosses the unit
    circle.

    Returns
    -------
    float
    """
    _check_pd_gains(kp, kv)
    return min(2.0 / kv, 2.0 * kv / kp)


class SampledModes:
    """Eigen-structure of the sampled PD error map, from :func:`sampled_pd_modes`.

    Attributes
    ----------
    eigenvalues : ndarray, shape (2,)
    eigenvectors : ndarray, shape (2, 2)
        Unit columns, ``eigenvectors[:, i]`` for ``eigenvalues[i]``.
    output_gains : ndarray, shape (2,)
        ``|C v_i|`` for each unit eigenvector: how much the measured
        position error sees mode ``i`` (PBH test).
    observable : ndarray of bool, shape (2,)
        ``output_gains > tol``.
    observability_rank : int
        Rank of ``[C; C Phi_cl]``.
    """

    def __init__(self, eigenvalues, eigenvectors, output_gains, observable, observability_rank):
        self.eigenvalues = eigenvalues
        self.eigenvectors = eigenvectors
        self.output_gains = output_gains
        self.observable = observable
        self.observability_rank = observability_rank


def sampled_pd_modes(kp, kv, T, C=(1.0, 0.0), tol=1e-9):
    """Modes of the sampled PD error map and whether ``C`` observes each one.

    At ``T = 2/kv`` the map has the eigenvalue ``z = -1`` with eigenvector
    ``[0, 1]``: a pure velocity error.  Over one period the held acceleration
    ``-kv e'_k`` reverses the velocity exactly, and the position gained on
    the way out (``e'_k T``) is lost on the way back (``kv e'_k T^2/2``), so
    the position error is the same at every sample.  The sampled position
    error (``C = [1, 0]``) cannot see this oscillation: ``C v = 0`` (PBH
    test) and ``[C; C Phi_cl]`` loses rank, since its determinant is
    ``T (1 - kv T / 2)``.  This is the "loss of observability" behind the
    limit cycle of Example 4.5-1a.

    Parameters
    ----------
    kp, kv, T : float
        As for :func:`sampled_pd_error_matrix`.
    C : array_like, shape (2,), optional
        Measurement row; default the position error.
    tol : float, optional
        ``|C v|`` (unit ``v``) at or below ``tol`` counts as unobservable.

    Returns
    -------
    SampledModes
    """
    Phi_cl = sampled_pd_error_matrix(kp, kv, T)
    C = np.asarray(C, dtype=float).reshape(1, 2)
    eigenvalues, eigenvectors = np.linalg.eig(Phi_cl)
    output_gains = np.abs(C @ eigenvectors).ravel()
    rank = int(np.linalg.matrix_rank(np.vstack([C, C @ Phi_cl]), tol=tol))
    return SampledModes(eigenvalues, eigenvectors, output_gains, output_gains > tol, rank)
