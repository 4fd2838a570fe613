"""Compiled field-of-view test (``field_of_view.in_field_of_view``) over every (fixation, point) pair.

A decision tests the spawn cells of both sides and the entities against
every candidate fixation, and the arbiter the spawn cells against the
fixation just read: as numpy expressions some thirty calls on arrays of a
few dozen elements each, mostly the interpreter's dispatch. Here one loop
nest of plain float64 arithmetic (no fast-math flags) builds each
fixation's camera axes and tests every point; ``tests/test_view_kernels.py``
checks it against those expressions.
"""

from __future__ import annotations

import math

import numba

_COINCIDENT_LENGTH = 1e-12
"""Distance (m) from the eye at or below which a fixation has no direction."""

_VERTICAL_LENGTH = 1e-9
"""Horizontal length of a unit gaze direction at or below which the gaze
counts as straight up or down (image x falls back to the robot's right)."""


@numba.njit(cache=True)
def camera_axes(eye, fixations, axes):
    """Rows x, y, z of the camera frame of each fixation (C, 3) into ``axes`` (C, 3, 3);
    False when a fixation coincides with the eye (``axes`` then incomplete)."""
    for c in range(fixations.shape[0]):
        f0 = fixations[c, 0] - eye[0]
        f1 = fixations[c, 1] - eye[1]
        f2 = fixations[c, 2] - eye[2]
        length = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        if length <= _COINCIDENT_LENGTH:
            return False
        z0, z1, z2 = f0 / length, f1 / length, f2 / length
        right_length = math.hypot(z0, z1)
        if right_length <= _VERTICAL_LENGTH:
            x0, x1, x2 = 0.0, -1.0, 0.0
        else:
            x0, x1, x2 = z1 / right_length, -z0 / right_length, 0.0 / right_length
        axes[c, 0, 0], axes[c, 0, 1], axes[c, 0, 2] = x0, x1, x2
        axes[c, 1, 0], axes[c, 1, 1], axes[c, 1, 2] = -z2 * x1, z2 * x0, z0 * x1 - z1 * x0
        axes[c, 2, 0], axes[c, 2, 1], axes[c, 2, 2] = z0, z1, z2
    return True


@numba.njit(cache=True)
def in_view(eye, axes, points, tan_x, tan_y, margin_x, margin_y, inside):
    """Whether each point (N, 3) lies in the view of each camera frame ``axes``
    (C, 3, 3) into ``inside`` (C, N): in front of the camera (z > 0) with
    |x| <= tan_x z - margin_x and |y| <= tan_y z - margin_y in its camera
    coordinates. A margin of 0 leaves the bound as it is; a positive one
    only narrows it, so the test includes the one without margins."""
    for n in range(points.shape[0]):
        d0 = points[n, 0] - eye[0]
        d1 = points[n, 1] - eye[1]
        d2 = points[n, 2] - eye[2]
        for c in range(axes.shape[0]):
            x = axes[c, 0, 0] * d0 + axes[c, 0, 1] * d1 + axes[c, 0, 2] * d2
            y = axes[c, 1, 0] * d0 + axes[c, 1, 1] * d1 + axes[c, 1, 2] * d2
            z = axes[c, 2, 0] * d0 + axes[c, 2, 1] * d1 + axes[c, 2, 2] * d2
            inside[c, n] = z > 0.0 and abs(x) <= tan_x * z - margin_x and abs(y) <= tan_y * z - margin_y
