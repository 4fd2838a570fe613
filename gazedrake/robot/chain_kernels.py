"""Compiled forward kinematics of DH chains (``icub_kinematics``,
``gaze_kernels``).

Forward kinematics runs tens of thousands of times a trial (the palm, the
eyes, the gaze solve), each a few 4x4 numpy products. Here a chain is one
loop of plain float64 products and sums (no fast-math flags), the numpy
code's arithmetic up to rounding: ``tests/test_chain_kernels.py`` checks
each kernel against numpy within a tolerance that a few sums of four
products allow. A chain's rows are given as a table, one row per joint of
(a, d, cos alpha, sin alpha, offset) (``icub_kinematics.dh_table``).
Compiled once and cached on disk (``cache=True``).
"""

import math

import numba
import numpy as np


@numba.njit(cache=True)
def matmul(a, b):
    """``a @ b`` of two small float64 matrices, each entry summed over the
    inner index in order."""
    m, inner = a.shape
    n = b.shape[1]
    out = np.empty((m, n))
    for i in range(m):
        for j in range(n):
            total = 0.0
            for k in range(inner):
                total += a[i, k] * b[k, j]
            out[i, j] = total
    return out


@numba.njit(cache=True)
def dh_matrix(a, d, cos_alpha, sin_alpha, theta):
    """``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` as ``icub_kinematics.dh_transform``
    builds it (``theta`` includes the row's offset)."""
    ct, st = math.cos(theta), math.sin(theta)
    out = np.zeros((4, 4))
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = (
        ct, -st * cos_alpha, st * sin_alpha, a * ct)
    out[1, 0], out[1, 1], out[1, 2], out[1, 3] = (
        st, ct * cos_alpha, -ct * sin_alpha, a * st)
    out[2, 1], out[2, 2], out[2, 3] = sin_alpha, cos_alpha, d
    out[3, 3] = 1.0
    return out


@numba.njit(cache=True)
def _next_pose(pose, row, q):
    """``pose`` times the DH matrix of ``row`` (a, d, cos alpha, sin
    alpha, offset) at the angle ``q``."""
    return matmul(pose, dh_matrix(row[0], row[1], row[2], row[3],
                                        q + row[4]))


@numba.njit(cache=True)
def chain_frames(base, rows, q):
    """The pose before each joint of a chain (its rotation axis is the z
    axis) and the chain's last pose: ``base`` times the DH matrices of
    ``rows`` (one row per joint) at the angles ``q``."""
    frames = np.empty((len(q), 4, 4))
    pose = base
    for i in range(len(q)):
        frames[i] = pose
        pose = _next_pose(pose, rows[i], q[i])
    return frames, pose


@numba.njit(cache=True)
def chain_pose(base, rows, q):
    """The last pose of the chain of :func:`chain_frames`."""
    pose = base
    for i in range(len(q)):
        pose = _next_pose(pose, rows[i], q[i])
    return pose


@numba.njit(cache=True)
def sum_of_products(a, b):
    """``a @ b`` of two vectors, summed in index order."""
    total = 0.0
    for i in range(len(a)):
        total = total + a[i] * b[i]
    return total
