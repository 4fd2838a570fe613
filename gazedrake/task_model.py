"""The task model of the paper, the bottom floor every layer builds on.

Table I's factored arm state (armPosition x handStatus x tableStatus, 16
states), Table II's options and their mean completion times, the names of
the two sides and how a right-side table point mirrors to the left, and how
entities are numbered. Plain Python and numpy: this module imports nothing
of gazedrake, so the world, perception, control and decision layers can all
share these types without importing each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class ArmPosition(IntEnum):
    """Where the hand is (Table I, armPosition)."""

    ON_OBJECT = 0
    ON_TABLE = 1
    ON_CONTAINER = 2
    OUTSIDE_TABLE = 3


class HandStatus(IntEnum):
    """Whether the hand holds an object (Table I, handStatus)."""

    GRASPING = 0
    EMPTY = 1


class TableStatus(IntEnum):
    """Whether an object still has to be placed (Table I, tableStatus)."""

    OBJECTS_ON_TABLE = 0
    EMPTY = 1


class Option(IntEnum):
    """The arm's options, in Table II order."""

    MOVE_TO_OBJECT = 0
    MOVE_TO_TABLE = 1
    MOVE_TO_CONTAINER = 2
    GRASP_OBJECT = 3
    RELEASE_OBJECT = 4


N_STATES = len(ArmPosition) * len(HandStatus) * len(TableStatus)
N_OPTIONS = len(Option)

#: Mean completion time of each option in seconds (Table II), indexed by Option.
OPTION_MEAN_DURATIONS = np.array([2.65, 2.95, 3.25, 2.87, 1.0])
OPTION_MEAN_DURATIONS.flags.writeable = False


@dataclass(frozen=True)
class ArmState:
    """One discrete state of Table I; ``index`` enumerates the 16 states."""

    arm_position: ArmPosition
    hand_status: HandStatus
    table_status: TableStatus

    def __post_init__(self) -> None:
        # Coerce plain ints so equal states compare and hash equal.
        object.__setattr__(self, "arm_position", ArmPosition(self.arm_position))
        object.__setattr__(self, "hand_status", HandStatus(self.hand_status))
        object.__setattr__(self, "table_status", TableStatus(self.table_status))

    @property
    def index(self) -> int:
        """Row of this state in a (16, 5) Q-table."""
        return (self.arm_position * len(HandStatus) + self.hand_status) * len(
            TableStatus
        ) + self.table_status

    @classmethod
    def from_index(cls, index: int) -> ArmState:
        """Inverse of :attr:`index`."""
        if not 0 <= index < N_STATES:
            raise ValueError(f"state index {index} outside [0, {N_STATES})")
        rest, table = divmod(int(index), len(TableStatus))
        arm, hand = divmod(rest, len(HandStatus))
        return cls(ArmPosition(arm), HandStatus(hand), TableStatus(table))

    @property
    def is_terminal(self) -> bool:
        """The task is done: nothing in the hand and nothing left to place."""
        return self.hand_status == HandStatus.EMPTY and self.table_status == TableStatus.EMPTY


ALL_STATES = tuple(ArmState.from_index(i) for i in range(N_STATES))
TERMINAL_MASK = np.array([s.is_terminal for s in ALL_STATES])
TERMINAL_MASK.flags.writeable = False


OPTION_NAMES = {Option.MOVE_TO_OBJECT: "moveToObject",
                Option.MOVE_TO_TABLE: "moveToTable",
                Option.MOVE_TO_CONTAINER: "moveToContainer",
                Option.GRASP_OBJECT: "graspObject",
                Option.RELEASE_OBJECT: "releaseObject"}
"""Each option's name in the paper (and in the trial log)."""


class ObjectStatus(IntEnum):
    """Where an object of the World's pool is (ground truth)."""

    INACTIVE = 0
    ON_TABLE = 1
    IN_HAND = 2
    PLACED = 3
    DROPPED = 4


SIDES = ("right", "left")
"""The two arms, and the halves of the table they serve, in this order
everywhere (ports, state tuples, the log)."""

SIDE_SIGN = {"right": 1.0, "left": -1.0}
"""Multiplies a right-side y coordinate to give the side's own."""

SIDE_Y_DIRECTION = {"right": -1.0, "left": 1.0}
"""The sign of y, relative to the table's centre line, of each side's half
(x forward, y left)."""


def side_xy(xy_right, side) -> np.ndarray:
    """A right-side table point mirrored to ``side``."""
    return np.array([xy_right[0], SIDE_SIGN[side] * xy_right[1]])


SPAWN_CELLS_PER_AXIS = 4
"""A spawn region is tiled by 4 x 4 equal cells (2 x 3 cm at the paper's
8 x 12 cm region): fine enough that the share of a region a view holds is
counted in steps of 1/16, coarse enough to cost little per decision."""


def spawn_cells(spawn_x, spawn_y, side, height) -> np.ndarray:
    """Centres (16, 3) of the equal cells tiling ``side``'s spawn region
    (``spawn_x``, ``spawn_y``: the right side's bounds) at ``height``."""
    def centres(bounds):
        edges = np.linspace(*bounds, SPAWN_CELLS_PER_AXIS + 1)
        return (edges[:-1] + edges[1:]) / 2
    return np.array([[*side_xy([x, y], side), height] for x in centres(spawn_x) for y in centres(spawn_y)])


CONTAINER_SIZE = (0.10, 0.10, 0.03)
"""The containers' outer size (m): the paper's 10 x 10 x 3 cm open boxes.
A release places the object over the 10 x 10 cm footprint
(``arm_model.outcomes``); the scene draws the boxes at this size."""

CONTAINER_BOUNDING_RADIUS = 0.5 * math.hypot(*CONTAINER_SIZE)
"""Radius (m) of the sphere about a container's centre that holds its box
(7.2 cm): a view that holds this sphere holds the container whole."""

CONTAINER_ENTITY_IDS = {side: i for i, side in enumerate(SIDES)}
"""Entity id of each side's container: the containers come first."""

OBJECT_ENTITY_START = len(SIDES)
"""Entity id of the object in pool slot 0 (2 + k for slot k)."""
