"""The compiled gaze solve (``gaze_geometry.solve_head_angles``).

The solve is a projected Gauss-Newton on the right eye's pointing
residual: a few thousand residuals, Jacobians and least-squares steps a
trial, each a dozen numpy calls on 3- and 4-vectors. Here the whole solve
is one compiled call of plain float64 arithmetic (no fast-math flags), each
step's least squares by numba's own ``np.linalg.lstsq`` (LAPACK's
``dgelsd`` through SciPy's public bindings, the minimum-norm solution with
numpy's default cut-off for small singular values).
``tests/test_gaze_kernels.py`` checks it against the numpy code it
replaced (``tests/gaze_reference.py``) within tolerances. Compiled once
and cached on disk (``cache=True``).
"""

import math

import numba
import numpy as np

from gazedrake.robot.chain_kernels import chain_frames, matmul, sum_of_products


@numba.njit(cache=True)
def least_squares(a, b):
    """``np.linalg.lstsq(a, b, rcond=None)[0]`` for an (m, n) matrix and
    one right-hand side: the minimum-norm least-squares solution, singular
    values below ``eps * max(m, n)`` times the largest taken as zero.
    Raises ``np.linalg.LinAlgError`` for a matrix with a NaN or an
    infinity, or where the SVD does not converge."""
    m, n = a.shape
    rcond = np.finfo(np.float64).eps * max(m, n)
    return np.linalg.lstsq(np.ascontiguousarray(a), b, rcond)[0]


@numba.njit(cache=True)
def pointing_residual(x, target, base, rows, free, eye_cost):
    """The right eye's pointing residual plus the cost on the eye angles
    (5,), and its analytic Jacobian in the free joints (5, 4), for the
    head angles that are ``x`` in the joints ``free`` and zero elsewhere
    (``base``, ``rows``: the eye chain).

    The residual is the unit target direction in the eye frame across the
    optical axis (x, y), plus a penalty when the target lies behind it,
    then ``eye_cost`` times the tilt and pan (``x[2]``, ``x[3]``). Turning
    joint j about its world axis w through o changes the eye-frame target
    vector ``R^T (t - p)`` by ``-R^T (w x (t - o))`` per radian."""
    q = np.zeros(len(rows))
    for j in range(len(free)):
        q[free[j]] = x[j]
    frames, eye = chain_frames(base, rows, q)
    to_target = np.empty(3)
    for i in range(3):
        to_target[i] = target[i] - eye[i, 3]
    distance = math.sqrt(sum_of_products(to_target, to_target))
    u = np.empty(3)
    for i in range(3):
        u[i] = sum_of_products(eye[:3, i], to_target) / distance
    behind = u[2] < 0.0
    r = np.array([u[0], u[1], u[2] if behind else 0.0,
                  eye_cost * x[2], eye_cost * x[3]])
    minus_projector = np.empty((3, 3))
    for i in range(3):
        for k in range(3):
            identity = 1.0 if i == k else 0.0
            minus_projector[i, k] = -((identity - u[i] * u[k]) / distance)
    turn = np.empty((3, len(free)))  # axis x lever, one column per joint
    for j in range(len(free)):
        axis, origin = frames[free[j], :3, 2], frames[free[j], :3, 3]
        lever = target - origin
        turn[0, j] = axis[1] * lever[2] - axis[2] * lever[1]
        turn[1, j] = axis[2] * lever[0] - axis[0] * lever[2]
        turn[2, j] = axis[0] * lever[1] - axis[1] * lever[0]
    jacobian = np.zeros((5, len(free)))
    jacobian[:3] = matmul(matmul(minus_projector, eye[:3, :3].T.copy()), turn)
    if not behind:
        jacobian[2] = 0.0
    jacobian[3, 2] = jacobian[4, 3] = eye_cost
    return r, jacobian


@numba.njit(cache=True)
def bounded_step(jacobian, r, x, lower, upper):
    """The Gauss-Newton step ``lstsq(jacobian, -r)`` with the variables
    that sit on a bound and would leave the box held fixed (a simple active
    set)."""
    n = len(x)
    free = np.ones(n, dtype=np.bool_)
    delta = np.zeros(n)
    for _ in range(n):
        columns = np.flatnonzero(free)
        delta = np.zeros(n)
        if len(columns) > 0:
            delta[columns] = least_squares(jacobian[:, columns], -r)
        blocked = free & (((x <= lower) & (delta < 0.0))
                          | ((x >= upper) & (delta > 0.0)))
        if not blocked.any():
            break
        free &= ~blocked
    return delta


@numba.njit(cache=True)
def _clip(values, lower, upper):
    """``np.clip(values, lower, upper)`` of finite bounds."""
    out = np.empty(len(values))
    for i in range(len(values)):
        out[i] = min(max(values[i], lower[i]), upper[i])
    return out


@numba.njit(cache=True)
def gaze_solve(x, target, base, rows, free, eye_cost, lower, upper,
               iterations):
    """The free joints that minimise ``|pointing_residual|^2`` within the
    bounds, by Gauss-Newton steps from ``x`` projected onto the box, halving
    a step that does not reduce the cost, until a step moves no joint by
    more than 1e-5 rad."""
    r, jacobian = pointing_residual(x, target, base, rows, free, eye_cost)
    for _ in range(iterations):
        delta = bounded_step(jacobian, r, x, lower, upper)
        cost = sum_of_products(r, r)
        improved = False
        for _ in range(10):
            candidate = _clip(x + delta, lower, upper)
            r_candidate, j_candidate = pointing_residual(
                candidate, target, base, rows, free, eye_cost)
            if sum_of_products(r_candidate, r_candidate) < cost:
                improved = True
                break
            delta /= 2
        if not improved:
            break
        converged = np.max(np.abs(candidate - x)) < 1e-5
        x, r, jacobian = candidate, r_candidate, j_candidate
        if converged:
            break
    return x


@numba.njit(cache=True)
def last_joint_heading(base, rows, q, target):
    """``atan2(x, -y)`` of ``target`` in the frame before the chain's last
    joint (x, y its first two axes): the angle that turns a joint with
    ``Rx(pi/2)`` after it, and no offset, to face the target."""
    frames, _ = chain_frames(base, rows, q)
    before = frames[len(q) - 1]
    relative = np.empty(3)
    for i in range(3):
        relative[i] = target[i] - before[i, 3]
    x = sum_of_products(before[:3, 0], relative)
    y = sum_of_products(before[:3, 1], relative)
    return math.atan2(x, -y)
