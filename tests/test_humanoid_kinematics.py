"""The humanoid model against iKin's numbers (icub.md, section 2 and 3)."""

import numpy as np
import pytest

from gazedrake.robot import icub_kinematics as ik
from gazedrake.robot.arm_ik import ARM_JOINTS

# Root-frame positions at q = 0 from the iKin tables (icub.md).
PALM_AT_ZERO_ROOT = {"right": [-0.011, 0.094, -0.177],
                     "left": [-0.011, -0.094, -0.177]}
EYE_AT_ZERO_ROOT = {"right": [-0.0628, 0.034, 0.3408],
                    "left": [-0.0628, -0.034, 0.3408]}
HEAD_JOINTS = ("neck_pitch", "neck_roll", "neck_yaw", "eyes_tilt")


def _root_to_world(p):
    return (ik.X_WORLD_ROOT @ np.array([*p, 1.0]))[:3]


def _frame_position(plant, context, name):
    return plant.GetFrameByName(name).CalcPoseInWorld(context).translation()


@pytest.mark.parametrize("side", ["right", "left"])
def test_zero_pose_matches_ikin_numbers(humanoid_plant, side):
    context = humanoid_plant.CreateDefaultContext()
    palm = _frame_position(humanoid_plant, context, f"{side}_palm")
    eye = _frame_position(humanoid_plant, context, f"{side}_eye_camera")
    assert np.linalg.norm(palm - _root_to_world(PALM_AT_ZERO_ROOT[side])) \
        < 0.005
    assert np.linalg.norm(eye - _root_to_world(EYE_AT_ZERO_ROOT[side])) \
        < 0.005


def _set_angles(plant, context, names, values):
    for name, value in zip(names, values):
        plant.GetJointByName(name).set_angle(context, value)


@pytest.mark.parametrize("side", ["right", "left"])
def test_arm_forward_kinematics_matches_dh_chain(humanoid_plant, side):
    """At random angles within the limits, the URDF's palm equals the iKin
    DH chain's, which is evaluated independently of the model file."""
    rng = np.random.default_rng(1)
    context = humanoid_plant.CreateDefaultContext()
    rows = ik.arm_rows(side)[1:]
    for _ in range(10):
        q = rng.uniform([r.lower for r in rows], [r.upper for r in rows])
        _set_angles(humanoid_plant, context,
                    [f"{side}_{j}" for j in ARM_JOINTS], q)
        expected = (ik.X_WORLD_ROOT @ ik.palm_pose_root(side, q))[:3, 3]
        palm = _frame_position(humanoid_plant, context, f"{side}_palm")
        assert np.linalg.norm(palm - expected) < 0.005


def test_eye_forward_kinematics_and_optical_axis(humanoid_plant):
    rng = np.random.default_rng(2)
    context = humanoid_plant.CreateDefaultContext()
    for _ in range(10):
        q = rng.uniform(-0.4, 0.4, 5)
        _set_angles(humanoid_plant, context,
                    [*HEAD_JOINTS, "right_eye_pan"], q)
        expected = ik.X_WORLD_ROOT @ ik.eye_pose_root("right", q)
        pose = humanoid_plant.GetFrameByName(
            "right_eye_camera").CalcPoseInWorld(context).GetAsMatrix4()
        assert np.linalg.norm(pose[:3, 3] - expected[:3, 3]) < 0.005
        assert pose[:3, 2] @ expected[:3, 2] > np.cos(np.deg2rad(0.1))


def test_optical_axis_looks_forward_at_zero(humanoid_plant):
    """The camera frame at q = 0: z forward (world +x), x to the robot's
    right (world -y), y down."""
    context = humanoid_plant.CreateDefaultContext()
    rotation = humanoid_plant.GetFrameByName(
        "right_eye_camera").CalcPoseInWorld(context).rotation().matrix()
    np.testing.assert_allclose(rotation[:, 2], [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(rotation[:, 0], [0, -1, 0], atol=1e-6)
    np.testing.assert_allclose(rotation[:, 1], [0, 0, -1], atol=1e-6)
