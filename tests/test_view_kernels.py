"""The compiled field-of-view test against the numpy expressions it replaced.

Camera frames agree within a relative 1e-12. A point's answer is the
numpy one but on the very border of the view, where a sum one rounding off
may fall either way: the compiled answer lies between the numpy test's
with the view narrowed and widened by ``SLACK``."""

import numpy as np
import pytest

from gazedrake.perception.detection.field_of_view import camera_axes, in_field_of_view

FOV_Y, ASPECT = 50.0, 320 / 240

SLACK = 1e-12
"""Rounding slack (m) of a camera coordinate of a point within metres."""


def reference_camera_axes(eye, fixations):
    """The numpy camera frame of ``field_of_view`` before it was compiled."""
    forward = np.atleast_2d(np.asarray(fixations, dtype=float)) - eye
    length = np.linalg.norm(forward, axis=1, keepdims=True)
    z = forward / length
    right = np.column_stack([z[:, 1], -z[:, 0], np.zeros(len(z))])
    right_length = np.hypot(z[:, 0], z[:, 1])[:, None]
    vertical = right_length[:, 0] <= 1e-9
    right[vertical] = [0.0, -1.0, 0.0]
    right_length[vertical] = 1.0
    x = right / right_length
    y = np.column_stack([-z[:, 2] * x[:, 1], z[:, 2] * x[:, 0], z[:, 0] * x[:, 1] - z[:, 1] * x[:, 0]])
    return np.stack([x, y, z], axis=1)


def reference_in_field_of_view(eye, fixations, points, fov_y_deg, aspect, radius=0.0, slack=0.0):
    """The numpy field-of-view test before it was compiled, (C, N); with
    each bound widened by ``slack`` (m; negative: narrowed)."""
    axes = reference_camera_axes(eye, fixations)
    x, y, z = np.einsum("cij,nj->icn", axes, np.atleast_2d(points) - eye)
    tan_y = np.tan(np.radians(fov_y_deg) / 2.0)
    tan_x = aspect * tan_y
    inside = (z > -slack) & (np.abs(x) <= tan_x * z + slack) & (np.abs(y) <= tan_y * z + slack)
    if radius > 0.0:
        inside &= ((np.abs(x) <= tan_x * z - radius * np.hypot(1.0, tan_x) + slack)
                   & (np.abs(y) <= tan_y * z - radius * np.hypot(1.0, tan_y) + slack))
    return inside


def _scene(rng, n_fixations, n_points):
    """An eye, fixations (one straight down when there are several) and
    points half of them on the image border of the first fixation, where a
    rounding difference in the camera coordinates flips the answer."""
    eye = rng.normal(0.0, 0.3, 3)
    fixations = eye + rng.normal(0.0, 0.5, (n_fixations, 3))
    if n_fixations > 1:
        fixations[1, :2] = eye[:2]
    axes = reference_camera_axes(eye, fixations)[0]
    tan_y = np.tan(np.radians(FOV_Y) / 2.0)
    depth = rng.uniform(0.1, 1.0, n_points)
    camera = np.column_stack([rng.choice([-1.0, 1.0], n_points) * ASPECT * tan_y * depth,
                              rng.uniform(-1.0, 1.0, n_points) * tan_y * depth, depth])
    camera[::2, :2] = camera[::2, ::-1][:, 1:] * [ASPECT, 1.0 / ASPECT]  # some on the vertical border
    border = eye + camera @ axes
    scattered = eye + rng.normal(0.0, 0.6, (n_points, 3))
    return eye, fixations, np.vstack([border, scattered])


@pytest.mark.parametrize("seed", range(40))
@pytest.mark.parametrize("radius", [0.0, 0.02])
def test_in_field_of_view_is_the_numpy_test(seed, radius):
    rng = np.random.default_rng(seed)
    eye, fixations, points = _scene(rng, int(rng.integers(1, 12)), int(rng.integers(1, 80)))
    surely = reference_in_field_of_view(eye, fixations, points, FOV_Y, ASPECT, radius, -SLACK)
    maybe = reference_in_field_of_view(eye, fixations, points, FOV_Y, ASPECT, radius, SLACK)
    for got, inner, outer in ((in_field_of_view(eye, fixations, points, FOV_Y, ASPECT, radius), surely, maybe),
                              (in_field_of_view(eye, fixations[0], points, FOV_Y, ASPECT, radius), surely[0],
                               maybe[0])):
        assert got.shape == inner.shape
        assert np.all(got[inner]) and not np.any(got[~outer])


@pytest.mark.parametrize("seed", range(10))
def test_points_just_off_the_border_are_judged_as_numpy_judges_them(seed):
    """Points 10 slacks inside or outside the left and right borders of
    the first fixation's view: beyond any rounding, so the answer is the
    numpy one exactly."""
    rng = np.random.default_rng(seed)
    eye, fixations, _ = _scene(rng, 3, 1)
    axes = reference_camera_axes(eye, fixations)[0]
    tan_x = ASPECT * np.tan(np.radians(FOV_Y) / 2.0)
    depth = rng.uniform(0.1, 1.0, 200)
    offset = rng.choice([-10.0, 10.0], 200) * SLACK
    camera = np.column_stack([rng.choice([-1.0, 1.0], 200) * (tan_x * depth + offset), np.zeros(200), depth])
    points = eye + camera @ axes
    expected = reference_in_field_of_view(eye, fixations[:1], points, FOV_Y, ASPECT)
    assert 0.3 < expected.mean() < 0.7
    np.testing.assert_array_equal(in_field_of_view(eye, fixations[:1], points, FOV_Y, ASPECT), expected)


def test_the_border_scene_puts_points_on_both_sides_of_the_border():
    """The test above can fail: its border points fall in and out of view by rounding."""
    rng = np.random.default_rng(0)
    eye, fixations, points = _scene(rng, 1, 400)
    seen = reference_in_field_of_view(eye, fixations, points[:400], FOV_Y, ASPECT)[0]
    assert 0.2 < seen.mean() < 0.8


@pytest.mark.parametrize("seed", range(20))
def test_camera_axes_are_the_numpy_frames(seed):
    rng = np.random.default_rng(seed)
    eye, fixations, _ = _scene(rng, int(rng.integers(1, 12)), 1)
    np.testing.assert_allclose(camera_axes(eye, fixations), reference_camera_axes(eye, fixations), rtol=1e-12,
                               atol=1e-15)


def test_a_fixation_at_the_eye_is_refused():
    eye = np.array([0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="coincides"):
        in_field_of_view(eye, np.array([[0.5, 0.0, 0.0], eye]), np.zeros((2, 3)), FOV_Y, ASPECT)
