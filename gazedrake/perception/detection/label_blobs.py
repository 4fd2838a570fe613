"""Detection of entities in the label image (numpy, and one numba loop over the pixels).

The paper detected entities with the simulator's knowledge; we render a
label image, whose every pixel names the body it shows, and report for each
entity whose label is visible its pixel count, pixel centroid and whether
its blob touches the image border (then only part of it is seen and its
centroid is biased). Entities outside the view or hidden behind an arm
produce no pixels and are not reported.
"""

import dataclasses as dc

import numba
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
    size = max(label_to_entity) + 2
    counts, sum_u, sum_v, on_border = _label_sums(np.ascontiguousarray(labels), size)
    detections = []
    for label, entity_id in sorted(label_to_entity.items(),
                                   key=lambda item: item[1]):
        n = int(counts[label])
        if n > 0:
            detections.append(Detection(
                entity_id, n, (sum_u[label] / n, sum_v[label] / n),
                bool(on_border[label])))
    return tuple(detections)


@numba.njit(cache=True)
def _bin(label, size):
    """The bin of ``label``: itself for 0 .. size - 2, size - 1 for every other."""
    return label if 0 <= label < size else size - 1


@numba.njit(cache=True)
def _label_sums(labels, size):
    """Per label 0 .. size - 2: its pixel count, the sums of its pixels' u
    and v, and whether it lies on the image border; every other label
    (negative, or size - 1 and up) goes to bin size - 1. One compiled pass
    over the image (the numpy form, three ``bincount``s over the flattened
    image and its pixel grid, took most of a rendered fixation's detection
    time). The sums are of whole numbers, added as integers and returned
    as floats: below 2^53, so the same floats as ``np.bincount``'s."""
    counts = np.zeros(size, dtype=np.int64)
    sum_u = np.zeros(size, dtype=np.int64)
    sum_v = np.zeros(size, dtype=np.int64)
    height, width = labels.shape
    for v in range(height):
        for u in range(width):
            label = _bin(labels[v, u], size)
            counts[label] += 1
            sum_u[label] += u
            sum_v[label] += v
    on_border = np.zeros(size, dtype=np.bool_)
    for u in range(width):
        on_border[_bin(labels[0, u], size)] = True
        on_border[_bin(labels[height - 1, u], size)] = True
    for v in range(height):
        on_border[_bin(labels[v, 0], size)] = True
        on_border[_bin(labels[v, width - 1], size)] = True
    return counts, sum_u.astype(np.float64), sum_v.astype(np.float64), on_border
