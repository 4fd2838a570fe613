"""Sprague and Ballard's module loss against the plain formula it was written from (to a relative 1e-12:
a weighted sum of 400 terms, summed in another order)."""

import numpy as np
import pytest

from gazedrake.arm_model.qmdp import SuccessModel, option_values
from gazedrake.decision import sprague_ballard as sb


def reference_module_loss(q, state, particles, weights, kind, success):
    """The loss with one eq. 3 table per probability, as first written."""
    total = weights.sum()
    aim = weights @ particles / total
    p_each = success.probability(particles - aim, kind)
    p_hat = float(np.clip(weights @ p_each / total, 0.0, 1.0))
    chosen = int(np.argmax(option_values(q, state, p_hat)))
    p_true = float(success.probability(np.zeros((1, 2)), kind)[0])
    best_true = float(option_values(q, state, p_true).max())
    on_estimate = option_values(q, state, np.clip(p_each, 0.0, 1.0))[:, chosen]
    return float(weights @ (best_true - on_estimate) / total)


@pytest.mark.parametrize("kind", ["object", "container"])
@pytest.mark.parametrize("reach_error_std", [0.0, 0.003])
@pytest.mark.parametrize("spread", [0.0, 0.002, 0.01, 0.03])
def test_module_loss_is_the_plain_formula(q, kind, reach_error_std, spread):
    rng = np.random.default_rng(int(spread * 1e4) + (kind == "container"))
    success = SuccessModel(0.01, reach_error_std, release_offset=(0.01, -0.005))
    particles = np.array([0.4, -0.2]) + spread * rng.standard_normal((400, 2))
    weights = rng.uniform(0.0, 1.0, 400)
    loss = sb.module_loss(q, sb.acting_state(kind), particles, weights, kind, success)
    expected = reference_module_loss(q, sb.acting_state(kind), particles, weights, kind, success)
    assert loss == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert loss >= 0.0
