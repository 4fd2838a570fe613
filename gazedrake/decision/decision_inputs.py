"""``DecisionInputs``: what the arbiter hands a gaze strategy at each
decision. A plain dataclass beside the arbiter's system, so that the
strategies (and the names a scenario reads from their registry) do not
import the Drake system."""

import dataclasses as dc

import numpy as np

from gazedrake.messages import GazeState
from gazedrake.perception.memory.beliefs import BeliefSet


@dc.dataclass(frozen=True)
class DecisionInputs:
    """What a strategy may look at."""

    time: float
    decision_count: int
    beliefs: BeliefSet
    arms: dict
    """Side -> the arm's ``ArmOutlook`` (its next decision)."""

    gaze: GazeState
    eye_position: np.ndarray
    """The right eye's position at the fixation just read."""

    spawn_unseen: dict
    """Side -> (K,) objects expected to have appeared since each of that
    side's spawn cells was last in view: the robot knows the task's rule
    (the initial objects, one every spawn period, one after each of its
    placements)."""

    last_visited: int = -1
    """The loop key of the last decided fixation (``ArbiterState``)."""
