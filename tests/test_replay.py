"""The replay: beliefs hidden until first seen, a compacted static HTML
that shows the same frames, and a first view framed on the robot and the
table from a seat across it."""

import base64
import re

import msgpack
import numpy as np
import pytest
from conftest import deterministic_scenario
from pydrake.geometry import Meshcat
from pydrake.multibody.tree import BodyIndex

from gazedrake.replay import CompactReplayHtml, _drop_repeated, seated_opposite_view
from gazedrake.trial import RunTrial
from gazedrake.world.scene import table_bounds

_BLOB = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)')


def _animation(html):
    for encoded in _BLOB.findall(html):
        command = msgpack.unpackb(base64.b64decode(encoded), raw=False,
                                  strict_map_key=False)
        if isinstance(command, dict) and command.get("type") == \
                "set_animation":
            return command
    raise AssertionError("no animation in the replay")


def _value_at(keys, frame):
    """What a viewer shows at ``frame`` (linear between keys; before the
    first key, the first key's value)."""
    before = [k for k in keys if k["time"] <= frame]
    after = [k for k in keys if k["time"] >= frame]
    if not before:
        return keys[0]["value"]
    if not after:
        return before[-1]["value"]
    a, b = before[-1], after[0]
    if a["time"] == b["time"] or isinstance(a["value"], bool):
        return a["value"]
    w = (frame - a["time"]) / (b["time"] - a["time"])
    return [x + w * (y - x) for x, y in zip(a["value"], b["value"])]


def test_dropping_repeated_keys_keeps_every_frame():
    values = [[0.0], [0.0], [0.0], [1.0], [1.0], [2.0], [2.0], [2.0]]
    keys = [{"time": t, "value": v} for t, v in enumerate(values)]
    kept = _drop_repeated(keys)
    assert len(kept) < len(keys)
    for frame in range(len(keys)):
        assert _value_at(kept, frame) == pytest.approx(values[frame])


@pytest.fixture(scope="module")
def replay_html():
    meshcat = Meshcat()
    RunTrial(deterministic_scenario(seconds_per_trial=8.0), meshcat=meshcat)
    return meshcat.StaticHtml()


def test_beliefs_are_hidden_until_first_seen(replay_html):
    animation = _animation(replay_html)
    beliefs = [a for a in animation["animations"]
               if a["path"].startswith("/beliefs/")]
    assert len(beliefs) == 82    # 2 containers + the pool of 80
    for belief in beliefs:
        visible = next(t for t in belief["clip"]["tracks"]
                       if t["name"] == ".visible")
        assert _value_at(visible["keys"], 0) is False, belief["path"]
    seen = [b for b in beliefs if any(
        k["value"] for t in b["clip"]["tracks"] if t["name"] == ".visible"
        for k in t["keys"])]
    assert 0 < len(seen) < len(beliefs)


def test_compacted_replay_is_smaller_and_shows_the_same_frames(replay_html):
    compact = CompactReplayHtml(replay_html)
    animation_size = [max(len(b) for b in _BLOB.findall(html))
                      for html in (replay_html, compact)]
    assert animation_size[1] < 0.4 * animation_size[0]
    before, after = _animation(replay_html), _animation(compact)
    for old, new in zip(before["animations"], after["animations"]):
        assert old["path"] == new["path"]
        for old_track, new_track in zip(old["clip"]["tracks"],
                                        new["clip"]["tracks"]):
            for key in old_track["keys"][::7]:
                assert _value_at(new_track["keys"], key["time"]) == \
                    pytest.approx(key["value"], abs=1e-6)


def _commands(html):
    for encoded in _BLOB.findall(html):
        command = msgpack.unpackb(base64.b64decode(encoded), raw=False, strict_map_key=False)
        if isinstance(command, dict):
            yield command


def _opening_view(html):
    """(camera, target) in the world frame and the vertical field of view
    (degrees) the replay opens on. Meshcat's scene is y up: a world point
    (x, y, z) is (x, z, -y) there."""
    view = {}
    for command in _commands(html):
        path = command.get("path")
        if command["type"] == "set_object" and path == "/Cameras/default/rotated":
            view["fov"] = command["object"]["object"]["fov"]
        elif command["type"] == "set_property" and path == "/Cameras/default/rotated/<object>" \
                and command["property"] == "position":
            view["camera"] = command["value"]
        elif command["type"] == "set_target":
            view["target"] = command["value"]
    assert set(view) == {"fov", "camera", "target"}, f"the replay sets only {sorted(view)}"
    camera, target = (np.array([x, -z, y]) for x, y, z in (view["camera"], view["target"]))
    return camera, target, view["fov"]


def _in_view(points, camera, target, fov_deg, aspect):
    """Normalised image coordinates (N, 2), -1 to 1 across the view, of
    world points seen by a camera at ``camera`` looking at ``target``
    with world z up."""
    forward = (target - camera) / np.linalg.norm(target - camera)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    offsets = points - camera
    depth = offsets @ forward
    assert np.all(depth > 0), "a point is behind the camera"
    half_height = np.tan(np.radians(fov_deg) / 2)
    return np.column_stack([offsets @ right / depth / (half_height * aspect), offsets @ up / depth / half_height])


def _robot_and_table(humanoid_plant, scenario):
    """The robot's body origins in its default posture (arms hanging, head
    level) and the corners of the table top."""
    context = humanoid_plant.CreateDefaultContext()
    robot = [humanoid_plant.EvalBodyPoseInWorld(context, humanoid_plant.get_body(BodyIndex(i))).translation()
             for i in range(humanoid_plant.num_bodies())]
    (x0, x1), (y0, y1) = table_bounds(scenario)
    table = [[x, y, scenario.table.top_height] for x in (x0, x1) for y in (y0, y1)]
    return np.array(robot + table)


def test_the_replay_opens_on_the_robot_and_the_table_from_a_seat_across_it(replay_html, humanoid_plant):
    """In the saved (compacted) replay: the camera is where the eyes of a
    person seated opposite the robot are, and in a window of 4:3 or 16:9
    the robot and the whole table are in view and fill most of its
    height."""
    scenario = deterministic_scenario()
    camera, target, fov = _opening_view(CompactReplayHtml(replay_html))
    far_edge = table_bounds(scenario)[0, 1]
    assert 0.3 < camera[0] - far_edge < 0.8      # across the table, seated at it
    assert camera[1] == pytest.approx(scenario.table.centre_xy[1])
    assert 0.3 < camera[2] - scenario.table.top_height < 0.5     # a seated person's eye height
    points = _robot_and_table(humanoid_plant, scenario)
    for aspect in (4 / 3, 16 / 9):
        seen = _in_view(points, camera, target, fov, aspect)
        assert np.all(np.abs(seen) < 1.0), f"out of a {aspect:.2f} view: {points[np.abs(seen).max(axis=1) >= 1]}"
        assert np.ptp(seen[:, 1]) > 1.2, "the robot and the table fill less than 60% of the view's height"


@pytest.mark.parametrize("centre_xy, top_height", [([0.3, 0.05], 0.03), ([0.25, -0.05], -0.05)])
def test_the_seat_follows_the_table(centre_xy, top_height):
    camera, target = seated_opposite_view(centre_xy, top_height)
    default_camera, default_target = seated_opposite_view([0.27, 0.0], 0.0)
    shift = np.array([centre_xy[0] - 0.27, centre_xy[1], top_height])
    np.testing.assert_allclose(camera - default_camera, shift, atol=1e-12)
    np.testing.assert_allclose(target - default_target, shift, atol=1e-12)
