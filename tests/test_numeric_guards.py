"""The numeric modules' public functions refuse NaN, overflowing and
degenerate inputs with a clear ValueError instead of a silent wrong
answer (cell 0, infinite particles, particle 0, a clock moved to NaN)."""

import numpy as np
import pytest
from conftest import UNSEEN_DIFFUSION

from gazedrake.perception.memory.particle_filter import VisualMemory, birth, systematic_resample
from gazedrake.perception.model.observation_model import ObservationModel

EYE = np.array([0.06, -0.034, 0.34])
POINT = np.array([0.27, -0.1, 0.02])
NAN_FIXATION = np.array([np.nan, 0.0, 0.02])
NAN_HEIGHT = np.array([0.27, -0.1, np.nan])


@pytest.fixture
def model():
    return ObservationModel.synthetic(EYE, foveal_std=0.003,
                                      peripheral_std=0.02)


@pytest.mark.parametrize("fixation, position", [
    (NAN_FIXATION, POINT), (POINT, NAN_HEIGHT),
    (np.array([np.inf, 0.0, 0.0]), POINT)])
def test_non_finite_fixation_or_height_is_refused(model, fixation, position):
    with pytest.raises(ValueError, match="finite"):
        model.cell_index(fixation, position[None])
    with pytest.raises(ValueError, match="finite"):
        model.log_likelihood(POINT[:2], fixation, position[None])
    with pytest.raises(ValueError, match="finite"):
        model.sample(fixation, position[None], np.random.default_rng(0))


def test_nan_features_are_refused(model):
    with pytest.raises(ValueError, match="finite"):
        model.feature_cells(np.array([[0.0, np.nan, 0.0, 0.0, 0.5]]))


@pytest.mark.parametrize("estimate", [[1e308, 0.0], [0.2, np.nan],
                                      [0.0, -np.inf]])
def test_birth_at_a_far_or_nan_estimate_is_refused(model, estimate):
    with pytest.raises(ValueError, match="position"):
        birth(2, "object", np.array(estimate), 0.02, POINT, model, 50,
              np.random.default_rng(0), 0.0)


@pytest.mark.parametrize("weights", [np.zeros(4),
                                     np.array([0.5, np.nan, 0.25, 0.25]),
                                     np.array([0.5, -0.5, 0.5, 0.5]),
                                     np.array([[0.25] * 4, [0.0] * 4])])
def test_resampling_refuses_zero_nan_or_negative_weights(weights):
    with pytest.raises(ValueError, match="weights"):
        systematic_resample(weights, np.random.default_rng(0))


@pytest.mark.parametrize("time", [np.nan, np.inf])
def test_advance_to_nan_raises_and_keeps_the_clock(model, time):
    memory = VisualMemory(model, 50, rng=np.random.default_rng(0), **UNSEEN_DIFFUSION)
    memory.advance_to(1.0)
    with pytest.raises(ValueError, match="finite"):
        memory.advance_to(time)
    assert memory.time == 1.0
