"""Learnt observation model of triangulation noise (paper Sec. II-D-3, Fig. 4).

A single camera triangulates an entity by intersecting its image ray with the
table plane, so the error of the 2-D estimate depends on where the robot looks
and where the entity is relative to that gaze. The paper describes both in
spherical coordinates about the eye: the gaze direction (theta_g, phi_g) and the
entity's direction relative to it (theta_o, phi_o) plus its distance r_o. The
5-D feature space is cut into a grid of cells (405 by default) and each cell
holds a bivariate Gaussian of the error ``estimate - truth`` in table (x, y).

The same model weights particles (``log_likelihood``) and draws the imaginary
observations of the gaze arbiter (``sample``), so every query is vectorised:
per-cell Cholesky factors are computed once, and a query is a cell lookup plus
a few array operations.

Frames: world x forward, y left, z up, metres, origin at the robot root.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import math
from os import PathLike

import numpy as np

from gazedrake.perception.model import cell_kernels, likelihood_kernels

FORMAT_VERSION = 3
"""Version of the ``.npz`` layout written by ``ObservationModel.save``
and the only one ``load`` reads (2 added ``shared_fractions``, 3 the
``LearntSetting``; every file in models/ is version 3)."""

FEATURE_NAMES = ("theta_g", "phi_g", "theta_o", "phi_o", "r_o")
"""Feature columns of ``spherical_features``, in order."""

COVARIANCE_FLOOR = (0.5e-3) ** 2
"""Smallest covariance eigenvalue, (0.5 mm)^2: keeps every cell positive
definite even when its data are (nearly) collinear or noiseless."""

DEFAULT_STD = 0.05
"""Std (m) of the broad zero-mean Gaussian used when no cell has enough data."""

DEFAULT_MIN_COUNT = 20
"""Fewest points for a cell to be fitted from its own data."""

_LOG_2PI = math.log(2.0 * math.pi)


@dc.dataclass(frozen=True)
class LearntSetting:
    """The sensor a model was learnt for: the sightings' error depends on
    the detector, on the camera (the centroid noise grows towards the image
    corner, so with the field of view and the resolution) and on the noise
    scale, so a model describes only a scenario with the same four."""

    detector: str
    """The detector's name (``perception.detector``, registered in
    ``perception.detection.registry``)."""

    fov_y_deg: float
    """Vertical field of view (degrees, ``camera.focal.y``)."""

    image_width: int
    image_height: int
    observation_noise: float
    """``perception.observation_noise``: the scale of every noise source."""

    def describe(self) -> str:
        """The setting in words, e.g. "projection detector, field of view
        38.6 deg, 320x240, observation noise 1"."""
        return (f"{self.detector} detector, field of view {self.fov_y_deg:g} deg, "
                f"{self.image_width}x{self.image_height}, observation noise {self.observation_noise:g}")

    def matches(self, other: LearntSetting) -> bool:
        """Same detector and resolution; field of view and noise equal up to
        float rounding (1e-6)."""
        return (self.detector == other.detector
                and (self.image_width, self.image_height) == (other.image_width, other.image_height)
                and math.isclose(self.fov_y_deg, other.fov_y_deg, rel_tol=0.0, abs_tol=1e-6)
                and math.isclose(self.observation_noise, other.observation_noise, rel_tol=0.0, abs_tol=1e-6))


_SETTING_KEYS = {f.name: f"setting_{f.name}" for f in dc.fields(LearntSetting)}
"""The ``.npz`` entry of each LearntSetting field."""


def _setting_arrays(setting: LearntSetting | None) -> dict:
    if setting is None:
        return {}
    return {key: np.asarray(getattr(setting, name)) for name, key in _SETTING_KEYS.items()}


def _setting_from(data) -> LearntSetting | None:
    """The setting stored in an open ``.npz``, or None where it has none."""
    if not all(key in data for key in _SETTING_KEYS.values()):
        return None
    return LearntSetting(str(data[_SETTING_KEYS["detector"]]), float(data[_SETTING_KEYS["fov_y_deg"]]),
                         int(data[_SETTING_KEYS["image_width"]]), int(data[_SETTING_KEYS["image_height"]]),
                         float(data[_SETTING_KEYS["observation_noise"]]))


def read_learnt_setting(path: str | PathLike) -> LearntSetting | None:
    """The LearntSetting of a model file without loading its arrays (the
    scenario check reads it); None for a file that records none."""
    with np.load(path, allow_pickle=False) as data:
        return _setting_from(data)


def default_bin_edges() -> tuple[np.ndarray, ...]:
    """Bin edges for the 3 x 3 x 5 x 3 x 3 = 405-cell grid of the paper.

    Chosen for the iCub_SIM table seen from the right eye (eye about 0.4 m
    above the object centres, table 0.28-0.68 m ahead, +-0.35 m wide): gaze
    azimuth splits left / ahead / right, gaze elevation near / middle / far,
    the relative azimuth has a narrow foveal bin (+-0.05 rad) flanked by near
    and far periphery on both sides, the relative elevation a foveal bin with
    one bin above and below, and the distance near / middle / far. Only the
    interior edges decide the cell (features beyond the outer edges fall into
    the edge cells); the outer edges document the expected range.
    """
    return (
        np.array([-1.1, -0.35, 0.35, 1.1]),
        np.array([-1.2, -0.9, -0.7, -0.4]),
        np.array([-0.8, -0.25, -0.05, 0.05, 0.25, 0.8]),
        np.array([-0.5, -0.05, 0.05, 0.5]),
        np.array([0.4, 0.55, 0.7, 0.9]),
    )


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Map atan2's -pi to pi, so angles lie in (-pi, pi]."""
    return np.where(angle == -np.pi, np.pi, angle)


def _feature_columns(eye_position, fixation_points, entity_positions) -> tuple[np.ndarray, ...]:
    """The five features of ``spherical_features`` as separate 1-D arrays (cheaper to bin)."""
    eye = np.asarray(eye_position, dtype=float).reshape(3)
    gx, gy, gz = (np.atleast_2d(np.asarray(fixation_points, dtype=float)) - eye).T
    ox, oy, oz = (np.atleast_2d(np.asarray(entity_positions, dtype=float)) - eye).T
    with np.errstate(over="ignore", invalid="ignore"):
        horizontal_g = np.sqrt(gx * gx + gy * gy)
        horizontal_o = np.sqrt(ox * ox + oy * oy)
        theta_g = np.arctan2(gy, gx)
        phi_g = np.arctan2(gz, horizontal_g)
        theta_o = _wrap(np.arctan2(gx * oy - gy * ox, gx * ox + gy * oy))
        phi_o = np.arctan2(oz, horizontal_o) - phi_g
        r_o = np.sqrt(horizontal_o * horizontal_o + oz * oz)
    return tuple(np.broadcast_arrays(theta_g, phi_g, theta_o, phi_o, r_o))


def spherical_features(
    eye_position: np.ndarray, fixation_points: np.ndarray, entity_positions: np.ndarray
) -> np.ndarray:
    """Gaze and entity geometry as the (N, 5) features [theta_g, phi_g, theta_o, phi_o, r_o].

    theta_g / phi_g are the azimuth / elevation of the gaze direction
    ``fixation - eye`` (elevation negative when looking down); theta_o / phi_o
    are the azimuth / elevation of ``entity - eye`` minus those of the gaze
    (theta_o wrapped to (-pi, pi]; an entity left of the fixation point has
    theta_o > 0, one below it phi_o < 0); r_o = |entity - eye|.

    A single fixation (3,) broadcasts against many entities (N, 3) and vice versa.
    The relative azimuth is computed as the signed angle between the horizontal
    gaze and entity directions, which equals the wrapped difference of azimuths.
    """
    return np.stack(_feature_columns(eye_position, fixation_points, entity_positions), axis=-1)


def _check_edges(bin_edges) -> tuple[np.ndarray, ...]:
    edges = tuple(np.asarray(e, dtype=float).reshape(-1) for e in bin_edges)
    if len(edges) != len(FEATURE_NAMES):
        raise ValueError(f"need {len(FEATURE_NAMES)} arrays of bin edges, got {len(edges)}")
    for name, e in zip(FEATURE_NAMES, edges):
        if e.size < 2 or not np.all(np.isfinite(e)) or np.any(np.diff(e) <= 0):
            raise ValueError(f"bin edges of {name} must be >= 2 finite, strictly increasing values")
    return edges


def _check_finite(name: str, values) -> np.ndarray:
    """``values`` as a float array; a NaN or infinite entry is a ValueError
    (it would otherwise fall silently into cell 0)."""
    values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{name} must be finite")
    return values


def _cells_of(edges: tuple[np.ndarray, ...], columns) -> np.ndarray:
    """Flat (C-order) cell index of each point given its 5 feature columns.

    Bins are [e_k, e_k+1); values below the second edge fall in the first bin
    and values from the last interior edge up in the last, so out-of-range
    features clamp to the edge cells. (Counting exceeded interior edges is
    faster than ``searchsorted`` for these few edges.)
    """
    cells = np.zeros(np.shape(columns[0]), dtype=np.intp)
    for e, column in zip(edges, columns):
        cells *= e.size - 1
        for edge in e[1:-1]:
            cells += column >= edge
    return cells


def _bin_of(edges: np.ndarray, column: np.ndarray) -> np.ndarray:
    """Bin index of each value of one feature column, as ``_cells_of`` bins it."""
    bins = np.zeros(np.shape(column), dtype=np.intp)
    for edge in edges[1:-1]:
        bins += column >= edge
    return bins


def _regularise(covs: np.ndarray) -> np.ndarray:
    """Symmetrise (C, 2, 2) covariances and raise eigenvalues below COVARIANCE_FLOOR to it.

    Cells already above the floor are left bit-for-bit unchanged, so saving and
    loading a model is exact.
    """
    if not np.all(np.isfinite(covs)):
        raise ValueError("covariances must be finite")
    sym = 0.5 * (covs + np.swapaxes(covs, -1, -2))
    values, vectors = np.linalg.eigh(sym)
    low = values.min(axis=1) < COVARIANCE_FLOOR
    floored = np.maximum(values[low], COVARIANCE_FLOOR)
    sym[low] = np.einsum("cij,cj,ckj->cik", vectors[low], floored, vectors[low])
    return sym


def _nearest_donors(shape: tuple[int, ...], counts: np.ndarray, populated: np.ndarray) -> np.ndarray:
    """For every cell, the populated cell nearest in cell-index space.

    Distance is Euclidean over the 5 integer bin indices (one step = one bin
    along one feature). Ties go to the donor with more data, then to the lower
    flat index, so the result is deterministic. Populated cells are their own donor.
    """
    donors = np.flatnonzero(populated)
    donors = donors[np.lexsort((donors, -counts[donors]))]
    coords = np.stack(np.unravel_index(np.arange(counts.size), shape), axis=1)
    d2 = ((coords[:, None, :] - coords[None, donors, :]) ** 2).sum(axis=-1)
    return donors[np.argmin(d2, axis=1)]


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class ObservationModel:
    """Per-cell bivariate Gaussians of the triangulation error ``estimate - truth`` in (x, y).

    Attributes: ``bin_edges`` (5 arrays), ``shape`` (bins per feature),
    ``means`` (C, 2), ``covs`` (C, 2, 2) regularised to eigenvalues >=
    COVARIANCE_FLOOR, ``counts`` (C,) data points per cell (0 for a synthetic
    model; a cell with fewer than the fit's ``min_count`` carries a borrowed
    Gaussian), ``eye_position`` (3,) the eye the features are measured from,
    ``metadata`` (free text, e.g. the generating scenario as YAML),
    ``shared_fractions`` (C,): the part of each cell's error variance that
    comes from the camera pose (the joint readings), which every sighting
    taken from one pose shares (see ``particle_filter.repeat_weight``), and
    ``setting``: the ``LearntSetting`` it was learnt for (None when unknown,
    e.g. a synthetic model). All arrays are read-only.
    """

    def __init__(self, bin_edges, means, covs, counts, eye_position, metadata: str = "",
                 shared_fractions=None, setting: LearntSetting | None = None):
        self.bin_edges = tuple(_readonly(e) for e in _check_edges(bin_edges))
        self.shape = tuple(e.size - 1 for e in self.bin_edges)
        n_cells = math.prod(self.shape)
        self.means = _readonly(np.array(means, dtype=float).reshape(n_cells, 2))
        self.covs = _readonly(_regularise(np.array(covs, dtype=float).reshape(n_cells, 2, 2)))
        self.counts = _readonly(np.array(counts, dtype=np.int64).reshape(n_cells))
        self.eye_position = _readonly(np.array(eye_position, dtype=float).reshape(3))
        self.metadata = str(metadata)
        self.setting = setting
        shared = np.zeros(n_cells) if shared_fractions is None else shared_fractions
        self.shared_fractions = _readonly(np.clip(np.array(shared, dtype=float).reshape(n_cells), 0.0, 1.0))
        if not np.all(np.isfinite(self.means)) or not np.all(np.isfinite(self.eye_position)):
            raise ValueError("means and eye position must be finite")
        cxx, cxy, cyy = self.covs[:, 0, 0], self.covs[:, 0, 1], self.covs[:, 1, 1]
        l11 = np.sqrt(cxx)
        l22 = np.sqrt((cxx * cyy - cxy**2) / cxx)
        # One row per cell, gathered with a single ``take`` per query batch:
        # mean_x, mean_y, Cholesky factor (l11, l21, l22), log normaliser.
        log_norm = -_LOG_2PI - np.log(l11) - np.log(l22)
        self._table = _readonly(np.column_stack([self.means, l11, cxy / l11, l22, log_norm]))

    @property
    def n_cells(self) -> int:
        return self.means.shape[0]

    @classmethod
    def fit(
        cls,
        eye_position: np.ndarray,
        fixations: np.ndarray,
        truths: np.ndarray,
        estimates: np.ndarray,
        bin_edges=None,
        *,
        min_count: int = DEFAULT_MIN_COUNT,
        metadata: str = "",
        pose_estimates: np.ndarray | None = None,
        setting: LearntSetting | None = None,
    ) -> ObservationModel:
        """Fit from raw data: fixations (N, 3) or (3,), true entity centres (N, 3), estimates (N, 2).

        Features are computed with ``spherical_features`` at the true entity
        position; see ``fit_features`` for the fitting rule. ``pose_estimates``
        (N, 2), optional: the same sightings triangulated with the pose error
        alone (no centroid noise), from which the shared fractions are fitted.
        """
        truths = np.atleast_2d(np.asarray(truths, dtype=float))
        features = spherical_features(eye_position, fixations, truths)
        offsets = np.atleast_2d(np.asarray(estimates, dtype=float)) - truths[:, :2]
        pose_offsets = None if pose_estimates is None else (
            np.atleast_2d(np.asarray(pose_estimates, dtype=float)) - truths[:, :2])
        return cls.fit_features(
            features, offsets, eye_position, bin_edges, min_count=min_count, metadata=metadata,
            pose_offsets=pose_offsets, setting=setting,
        )

    @classmethod
    def fit_features(
        cls,
        features: np.ndarray,
        offsets: np.ndarray,
        eye_position: np.ndarray,
        bin_edges=None,
        *,
        min_count: int = DEFAULT_MIN_COUNT,
        metadata: str = "",
        pose_offsets: np.ndarray | None = None,
        setting: LearntSetting | None = None,
    ) -> ObservationModel:
        """Fit from features (N, 5) and errors ``estimate - truth`` (N, 2).

        Each cell with at least ``min_count`` points gets the sample mean and
        unbiased sample covariance of its points. Every other cell borrows the
        Gaussian of the nearest populated cell in cell-index space (see
        ``_nearest_donors``), or, when no cell is populated, a zero-mean
        Gaussian of std DEFAULT_STD. Covariances are then floored at
        COVARIANCE_FLOOR, so no cell is NaN or singular. ``bin_edges``
        defaults to ``default_bin_edges()``. With ``pose_offsets`` (N, 2), the
        errors of the same sightings from the pose error alone, each cell's
        shared fraction is trace(cov(pose_offsets)) / trace(cov(offsets)),
        clipped to [0, 1]; without, it is 0. ``setting``: what the data
        were recorded with (stored with the model).
        """
        edges = _check_edges(default_bin_edges() if bin_edges is None else bin_edges)
        features = np.atleast_2d(np.asarray(features, dtype=float))
        offsets = np.atleast_2d(np.asarray(offsets, dtype=float))
        if min_count < 2:
            raise ValueError("min_count must be at least 2 to estimate a covariance")
        if features.shape[0] != offsets.shape[0] or features.shape[1:] != (5,) or offsets.shape[1:] != (2,):
            raise ValueError("need features (N, 5) and offsets (N, 2) with the same N")
        if not (np.all(np.isfinite(features)) and np.all(np.isfinite(offsets))):
            raise ValueError("training data must be finite")
        shape = tuple(e.size - 1 for e in edges)
        n_cells = math.prod(shape)
        cells = _cells_of(edges, features.T)
        counts = np.bincount(cells, minlength=n_cells)
        means, covs = _cell_moments(cells, offsets, counts)
        shared = np.zeros(n_cells)
        if pose_offsets is not None:
            _, pose_covs = _cell_moments(cells, np.atleast_2d(np.asarray(pose_offsets, dtype=float)), counts)
            total = np.trace(covs, axis1=1, axis2=2)
            shared = np.trace(pose_covs, axis1=1, axis2=2) / np.where(total > 0, total, 1.0)
        populated = counts >= min_count
        if populated.any():
            donor = _nearest_donors(shape, counts, populated)
            means, covs, shared = means[donor], covs[donor], shared[donor]
        else:
            means = np.zeros((n_cells, 2))
            covs = np.broadcast_to(DEFAULT_STD**2 * np.eye(2), (n_cells, 2, 2))
        return cls(edges, means, covs, counts, eye_position, metadata, shared, setting)

    @classmethod
    def synthetic(
        cls,
        eye_position: np.ndarray,
        *,
        foveal_std: float = 0.003,
        peripheral_std: float = 0.02,
        bin_edges=None,
        metadata: str = "synthetic",
    ) -> ObservationModel:
        """A zero-mean isotropic model for tests and benchmarks before a learnt one exists.

        The std is ``foveal_std`` in the central (theta_o, phi_o) cells and grows
        linearly with the Chebyshev distance from the centre (in bins, normalised
        so the outermost bins reach ``peripheral_std``), mimicking Fig. 4 C-E.
        """
        edges = _check_edges(default_bin_edges() if bin_edges is None else bin_edges)
        shape = tuple(e.size - 1 for e in edges)
        index = np.indices(shape).reshape(len(shape), -1)
        rings = [np.abs(index[k] - (shape[k] - 1) / 2) / max((shape[k] - 1) / 2, 1) for k in (2, 3)]
        std = foveal_std + (peripheral_std - foveal_std) * np.maximum(*rings)
        covs = std[:, None, None] ** 2 * np.eye(2)
        return cls(edges, np.zeros((std.size, 2)), covs, np.zeros(std.size), eye_position, metadata)

    def feature_cells(self, features: np.ndarray) -> np.ndarray:
        """Flat cell index (N,) of feature rows (N, 5); out-of-range values clamp to edge cells."""
        features = _check_finite("features", features)
        return _cells_of(self.bin_edges, np.atleast_2d(features).T)

    def broadcast_cells(self, columns) -> np.ndarray:
        """Flat cell index of the five feature columns broadcast against each
        other, e.g. gaze features (C, 1), pair features (C, P) and a distance
        (P,): the cells ``feature_cells`` gives on the broadcast rows, with
        each feature binned at its own size (integer arithmetic, exact)."""
        columns = [_check_finite("features", c) for c in columns]
        if len(columns) != len(self.shape):
            raise ValueError(f"need {len(self.shape)} feature columns, got {len(columns)}")
        strides = np.cumprod((self.shape[1:] + (1,))[::-1])[::-1]
        cells = 0
        for stride, edges, column in zip(strides, self.bin_edges, columns):
            cells = cells + int(stride) * _bin_of(edges, column)
        return np.broadcast_to(cells, np.broadcast_shapes(*(np.shape(c) for c in columns)))

    def cell_index(self, fixations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """Flat cell index (N,) for entities at ``positions`` (N, 3) seen while fixating ``fixations``
        ((3,) or (N, 3); either may be one row for all): the features of
        ``spherical_features`` binned as ``feature_cells`` bins them, in one
        compiled loop (``likelihood_kernels.cells``)."""
        fixations, positions = self._query_rows(fixations, positions)
        return likelihood_kernels.cells(self.eye_position, fixations, positions, *self._kernel_edges)

    @functools.cached_property
    def _kernel_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """The bin edges and C-order strides of the five features in the
        form ``likelihood_kernels`` takes (``padded_edges``)."""
        strides = np.cumprod((self.shape[1:] + (1,))[::-1])[::-1].astype(np.intp)
        return likelihood_kernels.padded_edges(self.bin_edges), strides

    @staticmethod
    def _query_rows(fixations, positions, observations=None) -> tuple[np.ndarray, ...]:
        """The queries' fixations (F, 3), positions (M, 3) (and observations
        (O, 2)) as C-contiguous float rows, each count 1 or the largest
        (the kernels check them finite)."""
        queries = (fixations, positions) if observations is None else (fixations, positions, observations)
        rows = []
        for values, width in zip(queries, (3, 3, 2)):
            a = np.ascontiguousarray(values, dtype=float)
            a = a.reshape(1, -1) if a.ndim == 1 else a
            if a.ndim != 2 or a.shape[1] != width:
                raise ValueError(f"need query rows of width {width}, got shape {a.shape}")
            rows.append(a)
        if len({a.shape[0] for a in rows} - {1}) > 1:
            raise ValueError(f"query row counts do not broadcast: {[a.shape[0] for a in rows]}")
        return tuple(rows)

    def pair_cells(self, fixations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """Flat cell index (C, P) of every (fixation (C, 3), entity position (P, 3)) pair.

        Same cells as ``cell_index`` on the repeated pairs, computed from
        C + P directions instead of C x P: the features separate, theta_o
        being the wrapped difference of the entity's and the gaze's azimuths
        and phi_o the difference of their elevations (``spherical_features``).
        Azimuth and elevation come from ``spherical_features`` against a
        level gaze straight ahead, whose theta_g = phi_g = 0; directions and
        the C x P binning are one compiled call
        (``cell_kernels.point_pair_cells``).
        """
        interior, offsets, strides = self._packed_edges
        return cell_kernels.point_pair_cells(
            self.eye_position, np.ascontiguousarray(np.atleast_2d(np.asarray(fixations, dtype=float))),
            np.ascontiguousarray(np.atleast_2d(np.asarray(positions, dtype=float))), interior, offsets, strides)

    @functools.cached_property
    def _packed_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The interior bin edges one feature after another, where each
        feature's start, and the C-order stride of each feature's bin (the
        form ``cell_kernels.pair_cells`` takes)."""
        interior = [edges[1:-1] for edges in self.bin_edges]
        offsets = np.concatenate([[0], np.cumsum([e.size for e in interior])]).astype(np.intp)
        strides = np.cumprod((self.shape[1:] + (1,))[::-1])[::-1].astype(np.intp)
        return np.concatenate(interior).astype(float), offsets, strides

    @property
    def log_normalisers(self) -> np.ndarray:
        """Per cell: log of its Gaussian's density at the mean, -log(2 pi) -
        log det(cov) / 2; (cells,), read-only."""
        return self._table[:, 5]

    @functools.cached_property
    def cell_precisions(self) -> np.ndarray:
        """Per cell: error mean x, y, precision xx, xy, yy, log det(cov); (cells, 6), read-only
        (the form the imagined posteriors' kernel takes)."""
        cxx, cxy, cyy = self.covs[:, 0, 0], self.covs[:, 0, 1], self.covs[:, 1, 1]
        det = cxx * cyy - cxy * cxy
        return _readonly(np.column_stack([self.means, cyy / det, -cxy / det, cxx / det, np.log(det)]))

    def shared_fraction(self, fixations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """Shared (pose) fraction of the error variance for each query, (N,)."""
        return self.shared_fractions[self.cell_index(fixations, positions)]

    def gaussians(self, fixations: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Error Gaussians for each query: means (N, 2), covariances (N, 2, 2)."""
        cells = self.cell_index(fixations, positions)
        return self.means[cells], self.covs[cells]

    def log_likelihood(
        self, observations: np.ndarray, fixations: np.ndarray, positions: np.ndarray, *, cells=None
    ) -> np.ndarray:
        """log N(observation - position_xy; mean, cov) of the cell at (fixation, position), shape (N,).

        ``observations`` (2,) or (N, 2), ``fixations`` (3,) or (N, 3),
        ``positions`` (N, 3) hypothesised entity centres. Far-off observations
        give -inf, never NaN (for finite inputs). The cell lookup and the
        Gaussian are one compiled loop (``likelihood_kernels.log_likelihoods``).
        ``cells`` (N,), optional: the queries' ``cell_index``, when the
        caller looked them up already (the particle filter, which needs them
        for the repeat weights too); they are used as given.
        """
        fixations, positions, observations = self._query_rows(fixations, positions, observations)
        if cells is None:
            return likelihood_kernels.log_likelihoods(self.eye_position, observations, fixations, positions,
                                                      self._table, *self._kernel_edges)
        return likelihood_kernels.log_likelihoods_in_cells(observations, positions, self._table,
                                                          np.ascontiguousarray(cells, dtype=np.intp))

    def likelihood(self, observations: np.ndarray, fixations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """exp of ``log_likelihood``, shape (N,)."""
        return np.exp(self.log_likelihood(observations, fixations, positions))

    def sample(self, fixations: np.ndarray, positions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Imaginary observations (N, 2): position_xy plus an error drawn from each query's cell."""
        positions = np.atleast_2d(np.asarray(positions, dtype=float))
        return self.sample_in_cells(self.cell_index(fixations, positions), positions, rng)

    def sample_in_cells(self, cells: np.ndarray, positions: np.ndarray, rng: np.random.Generator,
                        spread=1.0) -> np.ndarray:
        """Imaginary observations (N, 2): the x, y of ``positions`` (N, >= 2)
        plus an error drawn from each one's cell of ``cells`` (N,), looked
        up before (``cell_index``, ``pair_cells``), its deviation from the
        cell mean scaled by ``spread`` (scalar or (N,): 1 / sqrt(w) draws
        from the covariance inflated to cov / w)."""
        mx, my, l11, l21, l22, _ = self._table.take(cells, axis=0).T
        z0, z1 = spread * rng.standard_normal((2, mx.size))
        return np.column_stack([positions[:, 0] + mx + l11 * z0, positions[:, 1] + my + l21 * z0 + l22 * z1])

    def save(self, path: str | PathLike) -> None:
        """Write one ``.npz`` (numpy appends the suffix if missing); no pickled objects. The
        setting, when known, is stored as ``setting_<field>`` entries."""
        edges = {f"bin_edges_{k}": e for k, e in enumerate(self.bin_edges)}
        np.savez(
            path,
            format_version=np.int64(FORMAT_VERSION),
            means=self.means,
            covs=self.covs,
            counts=self.counts,
            eye_position=self.eye_position,
            metadata=np.str_(self.metadata),
            shared_fractions=self.shared_fractions,
            **_setting_arrays(self.setting),
            **edges,
        )

    @classmethod
    def load(cls, path: str | PathLike) -> ObservationModel:
        """Read a file written by ``save``; refuses other format versions."""
        with np.load(path, allow_pickle=False) as data:
            version = int(data["format_version"])
            if version != FORMAT_VERSION:
                raise ValueError(f"observation model format {version}, expected {FORMAT_VERSION}")
            edges = [data[f"bin_edges_{k}"] for k in range(len(FEATURE_NAMES))]
            return cls(
                edges, data["means"], data["covs"], data["counts"], data["eye_position"], str(data["metadata"]),
                data["shared_fractions"], _setting_from(data),
            )


def _cell_moments(cells: np.ndarray, offsets: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-cell sample mean (C, 2) and unbiased covariance (C, 2, 2); empty cells give zeros."""
    n_cells = counts.size
    denom = np.maximum(counts, 1)
    means = np.stack([np.bincount(cells, offsets[:, k], n_cells) for k in (0, 1)], axis=1) / denom[:, None]
    centred = offsets - means[cells]
    xx, xy, yy = (
        np.bincount(cells, centred[:, i] * centred[:, j], n_cells) for i, j in ((0, 0), (0, 1), (1, 1))
    )
    covs = np.stack([np.stack([xx, xy], -1), np.stack([xy, yy], -1)], -2)
    return means, covs / np.maximum(counts - 1, 1)[:, None, None]
