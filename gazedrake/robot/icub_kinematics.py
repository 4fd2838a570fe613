"""iCub v1 kinematic chains as iKin writes them, and their forward kinematics.

The tables are the standard-DH rows of iKin's ``iCubArm`` and ``iCubEye``
(robotology/icub-main ``iKinFwd.cpp``, BSD-3-Clause): each row is
``H = Rz(q + offset) Tz(d) Tx(A) Rx(alpha)``, chained after the base ``H0``.
Joint angles ``q`` are iKin's (the robot's encoder convention, radians).
Everything here is expressed in the iCub *root* frame (x backward, y right,
z up); :data:`X_WORLD_ROOT` maps it into the project's world frame
(x forward, y left, z up, same origin).

The chains are multiplied out by the compiled ``chain_kernels``. This module is the single source of the humanoid's
geometry: ``humanoid_model`` turns these rows into the URDF that Drake loads.
"""

import functools
import math
from dataclasses import dataclass

import numpy as np

from gazedrake.robot import chain_kernels

DEG = np.pi / 180.0


@dataclass(frozen=True)
class DhRow:
    """One standard-DH link; ``name`` is the joint that drives it."""

    name: str
    a: float
    d: float
    alpha: float
    offset: float
    lower: float = 0.0
    upper: float = 0.0


H0_ROOT = np.array(
    [[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [1.0, 0.0, 0.0, 0.0],
     [0.0, 0.0, 0.0, 1.0]])
"""iKin's base transform from the root frame to the first DH frame (v1, v2)."""

X_WORLD_ROOT = np.diag([-1.0, -1.0, 1.0, 1.0])
"""World frame (x forward, y left, z up) from the iCub root frame: Rz(pi)."""

TORSO_ROWS = (
    DhRow("torso_pitch", 0.032, 0.0, np.pi / 2, 0.0, -22 * DEG, 84 * DEG),
    DhRow("torso_roll", 0.0, -0.0055, np.pi / 2, -np.pi / 2,
          -39 * DEG, 39 * DEG),
)
"""Torso pitch and roll, shared by the arm and eye chains (kept at zero)."""


@functools.cache
def arm_rows(side: str) -> tuple[DhRow, ...]:
    """The torso-yaw and 7 arm rows of iKin's v1 ``iCubArm`` for one side.

    Joint limits are iKin's defaults (icub.md, section 2).
    """
    s = {"right": 1.0, "left": -1.0}[side]
    p = f"{side}_"
    right = side == "right"
    return (
        DhRow("torso_yaw", -0.0233647 * s, -0.1433, np.pi / 2 * s,
              -105 * DEG * s, -59 * DEG, 59 * DEG),
        DhRow(p + "shoulder_pitch", 0.0, -0.10774 * s, np.pi / 2 * s,
              -np.pi / 2 * s, -95.5 * DEG, 5 * DEG),
        DhRow(p + "shoulder_roll", 0.0, 0.0, -np.pi / 2 * s, -np.pi / 2,
              0.0, 160.8 * DEG),
        DhRow(p + "shoulder_yaw", -0.015 * s, -0.15228 * s, -np.pi / 2,
              -105 * DEG if right else 75 * DEG, -37 * DEG, 100 * DEG),
        DhRow(p + "elbow", 0.015 * s, 0.0, np.pi / 2, 0.0,
              5.5 * DEG, 106 * DEG),
        DhRow(p + "wrist_prosup", 0.0, -0.1373 * s, np.pi / 2, -np.pi / 2,
              -50 * DEG, 50 * DEG),
        DhRow(p + "wrist_pitch", 0.0, 0.0, np.pi / 2, np.pi / 2,
              -65 * DEG, 10 * DEG),
        DhRow(p + "wrist_yaw", 0.0625, 0.016 * s, 0.0,
              np.pi if right else 0.0, -25 * DEG, 25 * DEG),
    )


@functools.cache
def eye_rows(side: str) -> tuple[DhRow, ...]:
    """The neck-base and head rows of iKin's v1 ``iCubEye`` for one eye.

    The eye's pan joint is named ``{side}_eye_pan``; version and vergence
    combine into it as pan_R = version - vergence/2, pan_L = version +
    vergence/2 (iKinGazeCtrl). The last frame is the optical frame: z along
    the optical axis, x right, y down, as Drake's camera frame.
    """
    s = {"right": 1.0, "left": -1.0}[side]
    return (
        DhRow("torso_yaw", 0.00231, -0.1933, -np.pi / 2, -np.pi / 2,
              -59 * DEG, 59 * DEG),
        DhRow("neck_pitch", 0.033, 0.0, np.pi / 2, np.pi / 2,
              -40 * DEG, 30 * DEG),
        DhRow("neck_roll", 0.0, 0.001, -np.pi / 2, -np.pi / 2,
              -70 * DEG, 60 * DEG),
        DhRow("neck_yaw", -0.054, 0.0825, -np.pi / 2, np.pi / 2,
              -55 * DEG, 55 * DEG),
        DhRow("eyes_tilt", 0.0, 0.034 * s, -np.pi / 2, 0.0,
              -35 * DEG, 15 * DEG),
        DhRow(f"{side}_eye_pan", 0.0, 0.0, np.pi / 2, -np.pi / 2,
              -50 * DEG, 50 * DEG),
    )


def dh_transform(row: DhRow, q: float) -> np.ndarray:
    """``Rz(q + offset) Tz(d) Tx(a) Rx(alpha)`` as a 4x4 matrix."""
    theta = q + row.offset
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(row.alpha), math.sin(row.alpha)
    return np.array([ct, -st * ca, st * sa, row.a * ct,
                     st, ct * ca, -ct * sa, row.a * st,
                     0.0, sa, ca, row.d,
                     0.0, 0.0, 0.0, 1.0]).reshape(4, 4)


def dh_table(rows) -> np.ndarray:
    """DH rows as ``chain_kernels`` reads them: one row per joint of
    (a, d, cos alpha, sin alpha, offset)."""
    return np.array([[row.a, row.d, math.cos(row.alpha), math.sin(row.alpha),
                      row.offset] for row in rows]).reshape(-1, 5)


def _chain_pose(base, table, q) -> np.ndarray:
    """``base * prod H_i`` of the rows ``table`` at the angles ``q``."""
    q = np.asarray(q, float)
    if len(q) != len(table):
        raise ValueError(f"{len(q)} angles for a chain of {len(table)} joints")
    return chain_kernels.chain_pose(base, table, q)


def chain_pose(rows, q) -> np.ndarray:
    """Pose of a chain's last frame in the root frame, ``H0 * prod H_i``."""
    return _chain_pose(H0_ROOT, dh_table(rows), q)


@functools.cache
def _palm_table(side: str) -> np.ndarray:
    """The DH table of the torso and one arm."""
    return dh_table(TORSO_ROWS + arm_rows(side))


def palm_pose_root(side: str, q_arm) -> np.ndarray:
    """Palm frame in the root frame for 7 arm angles, torso at zero."""
    return _chain_pose(H0_ROOT, _palm_table(side),
                       np.concatenate([np.zeros(3), q_arm]))


@functools.cache
def neck_base_root(side: str) -> np.ndarray:
    """The fixed part of the eye chain (torso at zero, up to the neck)."""
    return chain_pose(TORSO_ROWS + eye_rows(side)[:1], np.zeros(3))


@functools.cache
def _head_table(side: str) -> np.ndarray:
    """The DH table of the head joints of one eye's chain."""
    return dh_table(eye_rows(side)[1:])


def eye_pose_root(side: str, q_head) -> np.ndarray:
    """Eye optical frame in the root frame for (neck pitch, roll, yaw,
    eyes tilt, this eye's pan), torso at zero."""
    return _chain_pose(neck_base_root(side), _head_table(side), q_head)
