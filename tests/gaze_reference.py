"""The gaze solve as plain numpy (the code that ``robot.gaze_kernels``
replaced), the reference its compiled parts are checked against."""

import numpy as np

from gazedrake.robot import icub_kinematics as ik
from gazedrake.robot.gaze_geometry import _ROWS, EYE_COST, FREE, LOWER, UPPER


def _chain_frames(q_head, side="right"):
    """World poses of the frame each eye-chain joint turns about (its z
    axis through its origin), in chain order, and the eye's pose."""
    q = np.asarray(q_head, float)
    pan = q[4] if side == "right" else q[5]
    pose = ik.X_WORLD_ROOT @ ik.neck_base_root(side)
    joint_frames = []
    for row, qi in zip(_ROWS[side], [*q[:4], pan]):
        joint_frames.append(pose)
        pose = pose @ ik.dh_transform(row, qi)
    return joint_frames, pose


def _residual_and_jacobian(x, target):
    """Pointing residual of the right eye plus the cost on the eye angles,
    and its analytic Jacobian in the ``FREE`` joints.

    The residual is the unit target direction in the eye frame across the
    optical axis (x, y), plus a penalty when the target lies behind it.
    Turning joint j about its world axis w through o changes the eye-frame
    target vector ``R^T (t - p)`` by ``-R^T (w x (t - o))`` per radian."""
    q = np.zeros(6)
    q[FREE] = x
    joint_frames, eye = _chain_frames(q, "right")
    rotation, position = eye[:3, :3], eye[:3, 3]
    to_target = target - position
    distance = np.linalg.norm(to_target)
    u = rotation.T @ to_target / distance
    behind = u[2] < 0.0
    r = np.array([u[0], u[1], u[2] if behind else 0.0,
                  EYE_COST * x[2], EYE_COST * x[3]])
    frames = np.array([joint_frames[j] for j in FREE])
    axes, origins = frames[:, :3, 2], frames[:, :3, 3]
    projector = (np.eye(3) - np.outer(u, u)) / distance
    jacobian = np.zeros((5, len(FREE)))
    lever = target - origins
    turn = (axes[:, [1, 2, 0]] * lever[:, [2, 0, 1]]
            - axes[:, [2, 0, 1]] * lever[:, [1, 2, 0]])  # axes x lever
    jacobian[:3] = -projector @ rotation.T @ turn.T
    if not behind:
        jacobian[2] = 0.0
    jacobian[3, 2] = jacobian[4, 3] = EYE_COST
    return r, jacobian


def _bounded_step(jacobian, r, x, lower, upper):
    """The Gauss-Newton step with the variables that sit on a bound and
    would leave the box held fixed (a simple active set)."""
    free = np.ones(len(x), bool)
    for _ in range(len(x)):
        delta = np.zeros(len(x))
        delta[free] = np.linalg.lstsq(jacobian[:, free], -r, rcond=None)[0]
        blocked = free & (((x <= lower) & (delta < 0))
                          | ((x >= upper) & (delta > 0)))
        if not blocked.any():
            break
        free &= ~blocked
    return delta


def _projected_gauss_newton(residual_and_jacobian, x, lower, upper,
                            iterations=20):
    """Minimises ``|residual(x)|^2`` within box bounds by Gauss-Newton steps
    projected onto the box, halving a step that does not reduce the cost,
    until a step moves no joint by more than 1e-5 rad."""
    r, jacobian = residual_and_jacobian(x)
    for _ in range(iterations):
        delta = _bounded_step(jacobian, r, x, lower, upper)
        for _ in range(10):
            candidate = np.clip(x + delta, lower, upper)
            r_candidate, j_candidate = residual_and_jacobian(candidate)
            if r_candidate @ r_candidate < r @ r:
                break
            delta /= 2
        else:
            break
        converged = np.max(np.abs(candidate - x)) < 1e-5
        x, r, jacobian = candidate, r_candidate, j_candidate
        if converged:
            break
    return x


def solve_head_angles(target, q_start=None) -> np.ndarray:
    """Head angles that fixate ``target`` (world frame, metres), starting
    the search from ``q_start``."""
    q_start = np.zeros(6) if q_start is None else np.asarray(q_start, float)
    target = np.asarray(target, float)
    lower, upper = LOWER[FREE], UPPER[FREE]
    x = _projected_gauss_newton(
        lambda x: _residual_and_jacobian(x, target),
        np.clip(q_start[FREE], lower, upper), lower, upper)
    q = np.zeros(6)
    q[FREE] = x
    q[5] = _verge_left_eye(q, target)
    return q


_PAN_ROW = _ROWS["left"][-1]


def _verge_left_eye(q, target) -> float:
    """Left-eye pan that points it at ``target`` given the rest of ``q``,
    in closed form: the pan turns the optical axis, ``Rz(theta) Rx(pi/2)
    e_z = (sin theta, -cos theta, 0)``, within the xy plane of the frame
    before it, so it points along the target's projection on that plane
    when ``theta = atan2(x, -y)``; clipped to the pan's limits."""
    joint_frames, _ = _chain_frames(q, "left")
    before_pan = joint_frames[-1]
    p = before_pan[:3, :3].T @ (np.asarray(target) - before_pan[:3, 3])
    pan = np.arctan2(p[0], -p[1]) - _PAN_ROW.offset
    pan = (pan + np.pi) % (2 * np.pi) - np.pi
    return float(np.clip(pan, LOWER[5], UPPER[5]))
