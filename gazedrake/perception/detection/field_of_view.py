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

import functools

import numpy as np

from gazedrake.perception.detection import view_kernels


def horizontal_fov_deg(fov_y_deg: float, aspect: float) -> float:
    """Horizontal field of view (deg) of a camera with square pixels."""
    half = np.arctan(aspect * np.tan(np.radians(fov_y_deg) / 2.0))
    return float(np.degrees(2.0 * half))


def camera_axes(eye_position: np.ndarray, fixations: np.ndarray) -> np.ndarray:
    """Rows x, y, z of the camera frame for each fixation, shape (C, 3, 3).

    ``fixations`` (C, 3) or (3,); every fixation must differ from the eye.
    A gaze straight up or down, where "horizontal" is undefined, takes the
    robot's right (the image x of a forward gaze) as image x.
    """
    eye = np.ascontiguousarray(eye_position, dtype=float).reshape(3)
    fixations = np.ascontiguousarray(np.atleast_2d(np.asarray(fixations, dtype=float)))
    axes = np.empty((fixations.shape[0], 3, 3))
    if not view_kernels.camera_axes(eye, fixations, axes):
        raise ValueError("a fixation point coincides with the eye")
    return axes


@functools.lru_cache(maxsize=16)
def _view_bounds(fov_y_deg: float, aspect: float, radius: float) -> tuple[float, float, float, float]:
    """tan(hfov / 2), tan(vfov / 2) and the margins radius * hypot(1, tan) by
    which a sphere's centre keeps inside the horizontal and vertical bounds
    when the sphere is wholly in view (0 without a radius)."""
    if not 0.0 < fov_y_deg < 180.0 or aspect <= 0.0:
        raise ValueError("need 0 < fov_y_deg < 180 and aspect > 0")
    tan_y = np.tan(np.radians(fov_y_deg) / 2.0)
    tan_x = aspect * tan_y
    if radius > 0.0:
        return float(tan_x), float(tan_y), float(radius * np.hypot(1.0, tan_x)), float(radius * np.hypot(1.0, tan_y))
    return float(tan_x), float(tan_y), 0.0, 0.0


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
    One compiled loop over the pairs (``view_kernels.in_view``).
    """
    tan_x, tan_y, margin_x, margin_y = _view_bounds(fov_y_deg, aspect, radius)
    single = np.ndim(fixation) == 1
    eye = np.ascontiguousarray(eye_position, dtype=float).reshape(3)
    axes = camera_axes(eye, fixation)
    points = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
    inside = np.empty((axes.shape[0], points.shape[0]), dtype=bool)
    view_kernels.in_view(eye, axes, points, tan_x, tan_y, margin_x, margin_y, inside)
    return inside[0] if single else inside
