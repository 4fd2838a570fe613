"""What the robot believes about where things are: one snapshot format.

The visual memory (particle filters) and the oracle (ground truth) both
publish a ``BeliefSet``, so the arm controllers and the gaze arbiter read the
same thing whatever the perception mode. Snapshots are immutable: a new
observation makes a new snapshot with a higher ``version``.
"""

import dataclasses as dc

import numpy as np

from gazedrake.immutable import Immutable, frozen_array


@dc.dataclass(frozen=True)
class EntityEstimate(Immutable):
    """The belief about one entity's centre in the table plane."""

    entity_id: int
    kind: str
    """"object" or "container"."""

    height: float
    """Height of the entity's centre (known from its kind)."""

    particles: np.ndarray
    """(P, 2) possible (x, y) locations."""

    weights: np.ndarray
    """(P,) normalised weights."""

    last_seen: float
    held: bool = False

    @property
    def mean(self) -> np.ndarray:
        return self.weights @ self.particles

    @property
    def covariance(self) -> np.ndarray:
        centred = self.particles - self.mean
        return (centred * self.weights[:, None]).T @ centred

    @property
    def position(self) -> np.ndarray:
        """Mean location with the entity's height, a 3-D point."""
        return np.array([*self.mean, self.height])

    @classmethod
    def exact(cls, entity_id, kind, position, time, held=False):
        """A certain belief: one particle at the true position."""
        return cls(entity_id, kind, float(position[2]),
                   frozen_array([position[:2]]), frozen_array([1.0]),
                   float(time), held)


@dc.dataclass(frozen=True)
class BeliefSet(Immutable):
    """Beliefs about every entity in memory, sorted by id."""

    entities: tuple = ()
    version: int = 0
    time: float = 0.0

    def get(self, entity_id: int) -> EntityEstimate | None:
        for entity in self.entities:
            if entity.entity_id == entity_id:
                return entity
        return None

    def of_kind(self, kind: str) -> list[EntityEstimate]:
        return [e for e in self.entities if e.kind == kind]
