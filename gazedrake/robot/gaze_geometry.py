"""Head angles that point the right eye's optical axis at a point.

On the iKin eye chains. The head vector is
``[neck_pitch, neck_roll, neck_yaw, eyes_tilt, right_eye_pan, left_eye_pan]``
(the URDF's joint order). Like iKinGazeCtrl, the neck takes most of the
turn and the eyes the rest: the solve minimises the right eye's pointing
error plus a small cost on eye angles, within joint limits, neck roll held
at zero (Gauss-Newton with the chain's analytic Jacobian, a few steps from
the current posture), and then turns the left eye to the same point
(vergence, in closed form). A point outside the joint limits gives the
closest posture the limits allow, never an exception. The solve runs
compiled (``gaze_kernels``).
"""

import numpy as np

from gazedrake.robot import gaze_kernels
from gazedrake.robot import icub_kinematics as ik
from gazedrake.task_model import SIDES

EYE_COST = 0.05
"""Weight of the eye angles against the pointing error (rad per rad)."""

_ROWS = {side: ik.eye_rows(side)[1:] for side in SIDES}
LOWER = np.array([r.lower for r in _ROWS["right"]] + [_ROWS["left"][-1].lower])
UPPER = np.array([r.upper for r in _ROWS["right"]] + [_ROWS["left"][-1].upper])


def eye_pose_world(q_head, side="right") -> np.ndarray:
    """4x4 pose of one eye's optical frame in the world frame."""
    q = np.asarray(q_head, float)
    pan = q[4] if side == "right" else q[5]
    return ik.X_WORLD_ROOT @ ik.eye_pose_root(side, [*q[:4], pan])


def pointing_error(q_head, target, side="right") -> float:
    """Angle between an eye's optical axis and the direction to ``target``
    (rad)."""
    pose = eye_pose_world(q_head, side)
    direction = np.asarray(target, float) - pose[:3, 3]
    cos = pose[:3, 2] @ direction / np.linalg.norm(direction)
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


FREE = np.array([0, 2, 3, 4])
"""Joints the solve moves: neck pitch, neck yaw, eyes tilt, right pan."""

GAUSS_NEWTON_STEPS = 20
"""Most Gauss-Newton steps of one solve."""


_EYE_ROWS = {side: ik.dh_table(_ROWS[side]) for side in SIDES}
_EYE_BASE = {side: ik.X_WORLD_ROOT @ ik.neck_base_root(side) for side in SIDES}
"""Each eye chain's world pose before the neck."""


def solve_head_angles(target, q_start=None) -> np.ndarray:
    """Head angles that fixate ``target`` (world frame, metres), starting
    the search from ``q_start``."""
    q_start = np.zeros(6) if q_start is None else np.asarray(q_start, float)
    target = np.asarray(target, float)
    lower, upper = LOWER[FREE], UPPER[FREE]
    x = gaze_kernels.gaze_solve(
        np.clip(q_start[FREE], lower, upper), target, _EYE_BASE["right"],
        _EYE_ROWS["right"], FREE, EYE_COST, lower, upper, GAUSS_NEWTON_STEPS)
    q = np.zeros(6)
    q[FREE] = x
    q[5] = _verge_left_eye(q, target)
    return q


_PAN_ROW = _ROWS["left"][-1]
assert _PAN_ROW.a == 0.0 and _PAN_ROW.d == 0.0 and np.isclose(
    _PAN_ROW.alpha, np.pi / 2), "the vergence formula assumes this pan row"


def _verge_left_eye(q, target) -> float:
    """Left-eye pan that points it at ``target`` given the rest of ``q``,
    in closed form: the pan turns the optical axis, ``Rz(theta) Rx(pi/2)
    e_z = (sin theta, -cos theta, 0)``, within the xy plane of the frame
    before it, so it points along the target's projection on that plane
    when ``theta = atan2(x, -y)``; clipped to the pan's limits."""
    heading = gaze_kernels.last_joint_heading(
        _EYE_BASE["left"], _EYE_ROWS["left"], np.append(q[:4], q[5]),
        np.asarray(target, float))
    pan = heading - _PAN_ROW.offset
    pan = (pan + np.pi) % (2 * np.pi) - np.pi
    return float(np.clip(pan, LOWER[5], UPPER[5]))
