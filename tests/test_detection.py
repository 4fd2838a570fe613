"""The label scan of ``detection.detect_entities`` against the numpy code
it replaced (``_numpy_detect_entities``, below): the same detections,
counts, centroids to the bit and border flags, over random label images
with labels outside the map (negative, one past the largest, far beyond),
entities on each border, int16 images as the camera gives them (a strided
view of its (H, W, 1) data) and wider integer types."""

import numpy as np
import pytest

from gazedrake.perception.detection.label_blobs import Detection, detect_entities


def _numpy_detect_entities(labels, label_to_entity):
    """``detect_entities`` as numpy expressions (three ``bincount``s)."""
    height, width = labels.shape
    size = max(label_to_entity) + 2
    flat = labels.ravel().astype(np.intp)
    flat[(flat < 0) | (flat >= size)] = size - 1
    counts = np.bincount(flat, minlength=size)
    v, u = np.divmod(np.arange(height * width, dtype=float), width)
    sum_u = np.bincount(flat, weights=u, minlength=size)
    sum_v = np.bincount(flat, weights=v, minlength=size)
    edge = np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]).astype(np.intp)
    on_border = set(edge.tolist())
    detections = []
    for label, entity_id in sorted(label_to_entity.items(), key=lambda item: item[1]):
        n = int(counts[label])
        if n > 0:
            detections.append(Detection(entity_id, n, (sum_u[label] / n, sum_v[label] / n), label in on_border))
    return tuple(detections)


def _image(rng, height, width, dtype):
    """Background (32766, beyond the map), the robot (-1), out-of-map
    labels one and two past the largest mapped one, and blobs of mapped labels."""
    labels = np.full((height, width), 32766, dtype=dtype)
    labels[rng.uniform(size=labels.shape) < 0.1] = -1
    labels[rng.uniform(size=labels.shape) < 0.02] = 9
    labels[rng.uniform(size=labels.shape) < 0.02] = 10   # the map's size: also out of it
    for label in (1, 3, 4, 7, 8):
        v, u = rng.integers(0, height), rng.integers(0, width)
        radius = rng.integers(1, 30)
        vv, uu = np.ogrid[:height, :width]
        labels[(vv - v) ** 2 + (uu - u) ** 2 <= radius ** 2] = label
    labels[0, 5] = 3                     # on the top border
    labels[-1, -1] = 4                   # in the bottom-right corner
    return labels


def _assert_same(got, expected):
    assert len(got) == len(expected)
    for a, b in zip(got, expected):
        assert (a.entity_id, a.pixel_count, a.touches_border) == (b.entity_id, b.pixel_count, b.touches_border)
        assert type(a.touches_border) is bool
        assert np.array(a.centroid).tobytes() == np.array(b.centroid).tobytes()


LABEL_TO_ENTITY = {1: 12, 3: 10, 4: 2, 7: 5, 8: 0, 2: 3}   # label 2 never drawn


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dtype", [np.int16, np.int32, np.int64])
def test_label_scan_gives_the_numpy_detections(seed, dtype):
    rng = np.random.default_rng(seed)
    labels = _image(rng, 240, 320, dtype)
    _assert_same(detect_entities(labels, LABEL_TO_ENTITY), _numpy_detect_entities(labels, LABEL_TO_ENTITY))


def test_label_scan_reads_the_cameras_strided_channel_view():
    rng = np.random.default_rng(9)
    data = np.stack([_image(rng, 61, 83, np.int16), np.zeros((61, 83), np.int16)], axis=-1)
    labels = data[:, :, 0]
    assert not labels.flags.c_contiguous
    _assert_same(detect_entities(labels, LABEL_TO_ENTITY), _numpy_detect_entities(labels, LABEL_TO_ENTITY))


def test_one_pixel_and_one_row_images():
    for labels in (np.array([[3]], np.int16), np.array([[3, 3, -1, 7]], np.int16), np.array([[8], [8], [1]])):
        _assert_same(detect_entities(labels, LABEL_TO_ENTITY), _numpy_detect_entities(labels, LABEL_TO_ENTITY))
