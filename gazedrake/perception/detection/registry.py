"""The registry of detectors: name -> ``DetectorKind``.

Every module of this folder named ``<name>_detector.py`` declares one
detector as its ``DETECTOR`` (a ``detector.DetectorKind``); the registry
holds them all, in the order of their modules' names. The Scenario's
choices and checks, the diagram, observation learning, the studies, the
scripts' ``--detector`` and the benchmarks read the detectors from here,
so a new detector is its own module (and its test) and nothing else.
"""

import importlib
import pkgutil
from pathlib import Path

from gazedrake.perception.detection.fixation_reader import DetectorKind

MODULE_SUFFIX = "_detector"
"""How the name of a module that declares a detector ends."""


def _declared() -> dict[str, DetectorKind]:
    """The ``DETECTOR`` of every ``*_detector`` module of this folder, by
    name; two modules declaring one name are an error."""
    kinds: dict[str, DetectorKind] = {}
    modules = sorted(m.name for m in pkgutil.iter_modules([str(Path(__file__).parent)]))
    for name in modules:
        if not name.endswith(MODULE_SUFFIX):
            continue
        kind = importlib.import_module(f"gazedrake.perception.detection.{name}").DETECTOR
        if kind.name in kinds:
            raise ValueError(f"detector {kind.name!r} is declared twice (in {name})")
        kinds[kind.name] = kind
    return kinds


DETECTORS: dict[str, DetectorKind] = _declared()
"""Every detector, by name."""


def detector_names() -> tuple[str, ...]:
    """The registered detectors' names."""
    return tuple(DETECTORS)


def detector_kind(name: str) -> DetectorKind:
    """The detector registered as ``name``; an unknown name is a ValueError
    of one line naming the registered ones."""
    if name not in DETECTORS:
        raise ValueError(f"unknown detector {name!r}; the registered ones are "
                         f"{', '.join(detector_names())}")
    return DETECTORS[name]
