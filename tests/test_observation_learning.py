"""The committed observation model is what its script makes: a reduced,
independently seeded rerun of the sweep and fit
(``perception.model.learning``, which
scripts/learn_observation_model.py runs) agrees with
models/observation_model_v2.npz within sampling error on the cells both
populate well, and a rerun with a different noise level does not."""

from pathlib import Path

import numpy as np
import pytest

from gazedrake.perception.estimation.triangulation import NoiseModel
from gazedrake.perception.model import learning as observation_learning
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.scenario import Scenario

ROOT = Path(__file__).resolve().parent.parent
MODEL_FILE = ROOT / "models" / "observation_model_v2.npz"
RERUN_POINTS = 10000
RERUN_SEED = 1
"""Not the committed model's seed (0), so the rerun's data are new."""

MIN_RERUN_COUNT = 30
MIN_COMMITTED_COUNT = 200
MEAN_Z = 4.5
"""Largest per-cell, per-axis difference of means, in standard errors of
the difference (computed from the committed cell's std and both counts)."""

RMS_MEAN_Z = 1.6
"""Largest root-mean-square of those z-scores over the compared cells
(about 1.1 is expected: objects of one image share its joint noise)."""

STD_LOG_RATIO = 3.0
"""Per-cell |log(std ratio)| bound, in units of sqrt(2 / n): the standard
error of a log std for data with kurtosis up to 9, as the cells cut by the
image border have."""

MEDIAN_STD_RATIO = 0.05
"""Largest deviation from 1 of the median std ratio over the compared
cells: reruns at the default noise give 0.98 to 1.0, at 1.15 times it 1.07
to 1.09."""


@pytest.fixture(scope="module")
def committed():
    return ObservationModel.load(MODEL_FILE)


def _rerun(observation_noise):
    data = observation_learning.sweep(Scenario(), RERUN_POINTS, RERUN_SEED,
                        NoiseModel(observation_noise=observation_noise),
                        progress=False)
    return observation_learning.fit(data)


def _agreement(rerun, committed):
    """Per-axis z-scores of the mean differences (C, 2) and std ratios
    (C, 2) over the cells both models populate well, and the reruns'
    counts (C,)."""
    cells = np.flatnonzero((rerun.counts >= MIN_RERUN_COUNT)
                           & (committed.counts >= MIN_COMMITTED_COUNT))
    n, n_committed = rerun.counts[cells], committed.counts[cells]
    std = np.sqrt(np.diagonal(committed.covs[cells], axis1=1, axis2=2))
    rerun_std = np.sqrt(np.diagonal(rerun.covs[cells], axis1=1, axis2=2))
    error = std * np.sqrt(1 / n + 1 / n_committed)[:, None]
    z = (rerun.means[cells] - committed.means[cells]) / error
    return z, rerun_std / std, n


def test_committed_model_is_complete(committed):
    assert committed.n_cells == 405
    assert committed.counts.sum() >= 150_000
    assert "observation_noise: 1.0" in committed.metadata
    assert "scenario:" in committed.metadata
    np.testing.assert_allclose(committed.eye_position,
                               observation_learning.REFERENCE_EYE)


def test_reduced_rerun_agrees_with_committed_model(committed):
    z, ratio, n = _agreement(_rerun(1.0), committed)
    assert len(n) >= 20
    assert np.abs(z).max() < MEAN_Z
    assert np.sqrt(np.mean(z**2)) < RMS_MEAN_Z
    log_bound = STD_LOG_RATIO * np.sqrt(2.0 / n)[:, None]
    assert np.all(np.abs(np.log(ratio)) < log_bound)
    assert abs(np.median(ratio) - 1.0) < MEDIAN_STD_RATIO


def test_rerun_with_more_noise_disagrees(committed):
    _, ratio, _ = _agreement(_rerun(1.3), committed)
    assert np.median(ratio) - 1.0 > MEDIAN_STD_RATIO
