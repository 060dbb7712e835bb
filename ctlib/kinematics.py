# kinematics.py - two-link planar arm kinematics (Example 4.2-1) and Cartesian-error helpers (Section 4.7).
"""Kinematics for Chapter 4.

Two-link planar elbow arm (Figure 4.2.1)
    :func:`two_link_fk`, :func:`two_link_ik` (Example 4.2-1, eqs. (2)-(6)),
    :func:`two_link_jacobian` and :func:`two_link_jdot_qdot`, the two
    ingredients of the Cartesian relations (4.7.6) and (4.7.7).

Cartesian control (Section 4.7)
    :func:`orientation_error` (4.7.19), :func:`axis_angle` and
    :func:`rotation_about` (the Euler axis k and angle phi of (4.7.18)),
    :func:`condition_number`, :func:`damped_pinv` and :func:`solve_jacobian`
    for working with J^-1 near singular configurations.

Angles are in radians.  Every function accepts NumPy arrays and works on a
whole batch at once: for the two-link functions the joint angles broadcast
against each other; matrices are stacked along leading axes, ``(..., 2, 2)``
or ``(..., 3, 3)``.
"""
import math

import numpy as np

__all__ = [
    "two_link_fk",
    "two_link_ik",
    "two_link_jacobian",
    "two_link_jdot_qdot",
    "orientation_error",
    "axis_angle",
    "rotation_about",
    "condition_number",
    "damped_pinv",
    "solve_jacobian",
]

#: How far |cos(theta2)| may exceed 1 (round-off) before a point counts as unreachable.
IK_TOLERANCE = 1e-12


def _scalar_or_array(a):
    """Return a Python float for a 0-d array, else the array itself."""
    a = np.asarray(a)
    return float(a) if a.ndim == 0 else a


def _index(flat_index, shape):
    """Readable index of a flattened entry: 3 for 1-D arrays, (1, 2) for 2-D ones."""
    idx = tuple(int(i) for i in np.unravel_index(flat_index, shape))
    return idx[0] if len(idx) == 1 else idx


def _check_lengths(a1, a2):
    if not (a1 > 0 and a2 > 0):
        raise ValueError(f"link lengths must be positive, got a1 = {a1!r}, a2 = {a2!r}")


# ---------------------------------------------------------------------------
# Two-link planar arm
# ---------------------------------------------------------------------------

def two_link_fk(theta1, theta2, a1, a2):
    """End-effector position of the two-link planar arm (Figure 4.2.1).

    x = a1 cos(theta1) + a2 cos(theta1 + theta2),
    y = a1 sin(theta1) + a2 sin(theta1 + theta2).

    Parameters
    ----------
    theta1, theta2 : float or array_like
        Joint angles (rad); theta2 is measured relative to link 1.
    a1, a2 : float
        Link lengths.

    Returns
    -------
    x, y : float or ndarray
        Broadcast shape of ``theta1`` and ``theta2``.

    Examples
    --------
    >>> two_link_fk(0.0, math.pi / 2, 2.0, 2.0)
    (2.0, 2.0)
    """
    theta1 = np.asarray(theta1, dtype=float)
    theta12 = theta1 + np.asarray(theta2, dtype=float)
    x = a1 * np.cos(theta1) + a2 * np.cos(theta12)
    y = a1 * np.sin(theta1) + a2 * np.sin(theta12)
    return _scalar_or_array(x), _scalar_or_array(y)


def _cos_theta2(x, y, a1, a2):
    """Law of cosines for the triangle (0, elbow, hand): cos(theta2).

    With r the distance from the base to the hand, r^2 = a1^2 + a2^2 + 2 a1 a2 cos(theta2),
    so cos(theta2) = (r^2 - a1^2 - a2^2) / (2 a1 a2).
    """
    r2 = x * x + y * y
    return (r2 - a1 * a1 - a2 * a2) / (2.0 * a1 * a2)


def _unreachable(x, y, a1, a2):
    """Boolean mask of the points outside the annulus |a1 - a2| <= r <= a1 + a2."""
    C = _cos_theta2(np.asarray(x, dtype=float), np.asarray(y, dtype=float), a1, a2)
    return ~(np.abs(C) <= 1.0 + IK_TOLERANCE)          # also catches NaN


def _unreachable_message(x, y, a1, a2, mask):
    """Message naming the first unreachable point of a batch."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    first = int(np.flatnonzero(mask.ravel())[0])
    xi, yi = x.ravel()[first], y.ravel()[first]
    where = "" if x.ndim == 0 else f" (index {_index(first, x.shape)}, first of {int(mask.sum())} unreachable)"
    return (f"point (x, y) = ({xi:.6g}, {yi:.6g}){where} is out of reach: "
            f"r = {math.hypot(xi, yi):.6g} is outside the reachable annulus "
            f"|a1 - a2| = {abs(a1 - a2):.6g} <= r <= a1 + a2 = {a1 + a2:.6g}")


def two_link_ik(x, y, a1, a2, elbow="down"):
    """Inverse kinematics of the two-link planar arm, Example 4.2-1 eqs. (2)-(6).

    r^2 = x^2 + y^2,  C = cos(theta2) = (r^2 - a1^2 - a2^2) / (2 a1 a2),
    D = +-sqrt(1 - C^2),  theta2 = atan2(D, C),
    theta1 = atan2(y, x) - atan2(a2 sin(theta2), a1 + a2 cos(theta2)).

    Parameters
    ----------
    x, y : float or array_like
        Hand position(s); they broadcast against each other.
    a1, a2 : float
        Link lengths (positive).
    elbow : {"down", "up"}
        ``"down"`` takes D > 0, so theta2 >= 0 (the book's choice for
        Figure 4.2.3); ``"up"`` takes D < 0, so theta2 <= 0.

    Returns
    -------
    theta1, theta2 : float or ndarray
        Joint angles in (-pi, pi] for theta2; theta1 is a difference of two
        atan2 values, in (-2 pi, 2 pi).

    Raises
    ------
    ValueError
        If a point lies outside the reachable annulus
        |a1 - a2| <= r <= a1 + a2.  The message names the (first) offending
        point and the annulus.  Round-off up to ``IK_TOLERANCE`` in C is
        forgiven (C is clipped to [-1, 1]).

    Notes
    -----
    Our copy of eq. (3) reads C = (r^2 - a1^2 + a2^2) / (2 a1 a2).  The
    law of cosines on the triangle formed by the base, the elbow and the hand
    gives r^2 = a1^2 + a2^2 + 2 a1 a2 cos(theta2), so the a2^2 term must carry
    a minus sign.  ``tests/test_kinematics.py`` evaluates the printed
    formula and shows that its angles do not return the Example 4.2-1 circle
    through :func:`two_link_fk`, whereas this function does to 1e-12.

    Examples
    --------
    >>> t1, t2 = two_link_ik(2.0, 2.0, 2.0, 2.0)
    >>> round(t1, 12), round(t2, 12)
    (0.0, 1.570796326795)
    """
    _check_lengths(a1, a2)
    if elbow not in ("down", "up"):
        raise ValueError(f'elbow must be "down" or "up", got {elbow!r}')
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    bad = _unreachable(x, y, a1, a2)
    if np.any(bad):
        raise ValueError(_unreachable_message(x, y, a1, a2, bad))
    C = np.clip(_cos_theta2(x, y, a1, a2), -1.0, 1.0)   # (3), corrected
    D = np.sqrt(1.0 - C * C)                              # (4)
    if elbow == "up":
        D = -D
    theta2 = np.arctan2(D, C)                             # (5)
    theta1 = np.arctan2(y, x) - np.arctan2(a2 * D, a1 + a2 * C)   # (6)
    return _scalar_or_array(theta1), _scalar_or_array(theta2)


def two_link_jacobian(theta1, theta2, a1, a2):
    """Jacobian J = d(x, y)/d(theta1, theta2) of the two-link arm, as in (4.7.6).

    J = [[-a1 s1 - a2 s12, -a2 s12],
         [ a1 c1 + a2 c12,  a2 c12]],  s12 = sin(theta1 + theta2), ...

    Its determinant is a1 a2 sin(theta2): the arm is singular when it is
    fully stretched or folded (the edges of the reachable annulus).

    Returns
    -------
    J : ndarray, shape ``broadcast(theta1, theta2).shape + (2, 2)``
    """
    theta1 = np.asarray(theta1, dtype=float)
    theta12 = theta1 + np.asarray(theta2, dtype=float)
    s1, c1 = np.sin(theta1), np.cos(theta1)
    s12, c12 = np.sin(theta12), np.cos(theta12)
    s1, c1, s12, c12 = np.broadcast_arrays(s1, c1, s12, c12)
    J = np.empty(s1.shape + (2, 2))
    J[..., 0, 0] = -a1 * s1 - a2 * s12
    J[..., 0, 1] = -a2 * s12
    J[..., 1, 0] = a1 * c1 + a2 * c12
    J[..., 1, 1] = a2 * c12
    return J


def two_link_jdot_qdot(theta, thetadot, a1, a2):
    """The product J'(q) q' for the two-link arm, the term subtracted in (4.7.7).

    Differentiating the rows of J in time and multiplying by q' gives
    J' q' = -[a1 c1 w1^2 + a2 c12 w12^2,  a1 s1 w1^2 + a2 s12 w12^2]
    with w1 = theta1', w12 = theta1' + theta2'.  Then p'' = J q'' + J' q'.

    Parameters
    ----------
    theta, thetadot : array_like, shape (..., 2)
        Joint angles and rates.

    Returns
    -------
    ndarray, shape (..., 2)
    """
    theta = np.asarray(theta, dtype=float)
    thetadot = np.asarray(thetadot, dtype=float)
    theta1, theta12 = theta[..., 0], theta[..., 0] + theta[..., 1]
    w1, w12 = thetadot[..., 0], thetadot[..., 0] + thetadot[..., 1]
    jx = -(a1 * np.cos(theta1) * w1**2 + a2 * np.cos(theta12) * w12**2)
    jy = -(a1 * np.sin(theta1) * w1**2 + a2 * np.sin(theta12) * w12**2)
    return np.stack(np.broadcast_arrays(jx, jy), axis=-1)


# ---------------------------------------------------------------------------
# Orientation (Section 4.7, Appendix A)
# ---------------------------------------------------------------------------

def _check_rotations(R, name="R"):
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got {R.shape}")
    return R


def _vee(S):
    """Axial vector (S32 - S23, S13 - S31, S21 - S12) / 2 of a (..., 3, 3) stack."""
    return 0.5 * np.stack([S[..., 2, 1] - S[..., 1, 2],
                           S[..., 0, 2] - S[..., 2, 0],
                           S[..., 1, 0] - S[..., 0, 1]], axis=-1)


def orientation_error(R, R_d):
    """Orientation error e_o = (n x n_d + o x o_d + a x a_d) / 2, (4.7.19).

    n, o, a are the columns of the actual rotation R (the rotation part of
    the arm T matrix (4.7.14)) and n_d, o_d, a_d those of the desired R_d.
    If R_d = rotation_about(k, phi) @ R (a rotation by phi about the base-frame
    axis k takes R into R_d) the result is k sin(phi), as in (4.7.18).

    Parameters
    ----------
    R, R_d : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    R = _check_rotations(R)
    R_d = _check_rotations(R_d, "R_d")
    # Cross products of corresponding columns (vectors along axis -2), summed over columns.
    return 0.5 * np.cross(R, R_d, axis=-2).sum(axis=-1)


def rotation_about(axis, angle):
    """Rotation matrix for a rotation by ``angle`` about ``axis`` (Rodrigues' formula).

    R = cos(phi) I + sin(phi) [k]x + (1 - cos(phi)) k k^T, with k = axis / |axis|.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Need not be a unit vector; must not be zero.
    angle : float or array_like
        Broadcasts against ``axis[..., 0]``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    axis = np.asarray(axis, dtype=float)
    if axis.shape[-1:] != (3,):
        raise ValueError(f"axis must have shape (..., 3), got {axis.shape}")
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("rotation axis must not be the zero vector")
    k = axis / norm
    angle = np.asarray(angle, dtype=float)
    k, angle = np.broadcast_arrays(k, angle[..., None])
    angle = angle[..., 0]
    c, s = np.cos(angle)[..., None, None], np.sin(angle)[..., None, None]
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    zero = np.zeros_like(kx)
    K = np.stack([np.stack([zero, -kz, ky], -1),
                  np.stack([kz, zero, -kx], -1),
                  np.stack([-ky, kx, zero], -1)], -2)
    kkT = k[..., :, None] * k[..., None, :]
    return c * np.eye(3) + s * K + (1.0 - c) * kkT


def axis_angle(R):
    """Euler axis k and angle phi in [0, pi] of a rotation matrix (inverse of :func:`rotation_about`).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    axis : ndarray, shape (..., 3)
        Unit vector; for phi = 0 (no rotation) the axis is arbitrary and
        (0, 0, 1) is returned.  For phi = pi, k and -k are the same rotation.
    angle : float or ndarray, shape (...)
    """
    R = _check_rotations(R)
    cos_phi = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    w = _vee(R)                                       # = k sin(phi)
    sin_phi = np.linalg.norm(w, axis=-1)
    angle = np.arctan2(sin_phi, cos_phi)             # accurate near 0 and pi, unlike arccos
    # Small and moderate angles: k = w / sin(phi).
    with np.errstate(divide="ignore", invalid="ignore"):
        k_small = w / sin_phi[..., None]
    # Angles near pi (sin(phi) loses accuracy): the symmetric part gives k k^T.
    S = 0.5 * (R + np.swapaxes(R, -1, -2)) - cos_phi[..., None, None] * np.eye(3)
    with np.errstate(divide="ignore", invalid="ignore"):
        S = S / (1.0 - cos_phi)[..., None, None]     # = k k^T
    col = np.argmax(np.diagonal(S, axis1=-2, axis2=-1), axis=-1)
    k_big = np.take_along_axis(S, col[..., None, None], axis=-1)[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        k_big = k_big / np.linalg.norm(k_big, axis=-1, keepdims=True)
    flip = np.sum(k_big * w, axis=-1) < 0           # choose the sign with k . w >= 0
    k_big = np.where(flip[..., None], -k_big, k_big)
    axis = np.where((angle < math.pi / 2)[..., None], k_small, k_big)
    tiny = (sin_phi < 1e-12) & (angle < math.pi / 2)
    axis = np.where(tiny[..., None], np.array([0.0, 0.0, 1.0]), axis)
    return axis, _scalar_or_array(angle)


# ---------------------------------------------------------------------------
# Jacobian inverses near singularities
# ---------------------------------------------------------------------------

def _singular_values(J):
    J = np.asarray(J, dtype=float)
    if J.ndim < 2:
        raise ValueError(f"J must be a matrix or a stack of matrices, got shape {J.shape}")
    return np.linalg.svd(J, compute_uv=False)


def condition_number(J):
    """2-norm condition number sigma_max / sigma_min of J (inf when singular).

    Parameters
    ----------
    J : array_like, shape (..., m, n)

    Returns
    -------
    float or ndarray, shape (...)
    """
    s = _singular_values(J)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = s[..., 0] / s[..., -1]
    cond = np.where(s[..., 0] == 0, np.inf, cond)
    return _scalar_or_array(cond)


def damped_pinv(J, damping):
    """Damped least-squares inverse J^T (J J^T + lambda^2 I)^-1.

    Used in place of J^-1 in (4.7.7) near a singularity: it stays bounded
    (its norm is at most 1 / (2 lambda)) at the price of a small error in
    the Cartesian motion.  With ``damping = 0`` it is the Moore-Penrose
    pseudo-inverse.

    Parameters
    ----------
    J : array_like, shape (..., m, n)
    damping : float
        lambda >= 0, in the units of J.

    Returns
    -------
    ndarray, shape (..., n, m)
    """
    J = np.asarray(J, dtype=float)
    if not damping >= 0:
        raise ValueError(f"damping must be >= 0, got {damping!r}")
    if damping == 0:
        return np.linalg.pinv(J)
    m = J.shape[-2]
    A = J @ np.swapaxes(J, -1, -2) + damping**2 * np.eye(m)
    return np.swapaxes(np.linalg.solve(A, J), -1, -2)  # A is symmetric


def solve_jacobian(J, v, tol=1e-10):
    """Solve J x = v for square J, refusing (near-)singular Jacobians.

    Parameters
    ----------
    J : array_like, shape (..., m, m)
    v : array_like, shape (..., m)
    tol : float
        Smallest reciprocal condition number sigma_min / sigma_max accepted.

    Returns
    -------
    x : ndarray, shape (..., m)

    Raises
    ------
    ValueError
        ``"singular Jacobian ..."`` naming the first offending matrix of a
        batch, if sigma_min / sigma_max < tol; use :func:`damped_pinv` there.
    """
    J = np.asarray(J, dtype=float)
    v = np.asarray(v, dtype=float)
    if J.ndim < 2 or J.shape[-1] != J.shape[-2]:
        raise ValueError(f"solve_jacobian needs square J, got shape {J.shape}; use damped_pinv")
    s = _singular_values(J)
    with np.errstate(divide="ignore", invalid="ignore"):
        rcond = np.where(s[..., 0] > 0, s[..., -1] / s[..., 0], 0.0)
    bad = ~(rcond >= tol)
    if np.any(bad):
        first = int(np.flatnonzero(np.ravel(bad))[0])
        where = "" if J.ndim == 2 else f" at index {_index(first, bad.shape)}"
        rc = float(np.ravel(rcond)[first])
        raise ValueError(
            f"singular Jacobian{where}: reciprocal condition number {rc:.3g} < tol = {tol:g}; "
            "J^-1 does not exist (or is not trustworthy) here - use damped_pinv(J, damping)")
    return np.linalg.solve(J, v[..., None])[..., 0]
