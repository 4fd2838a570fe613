"""The numpy code the visual memory's compiled kernels replaced, kept as
the reference they are tested against to the bit
(``tests/test_likelihood_kernels.py``, ``tests/test_particle_kernels.py``)."""

import numpy as np

from gazedrake.perception.memory.particle_filter import MIN_LOG_LIKELIHOOD, roughening_scale
from gazedrake.perception.model.observation_model import _cells_of, _check_finite, _feature_columns


def cell_index(model, fixations, positions):
    """``ObservationModel.cell_index`` as numpy expressions."""
    fixations = _check_finite("fixations", fixations)
    positions = _check_finite("positions (heights included)", positions)
    return _cells_of(model.bin_edges, _feature_columns(model.eye_position, fixations, positions))


def log_likelihood(model, observations, fixations, positions):
    """``ObservationModel.log_likelihood`` as numpy expressions."""
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    mx, my, l11, l21, l22, log_norm = model._table.take(cell_index(model, fixations, positions), axis=0).T
    observations = np.asarray(observations, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        z0 = (observations[..., 0] - positions[:, 0] - mx) / l11
        z1 = (observations[..., 1] - positions[:, 1] - my - l21 * z0) / l22
        return log_norm - 0.5 * (z0 * z0 + z1 * z1)


def effective_sample_size(weights):
    """``particle_filter.effective_sample_size`` as a numpy expression."""
    return 1.0 / np.sum(np.square(weights), axis=-1)


def reweight(weights, log_likelihoods):
    """``particle_filter.reweight`` as numpy expressions."""
    weights = np.asarray(weights, dtype=float)
    ll = np.where(np.isfinite(log_likelihoods), log_likelihoods, -np.inf)
    explained = np.max(np.where(weights > 0, ll, -np.inf), axis=-1) >= MIN_LOG_LIKELIHOOD
    with np.errstate(divide="ignore"):
        log_prior = np.log(weights)
    log_w = np.where(explained[..., None], log_prior + ll, log_prior)
    unnormalised = np.exp(log_w - np.max(log_w, axis=-1, keepdims=True))
    return unnormalised / np.sum(unnormalised, axis=-1, keepdims=True), explained


def systematic_resample(weights, rng):
    """``particle_filter.systematic_resample`` as numpy expressions."""
    weights = np.asarray(weights, dtype=float)
    if not (np.all(np.isfinite(weights)) and np.all(weights >= 0)
            and np.all(np.sum(weights, axis=-1) > 0)):
        raise ValueError("weights must be finite and non-negative, with a "
                         "positive sum per row")
    n = weights.shape[-1]
    rows = weights.reshape(-1, n)
    cumulative = np.cumsum(rows, axis=1)
    cumulative /= cumulative[:, -1:]
    offsets = np.arange(rows.shape[0])[:, None]
    points = (rng.random((rows.shape[0], 1)) + np.arange(n)) / n
    flat = np.searchsorted((cumulative + offsets).ravel(), (points + offsets).ravel(), side="right")
    indices = np.minimum(flat.reshape(rows.shape) - offsets * n, n - 1)
    return indices.reshape(weights.shape)


def roughen(particles, rng):
    """``particle_filter.roughen`` as numpy expressions."""
    h = roughening_scale(particles.shape[-2])
    a = np.sqrt(1.0 - h * h)
    mean = particles.mean(axis=-2, keepdims=True)
    centred = particles - mean
    cov = np.einsum("...pi,...pj->...ij", centred, centred) / particles.shape[-2]
    cov = cov + 1e-12 * np.eye(2)
    chol = np.linalg.cholesky(cov)
    noise = np.einsum("...ij,...pj->...pi", chol, rng.standard_normal(particles.shape))
    return a * particles + (1.0 - a) * mean + h * noise


def repeat_weight(n, shared_fraction):
    """``particle_filter.repeat_weight`` as numpy expressions."""
    n = np.asarray(n, dtype=float)
    rho = np.asarray(shared_fraction, dtype=float)

    def precision(k):
        return 1.0 / (rho + (1.0 - rho) / np.maximum(k, 1.0))

    return np.where(n <= 1, 1.0, precision(n) - precision(n - 1))
