"""SDF text of the table, the containers and the objects (primitive shapes).

Sizes follow the paper: objects are 4 cm spheres, containers open boxes of
10 x 10 x 3 cm (``task_model.CONTAINER_SIZE``, which the release rule
reads too). ``python scripts/make_models.py`` writes these into
``models/``; the scene loads the files from there.
"""

from gazedrake.task_model import CONTAINER_SIZE

OBJECT_RADIUS = 0.02
CONTAINER_WALL = 0.005
TABLE_SIZE = (0.34, 0.70, 0.03)

OBJECT_COLOR = "0.85 0.15 0.1 1"
CONTAINER_COLOR = "0.15 0.35 0.8 1"
TABLE_COLOR = "0.6 0.45 0.3 1"

_INERTIAL = ("<inertial><mass>0.1</mass><inertia><ixx>1e-4</ixx><iyy>1e-4"
             "</iyy><izz>1e-4</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>"
             "</inertia></inertial>")


def _visual(name, pose, geometry, color) -> str:
    return (f'<visual name="{name}"><pose>{pose}</pose><geometry>{geometry}'
            f'</geometry><material><diffuse>{color}</diffuse></material>'
            '</visual>')


def _model(name, link, visuals) -> str:
    return (f'<?xml version="1.0"?>\n<sdf version="1.9">\n<model name="{name}">'
            f'<link name="{link}">{_INERTIAL}{visuals}</link></model>\n'
            '</sdf>\n')


def table_sdf() -> str:
    """The table top, its frame at the centre of the top surface."""
    sx, sy, sz = TABLE_SIZE
    box = f"<box><size>{sx} {sy} {sz}</size></box>"
    return _model("table", "table_top",
                  _visual("top", f"0 0 {-sz / 2} 0 0 0", box, TABLE_COLOR))


def container_sdf() -> str:
    """An open box, its frame at the centre of its base."""
    sx, sy, sz = CONTAINER_SIZE
    t = CONTAINER_WALL
    parts = [_visual("base", f"0 0 {t / 2} 0 0 0",
                     f"<box><size>{sx} {sy} {t}</size></box>",
                     CONTAINER_COLOR)]
    for i, (x, y, wx, wy) in enumerate([
            (sx / 2 - t / 2, 0, t, sy), (-sx / 2 + t / 2, 0, t, sy),
            (0, sy / 2 - t / 2, sx, t), (0, -sy / 2 + t / 2, sx, t)]):
        parts.append(_visual(f"wall_{i}", f"{x} {y} {sz / 2} 0 0 0",
                             f"<box><size>{wx} {wy} {sz}</size></box>",
                             CONTAINER_COLOR))
    return _model("container", "container", "".join(parts))


def object_sdf() -> str:
    """A 4 cm sphere, its frame at its centre."""
    sphere = f"<sphere><radius>{OBJECT_RADIUS}</radius></sphere>"
    return _model("object", "object",
                  _visual("ball", "0 0 0 0 0 0", sphere, OBJECT_COLOR))


MODEL_FILES = {"table.sdf": table_sdf, "container.sdf": container_sdf,
               "object.sdf": object_sdf}
"""File name in models/ -> function that writes its text."""
