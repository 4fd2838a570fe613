"""Regenerates the models in models/ from the numbers in the package.

Usage: python scripts/make_models.py
"""

from pathlib import Path

from gazedrake.robot.humanoid_model import humanoid_urdf
from gazedrake.world.scene_models import MODEL_FILES

MODELS = Path(__file__).resolve().parent.parent / "models"


def main():
    files = {"humanoid.urdf": humanoid_urdf, **MODEL_FILES}
    for name, text in files.items():
        (MODELS / name).write_text(text())
        print(f"wrote models/{name}")


if __name__ == "__main__":
    main()
