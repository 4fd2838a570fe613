"""Which points a fixation sees: the camera's field of view as plain geometry.

The gaze strategies need to know, for every candidate fixation, which entities
would fall inside the image (the paper's peripheral vision, §III: "any entity
appearing inside the field of view will be detected and updated"). This is the
pinhole test of the eye camera without rendering or occlusion.

Camera frame of a fixation: z points from the eye at the fixation point, x is
horizontal and points to the image's right, y = z × x points down the image.
The head has no roll, so x stays in the horizontal plane. A point is in view
when it lies in front of the camera (z > 0) and its direction projects inside
the image: |x / z| <= tan(hfov / 2) and |y / z| <= tan(vfov / 2), with
tan(hfov / 2) = aspect * tan(vfov / 2) for square pixels (320 x 240 at a 50 deg
vertical field of view gives about 63.7 deg horizontally).

World frame: x forward, y left, z up.
"""

from __future__ import annotations

import numpy as np

_FALLBACK_RIGHT = np.array([0.0, -1.0, 0.0])
"""Image x for a gaze straight up or down, where "horizontal" is undefined:
the robot's right, the image x of a forward gaze."""


def horizontal_fov_deg(fov_y_deg: float, aspect: float) -> float:
    """Horizontal field of view (deg) of a camera with square pixels."""
    half = np.arctan(aspect * np.tan(np.radians(fov_y_deg) / 2.0))
    return float(np.degrees(2.0 * half))


def camera_axes(eye_position: np.ndarray, fixations: np.ndarray) -> np.ndarray:
    """Rows x, y, z of the camera frame for each fixation, shape (C, 3, 3).

    ``fixations`` (C, 3) or (3,); every fixation must differ from the eye.
    """
    eye = np.asarray(eye_position, dtype=float).reshape(3)
    forward = np.atleast_2d(np.asarray(fixations, dtype=float)) - eye
    length = np.linalg.norm(forward, axis=1, keepdims=True)
    if np.any(length <= 1e-12):
        raise ValueError("a fixation point coincides with the eye")
    z = forward / length
    right = np.column_stack([z[:, 1], -z[:, 0], np.zeros(len(z))])  # z x up
    right_length = np.hypot(z[:, 0], z[:, 1])[:, None]
    vertical = right_length[:, 0] <= 1e-9
    right[vertical] = _FALLBACK_RIGHT
    right_length[vertical] = 1.0
    x = right / right_length
    y = np.column_stack([-z[:, 2] * x[:, 1], z[:, 2] * x[:, 0], z[:, 0] * x[:, 1] - z[:, 1] * x[:, 0]])  # z x x
    return np.stack([x, y, z], axis=1)


def in_field_of_view(
    eye_position: np.ndarray,
    fixation: np.ndarray,
    points: np.ndarray,
    fov_y_deg: float,
    aspect: float,
    radius: float = 0.0,
) -> np.ndarray:
    """Whether each point is inside the image when fixating ``fixation``.

    ``fixation`` (3,) gives a result (N,); ``fixation`` (C, 3) gives (C, N).
    ``points`` (N, 3) or (3,). Points on the image border count as in view.
    With ``radius`` > 0, whether a sphere of that radius about each point
    lies wholly inside the view (its centre at least ``radius`` from each
    side plane of the view's pyramid): an object there is seen whole.
    """
    if not 0.0 < fov_y_deg < 180.0 or aspect <= 0.0:
        raise ValueError("need 0 < fov_y_deg < 180 and aspect > 0")
    single = np.ndim(fixation) == 1
    eye = np.asarray(eye_position, dtype=float).reshape(3)
    axes = camera_axes(eye, fixation)
    directions = np.atleast_2d(np.asarray(points, dtype=float)) - eye
    x, y, z = np.einsum("cij,nj->icn", axes, directions)
    tan_y = np.tan(np.radians(fov_y_deg) / 2.0)
    tan_x = aspect * tan_y
    inside = (z > 0.0) & (np.abs(x) <= tan_x * z) & (np.abs(y) <= tan_y * z)
    if radius > 0.0:
        inside &= ((np.abs(x) <= tan_x * z - radius * np.hypot(1.0, tan_x))
                   & (np.abs(y) <= tan_y * z - radius * np.hypot(1.0, tan_y)))
    return inside[0] if single else inside
