"""The compiled field-of-view test against the numpy expressions it replaced, bit for bit."""

import numpy as np
import pytest

from gazedrake.perception.detection.field_of_view import camera_axes, in_field_of_view

FOV_Y, ASPECT = 50.0, 320 / 240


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


def reference_in_field_of_view(eye, fixations, points, fov_y_deg, aspect, radius=0.0):
    """The numpy field-of-view test before it was compiled, (C, N)."""
    axes = reference_camera_axes(eye, fixations)
    x, y, z = np.einsum("cij,nj->icn", axes, np.atleast_2d(points) - eye)
    tan_y = np.tan(np.radians(fov_y_deg) / 2.0)
    tan_x = aspect * tan_y
    inside = (z > 0.0) & (np.abs(x) <= tan_x * z) & (np.abs(y) <= tan_y * z)
    if radius > 0.0:
        inside &= ((np.abs(x) <= tan_x * z - radius * np.hypot(1.0, tan_x))
                   & (np.abs(y) <= tan_y * z - radius * np.hypot(1.0, tan_y)))
    return inside


def _scene(rng, n_fixations, n_points):
    """An eye, fixations (one straight down when there are several) and
    points half of them on the image border of the first fixation, where a
    last-bit difference in the camera coordinates flips the answer."""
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
def test_in_field_of_view_is_the_numpy_test_bit_for_bit(seed, radius):
    rng = np.random.default_rng(seed)
    eye, fixations, points = _scene(rng, int(rng.integers(1, 12)), int(rng.integers(1, 80)))
    expected = reference_in_field_of_view(eye, fixations, points, FOV_Y, ASPECT, radius)
    assert np.array_equal(in_field_of_view(eye, fixations, points, FOV_Y, ASPECT, radius), expected)
    assert np.array_equal(in_field_of_view(eye, fixations[0], points, FOV_Y, ASPECT, radius), expected[0])


def test_the_border_scene_puts_points_on_both_sides_of_the_border():
    """The test above can fail: its border points fall in and out of view by rounding."""
    rng = np.random.default_rng(0)
    eye, fixations, points = _scene(rng, 1, 400)
    seen = reference_in_field_of_view(eye, fixations, points[:400], FOV_Y, ASPECT)[0]
    assert 0.2 < seen.mean() < 0.8


@pytest.mark.parametrize("seed", range(20))
def test_camera_axes_are_the_numpy_frames_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    eye, fixations, _ = _scene(rng, int(rng.integers(1, 12)), 1)
    assert camera_axes(eye, fixations).tobytes() == reference_camera_axes(eye, fixations).tobytes()


def test_a_fixation_at_the_eye_is_refused():
    eye = np.array([0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="coincides"):
        in_field_of_view(eye, np.array([[0.5, 0.0, 0.0], eye]), np.zeros((2, 3)), FOV_Y, ASPECT)
