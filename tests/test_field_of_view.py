"""Tests of the field-of-view geometry used for peripheral vision."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gazedrake.perception.detection.field_of_view import camera_axes, horizontal_fov_deg, in_field_of_view

EYE = np.array([0.063, -0.034, 0.341])
FOV_Y, ASPECT = 50.0, 320 / 240
TABLE_POINTS = np.array([[0.3, -0.3, 0.02], [0.45, 0.0, 0.02], [0.6, 0.3, 0.02], [0.35, 0.2, 0.0]])


def _level(azimuth_deg=0.0, elevation_deg=0.0, distance=0.5):
    """A point at the given azimuth (left positive) and elevation from the eye."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    return EYE + distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def test_horizontal_fov_of_the_icub_camera():
    assert horizontal_fov_deg(FOV_Y, ASPECT) == pytest.approx(63.7, abs=0.05)


def test_a_point_at_the_fixation_is_in_view():
    for fixation in TABLE_POINTS:
        assert in_field_of_view(EYE, fixation, fixation, FOV_Y, ASPECT).tolist() == [True]


def test_horizontal_edge_at_half_the_horizontal_fov():
    ahead = _level()
    points = np.array([_level(30.0), _level(-30.0), _level(40.0), _level(-40.0)])
    assert in_field_of_view(EYE, ahead, points, FOV_Y, ASPECT).tolist() == [True, True, False, False]


def test_vertical_edge_at_half_the_vertical_fov():
    ahead = _level()
    points = np.array([_level(0.0, 24.0), _level(0.0, -24.0), _level(0.0, 26.0), _level(0.0, -26.0)])
    assert in_field_of_view(EYE, ahead, points, FOV_Y, ASPECT).tolist() == [True, True, False, False]


def test_a_sphere_is_wholly_in_view_when_its_angular_radius_fits_inside_the_edge():
    """A 2 cm sphere 0.5 m away subtends asin(0.04) = 2.29 deg: centred 22.5 deg up (or down) it
    ends at 24.79 deg, inside the 25 deg edge; at 23 deg it crosses it, though its centre is in view."""
    ahead = _level()
    points = np.array([_level(0.0, 22.5), _level(0.0, -22.5), _level(0.0, 23.0), _level(0.0, -23.0)])
    assert in_field_of_view(EYE, ahead, points, FOV_Y, ASPECT).tolist() == [True] * 4
    assert in_field_of_view(EYE, ahead, points, FOV_Y, ASPECT, radius=0.02).tolist() == [True, True, False, False]


def test_the_vertical_limit_is_narrower_than_the_horizontal_one():
    ahead = _level()
    side, up = _level(28.0), _level(0.0, 28.0)
    assert in_field_of_view(EYE, ahead, np.array([side, up]), FOV_Y, ASPECT).tolist() == [True, False]


def test_points_behind_the_eye_are_not_in_view():
    ahead = _level()
    behind = 2 * EYE - ahead
    assert not in_field_of_view(EYE, ahead, behind, FOV_Y, ASPECT)[0]


def test_far_side_of_the_table_is_out_of_view_of_a_fixation_on_the_other_side():
    right, left = np.array([0.3, -0.3, 0.02]), np.array([0.3, 0.35, 0.02])
    assert not in_field_of_view(EYE, right, left, FOV_Y, ASPECT)[0]


def test_camera_has_no_roll_and_is_orthonormal():
    axes = camera_axes(EYE, TABLE_POINTS)
    np.testing.assert_allclose(axes @ np.swapaxes(axes, 1, 2), np.broadcast_to(np.eye(3), axes.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(axes), 1.0)
    np.testing.assert_allclose(axes[:, 0, 2], 0.0, atol=1e-15)  # image x is horizontal
    assert np.all(axes[:, 1, 2] < 0)  # image y points down
    ahead = camera_axes(EYE, _level())[0]
    np.testing.assert_allclose(ahead[0], [0.0, -1.0, 0.0], atol=1e-12)  # image x to the robot's right


def test_vertical_gaze_uses_the_fallback_and_eye_at_fixation_raises():
    below = EYE - np.array([0.0, 0.0, 0.3])
    axes = camera_axes(EYE, below)[0]
    np.testing.assert_allclose(axes[0], [0.0, -1.0, 0.0])
    assert in_field_of_view(EYE, below, below, FOV_Y, ASPECT)[0]
    with pytest.raises(ValueError):
        in_field_of_view(EYE, EYE, TABLE_POINTS, FOV_Y, ASPECT)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(0.2, 0.8), st.floats(-0.5, 0.5)), min_size=1, max_size=6))
def test_many_fixations_agree_with_one_at_a_time(xy):
    fixations = np.column_stack([np.array(xy), np.zeros(len(xy))])
    many = in_field_of_view(EYE, fixations, TABLE_POINTS, FOV_Y, ASPECT)
    assert many.shape == (len(xy), len(TABLE_POINTS))
    for row, fixation in zip(many, fixations):
        np.testing.assert_array_equal(row, in_field_of_view(EYE, fixation, TABLE_POINTS, FOV_Y, ASPECT))


def test_a_wider_field_of_view_sees_a_superset():
    fixations = np.array([[0.4, -0.2, 0.0], [0.5, 0.2, 0.0]])
    grid = np.stack(np.meshgrid(np.linspace(0.2, 0.8, 13), np.linspace(-0.6, 0.6, 13), [0.02]), -1).reshape(-1, 3)
    narrow = in_field_of_view(EYE, fixations, grid, 30.0, ASPECT)
    wide = in_field_of_view(EYE, fixations, grid, FOV_Y, ASPECT)
    assert np.all(wide | ~narrow) and wide.sum() > narrow.sum()
