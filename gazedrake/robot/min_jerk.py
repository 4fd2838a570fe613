"""Minimum-jerk point-to-point profiles (Flash and Hogan), as the iCub
gaze and Cartesian controllers follow."""

import numpy as np


def min_jerk_fraction(elapsed, duration):
    """Fraction of the way travelled after ``elapsed`` of ``duration``:
    10 s^3 - 15 s^4 + 6 s^5 with s clipped to [0, 1]. Broadcasts."""
    s = np.clip(np.asarray(elapsed, float) / np.asarray(duration, float),
                0.0, 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


def min_jerk(start, goal, elapsed, duration):
    """Position on the min-jerk path from ``start`` to ``goal``; ``duration``
    may be one value or one per coordinate."""
    start = np.asarray(start, float)
    return start + (np.asarray(goal, float) - start) * min_jerk_fraction(
        elapsed, duration)
