"""When a grasp or a release succeeds: the task's two rules, in one place
(plain numpy).

- A grasp holds (the magnet) when the palm centre is within the grasp
  sensitivity of the object's centre in the table plane.
- A release places the object when the palm is over its container's
  footprint: within half the container's size of its centre on both
  table axes.

The world judges the true outcome of a grasp and a release by them
(``world/task.py``), an arm judges by them whether a move ended on its
target (``control/option_execution.py``), and the Q-MDP's
``qmdp.SuccessModel`` predicts them under the arm's reach error (with no
reach error, it is these rules).
"""

import numpy as np

from gazedrake.task_model import CONTAINER_SIZE

FOOTPRINT_HALF_SIZE = CONTAINER_SIZE[0] / 2
"""Half the side (m) of a container's square footprint."""


def planar_distances(palm, centres) -> np.ndarray:
    """Distances (m) in the table plane from the palm (2 or 3 coordinates)
    to each centre (..., 2 or 3)."""
    return np.linalg.norm(np.asarray(centres, float)[..., :2] - np.asarray(palm, float)[:2], axis=-1)


def grasp_holds(distance, sensitivity: float) -> bool:
    """Whether the magnet holds an object whose centre is ``distance`` (m,
    ``planar_distances``) from the palm centre: within the sensitivity,
    the boundary included."""
    return bool(distance <= sensitivity)


def over_footprint(palm, container_xy, half_size: float = FOOTPRINT_HALF_SIZE) -> bool:
    """Whether the palm is over the container's footprint (the boundary
    included): where a release places the object."""
    offset = np.abs(np.asarray(palm, float)[:2] - np.asarray(container_xy, float)[:2])
    return bool(np.all(offset <= half_size))
