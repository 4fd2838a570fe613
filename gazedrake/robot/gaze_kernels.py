"""The compiled gaze solve (``gaze_geometry.solve_head_angles``).

The solve is a projected Gauss-Newton on the right eye's pointing
residual: a few thousand residuals, Jacobians and least-squares steps a
trial, each a dozen numpy calls on 3- and 4-vectors. Here the whole solve
is one compiled call, with the float64 operations of the numpy code in the
same order (the chain's as ``chain_kernels`` computes them), and each
step's least squares solved by the very LAPACK call ``np.linalg.lstsq``
makes, to numpy's own ``dgelsd``: every bit is the numpy code's
(``tests/test_gaze_kernels.py`` checks it against that code, kept in
``tests/gaze_reference.py``). No fast-math flags. Compiled once and cached
on disk (``cache=True``).
"""

import ctypes
import math

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic
from numpy.linalg import _umath_linalg

from gazedrake.robot.chain_kernels import chain_frames, fused_matmul, sum_of_products


def _numpy_lapack_address(routine):
    """Address of a LAPACK routine in the library numpy's own ``linalg``
    calls (64-bit integers), so a kernel solves exactly as numpy does."""
    library = ctypes.CDLL(_umath_linalg.__file__)
    for name in (f"scipy_{routine}_64_", f"{routine}_64_"):
        if hasattr(library, name):
            return ctypes.cast(getattr(library, name), ctypes.c_void_p).value
    raise ImportError(f"numpy's LAPACK has no 64-bit-integer {routine}")


NUMPY_DGELSD = _numpy_lapack_address("dgelsd")
"""numpy's ``dgelsd``, the LAPACK driver of ``np.linalg.lstsq``."""


@intrinsic
def _call_dgelsd(typingctx, address, m, n, nrhs, a, lda, b, ldb, s, rcond,
                 rank, work, lwork, iwork, info):
    """Calls the Fortran ``dgelsd`` at ``address``; the other arguments
    are the addresses of its 14 arguments (Fortran passes by reference)."""
    arguments = (m, n, nrhs, a, lda, b, ldb, s, rcond, rank, work, lwork,
                 iwork, info)
    signature = types.void(address, *arguments)

    def codegen(context, builder, sig, args):
        pointer = ir.IntType(8).as_pointer()
        function = builder.inttoptr(args[0], ir.FunctionType(
            ir.VoidType(), [pointer] * len(arguments)).as_pointer())
        builder.call(function, [builder.inttoptr(a, pointer)
                                for a in args[1:]])
        return context.get_dummy_value()

    return signature, codegen


@numba.njit(cache=True)
def _dgelsd(address, ints, a_columns, x, singular_values, rcond, work, iwork):
    """One ``dgelsd`` call; ``ints`` holds its integer arguments m, n,
    nrhs, lda, ldb, rank, lwork, info. The arrays are this function's
    arguments so that they live until the call returns."""
    _call_dgelsd(address, ints[0:].ctypes.data, ints[1:].ctypes.data,
                 ints[2:].ctypes.data, a_columns.ctypes.data,
                 ints[3:].ctypes.data, x.ctypes.data, ints[4:].ctypes.data,
                 singular_values.ctypes.data, rcond.ctypes.data,
                 ints[5:].ctypes.data, work.ctypes.data,
                 ints[6:].ctypes.data, iwork.ctypes.data,
                 ints[7:].ctypes.data)


@numba.njit(cache=True)
def least_squares(dgelsd, a, b):
    """``np.linalg.lstsq(a, b, rcond=None)[0]`` for an (m, n) matrix with
    m >= n and one right-hand side, and LAPACK's ``info`` (0: solved): the
    calls numpy makes, workspace query included, with its arguments, to
    its own ``dgelsd`` (at the address ``dgelsd``)."""
    m, n = a.shape
    ints = np.array([m, n, 1, m, m, 0, -1, 0], dtype=np.int64)
    a_columns = np.empty(m * n)  # column-major, as Fortran reads it
    for j in range(n):
        for i in range(m):
            a_columns[j * m + i] = a[i, j]
    x = b.copy()
    singular_values = np.empty(n)
    rcond = np.array([np.finfo(np.float64).eps * m])
    work, iwork = np.empty(1), np.empty(1, dtype=np.int64)
    _dgelsd(dgelsd, ints, a_columns, x, singular_values, rcond, work, iwork)
    if ints[7] == 0:
        ints[6] = np.int64(work[0])
        work, iwork = np.empty(ints[6]), np.empty(iwork[0], dtype=np.int64)
        _dgelsd(dgelsd, ints, a_columns, x, singular_values, rcond, work,
                iwork)
    return x[:n].copy(), ints[7]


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
    jacobian[:3] = fused_matmul(fused_matmul(minus_projector,
                                             eye[:3, :3].T.copy()), turn)
    if not behind:
        jacobian[2] = 0.0
    jacobian[3, 2] = jacobian[4, 3] = eye_cost
    return r, jacobian


@numba.njit(cache=True)
def bounded_step(dgelsd, jacobian, r, x, lower, upper):
    """The Gauss-Newton step ``lstsq(jacobian, -r)`` with the variables
    that sit on a bound and would leave the box held fixed (a simple active
    set), and LAPACK's ``info``."""
    n = len(x)
    free = np.ones(n, dtype=np.bool_)
    delta = np.zeros(n)
    for _ in range(n):
        columns = np.flatnonzero(free)
        delta = np.zeros(n)
        if len(columns) > 0:
            solution, info = least_squares(dgelsd, jacobian[:, columns].copy(), -r)
            if info != 0:
                return delta, info
            delta[columns] = solution
        blocked = free & (((x <= lower) & (delta < 0.0))
                          | ((x >= upper) & (delta > 0.0)))
        if not blocked.any():
            break
        free &= ~blocked
    return delta, 0


@numba.njit(cache=True)
def _clip(values, lower, upper):
    """``np.clip(values, lower, upper)`` of finite bounds."""
    out = np.empty(len(values))
    for i in range(len(values)):
        out[i] = min(max(values[i], lower[i]), upper[i])
    return out


@numba.njit(cache=True)
def gaze_solve(dgelsd, x, target, base, rows, free, eye_cost, lower, upper,
               iterations):
    """The free joints that minimise ``|pointing_residual|^2`` within the
    bounds, by Gauss-Newton steps from ``x`` projected onto the box, halving
    a step that does not reduce the cost, until a step moves no joint by
    more than 1e-5 rad; and LAPACK's ``info`` (0: every step solved)."""
    r, jacobian = pointing_residual(x, target, base, rows, free, eye_cost)
    for _ in range(iterations):
        delta, info = bounded_step(dgelsd, jacobian, r, x, lower, upper)
        if info != 0:
            return x, info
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
    return x, 0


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
