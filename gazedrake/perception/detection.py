"""Detection of entities in the label image (plain numpy).

The paper detected entities with the simulator's knowledge; we render a
label image, whose every pixel names the body it shows, and report for each
entity whose label is visible its pixel count, pixel centroid and whether
its blob touches the image border (then only part of it is seen and its
centroid is biased). Entities outside the view or hidden behind an arm
produce no pixels and are not reported.
"""

import dataclasses as dc
import functools

import numpy as np

from gazedrake.immutable import Immutable


@dc.dataclass(frozen=True)
class Detection(Immutable):
    entity_id: int
    pixel_count: int
    centroid: tuple
    """(u, v) in pixels: u to the right, v down, origin at the top-left
    pixel's centre."""

    touches_border: bool


def detect_entities(labels: np.ndarray, label_to_entity: dict) -> tuple:
    """Detections in a (H, W) label image, sorted by entity id. Labels
    outside ``label_to_entity`` (robot, table, background) are ignored."""
    height, width = labels.shape
    size = max(label_to_entity) + 2
    flat = labels.ravel().astype(np.intp)
    flat[(flat < 0) | (flat >= size)] = size - 1  # one bin for the rest
    counts = np.bincount(flat, minlength=size)
    u, v = _pixel_grid(height, width)
    sum_u = np.bincount(flat, weights=u, minlength=size)
    sum_v = np.bincount(flat, weights=v, minlength=size)
    edge = np.concatenate([labels[0], labels[-1], labels[:, 0],
                           labels[:, -1]]).astype(np.intp)
    on_border = set(edge.tolist())
    detections = []
    for label, entity_id in sorted(label_to_entity.items(),
                                   key=lambda item: item[1]):
        n = int(counts[label])
        if n > 0:
            detections.append(Detection(
                entity_id, n, (sum_u[label] / n, sum_v[label] / n),
                label in on_border))
    return tuple(detections)


@functools.lru_cache(maxsize=4)
def _pixel_grid(height, width):
    """Flattened u and v of every pixel, computed once per image size."""
    v, u = np.divmod(np.arange(height * width, dtype=float), width)
    return u, v
