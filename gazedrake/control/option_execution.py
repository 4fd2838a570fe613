"""How one option of Table II is carried out (plain numpy).

An option takes a 3-D palm goal, lasts a random time around its Table II
mean, and ends with the palm at the goal plus the controller's reach error.
Reaching options succeed when the palm ends on the true target
(``reach_outcome``; the paper: "all options can fail if the offset between
the centre of the hand and the desired final position is greater than some
threshold", and armPosition is onObject iff the hand is within it of the
object), by the rules a grasp and a release there would be judged by
(``arm_model.outcomes``); graspObject and releaseObject get their outcome
from the world's magnet.
"""

import dataclasses as dc

import numpy as np

from gazedrake.arm_model.outcomes import FOOTPRINT_HALF_SIZE, grasp_holds, over_footprint, planar_distances
from gazedrake.task_model import SIDE_SIGN, ArmPosition, ArmState, HandStatus, Option, side_xy

TARGETED_OPTIONS = (Option.MOVE_TO_OBJECT, Option.GRASP_OBJECT,
                    Option.MOVE_TO_CONTAINER)
"""Options whose goal is the current estimate of a target entity; they
re-target when that estimate moves."""


@dc.dataclass(frozen=True)
class OptionGeometry:
    """The heights and places that turn a target estimate into a palm
    goal (from the Scenario's arms, workspace and table)."""

    table_height: float
    hover_offset_right: tuple
    """Palm offset from the object after moveToObject, right side."""
    grasp_height: float
    release_height: float
    rest_xy_right: tuple
    release_offset_right: tuple = (0.0, 0.0)
    """Palm offset in the table plane from the container's estimate after
    moveToContainer, right side."""


def draw_duration(mean: float, spread: float, rng) -> float:
    """``mean`` times a log-normal factor of unit mean and sigma ``spread``,
    so that durations are positive and average to the Table II mean."""
    return float(mean * np.exp(spread * rng.standard_normal()
                               - spread**2 / 2))


def draw_reach_error(std: float, rng) -> np.ndarray:
    """The controller's final palm error in the table plane (m)."""
    return np.array([*rng.normal(0.0, std, 2), 0.0]) if std > 0 else \
        np.zeros(3)


def palm_goal(option, target_position, palm_now, side,
              geometry: OptionGeometry) -> np.ndarray:
    """The palm goal of ``option`` given the target's estimated centre
    (``None`` for options without a target)."""
    release_z = geometry.table_height + geometry.release_height
    if option == Option.MOVE_TO_OBJECT:
        offset = np.array(geometry.hover_offset_right)
        offset[1] *= SIDE_SIGN[side]
        return target_position + offset
    if option == Option.GRASP_OBJECT:
        return target_position + [0.0, 0.0, geometry.grasp_height]
    if option == Option.MOVE_TO_CONTAINER:
        return np.array([*(target_position[:2] + side_xy(geometry.release_offset_right, side)), release_z])
    if option == Option.MOVE_TO_TABLE:
        return np.array([*side_xy(geometry.rest_xy_right, side), release_z])
    return np.asarray(palm_now, float).copy()  # releaseObject: stay


def reach_outcome(option, palm, goal, truth_xy, side, sensitivity,
                  geometry: OptionGeometry) -> bool:
    """Whether a move that left the palm at ``palm`` (3,) ended on its
    target, judged with the truth ``truth_xy`` (None: the target is gone).

    moveToObject: the palm, less the hover offset, where a grasp of the
    true object would hold. moveToContainer: the palm over the true
    container's footprint (where a release places the object).
    moveToTable: within ``sensitivity`` of its goal, the rest point, which
    the arm knows exactly.
    """
    palm = np.asarray(palm, float)
    if option == Option.MOVE_TO_TABLE:
        return bool(np.linalg.norm(palm[:2] - np.asarray(goal)[:2])
                    <= sensitivity)
    if truth_xy is None:
        return False
    if option == Option.MOVE_TO_OBJECT:
        offset = np.array(geometry.hover_offset_right[:2])
        offset[1] *= SIDE_SIGN[side]
        return grasp_holds(planar_distances(palm[:2] - offset, truth_xy), sensitivity)
    if option == Option.MOVE_TO_CONTAINER:
        return over_footprint(palm, truth_xy)
    raise ValueError(f"{option} is not a move")


def missed_region(option, palm, side, sensitivity, geometry: OptionGeometry) -> tuple:
    """(centre (2,), half width, square) of the region where the target of
    a move that left the palm at ``palm`` would have had to be for the
    move to end on it (``reach_outcome``'s rule): what a failed move,
    whose goal was reached, rules out."""
    palm = np.asarray(palm, float)
    if option == Option.MOVE_TO_OBJECT:
        offset = np.array(geometry.hover_offset_right[:2])
        offset[1] *= SIDE_SIGN[side]
        return palm[:2] - offset, float(sensitivity), False
    if option == Option.MOVE_TO_CONTAINER:
        return palm[:2], float(FOOTPRINT_HALF_SIZE), True
    raise ValueError(f"{option} is not a move to a target")


def state_after_move(option, state: ArmState, success: bool) -> ArmState:
    """Table I state after a reaching option (moves and graspObject's
    approach) ends; a failed reach leaves the hand somewhere on the table."""
    reached = {Option.MOVE_TO_OBJECT: ArmPosition.ON_OBJECT,
               Option.MOVE_TO_CONTAINER: ArmPosition.ON_CONTAINER,
               Option.MOVE_TO_TABLE: ArmPosition.ON_TABLE}
    position = reached[option] if success else ArmPosition.ON_TABLE
    return dc.replace(state, arm_position=position)


def state_after_grasp(state: ArmState, held: bool) -> ArmState:
    if held:
        return dc.replace(state, hand_status=HandStatus.GRASPING)
    return dc.replace(state, arm_position=ArmPosition.ON_TABLE)


def state_after_release(state: ArmState) -> ArmState:
    return dc.replace(state, hand_status=HandStatus.EMPTY)
