"""qlearn/losses.py: values worked by hand, gradients by finite differences."""

import numpy as np
import pytest

from qlearn.gradcheck import numerical_gradient, relative_error
from qlearn.losses import huber_loss, mse_loss


def test_mse_hand_worked():
    loss, d = mse_loss(np.array([1.0, 2.0, 4.0]), np.array([0.0, 2.0, 1.0]))
    assert loss == pytest.approx((1 + 0 + 9) / 3)
    np.testing.assert_allclose(d, [2 / 3, 0.0, 2.0])


@pytest.mark.parametrize(
    "d, expected_loss, expected_grad",
    [
        (0.5, 0.125, 0.5),  # below delta: 0.5 d^2, gradient d
        (1.0, 0.5, 1.0),  # at delta: both branches agree
        (3.0, 2.5, 1.0),  # above: delta (|d| - delta/2), gradient clipped to delta
        (-3.0, 2.5, -1.0),
    ],
)
def test_huber_at_below_and_above_delta(d, expected_loss, expected_grad):
    loss, grad = huber_loss(np.array([d]), np.array([0.0]), delta=1.0)
    assert loss == pytest.approx(expected_loss)
    assert grad[0] == pytest.approx(expected_grad)


def test_huber_with_other_delta():
    loss, grad = huber_loss(np.array([5.0]), np.array([1.0]), delta=2.0)
    assert loss == pytest.approx(2.0 * (4.0 - 1.0)) and grad[0] == pytest.approx(2.0)


@pytest.mark.parametrize("loss_fn", [mse_loss, huber_loss])
def test_weighted_loss_is_the_hand_computed_weighted_mean(loss_fn):
    pred, target = np.array([0.5, 3.0, -2.0]), np.array([0.0, 0.0, 0.0])
    w = np.array([1.0, 0.5, 0.25])
    per_sample = [loss_fn(pred[i : i + 1], target[i : i + 1])[0] for i in range(3)]
    loss, grad = loss_fn(pred, target, weights=w)
    assert loss == pytest.approx(np.sum(w * per_sample) / 3)
    unweighted_grad = loss_fn(pred, target)[1]
    np.testing.assert_allclose(grad, w * unweighted_grad)


@pytest.mark.parametrize("loss_fn", [mse_loss, huber_loss])
def test_loss_gradients_match_finite_differences(loss_fn):
    rng = np.random.default_rng(0)
    pred = rng.normal(scale=2.0, size=8)
    pred[np.abs(np.abs(pred) - 1.0) < 0.05] += 0.2  # off Huber's kink at |d| = 1
    target, w = np.zeros(8), rng.uniform(0.1, 1.0, 8)
    _, grad = loss_fn(pred, target, weights=w)
    numeric = numerical_gradient(lambda: loss_fn(pred, target, weights=w)[0], pred)
    assert relative_error(grad, numeric) < 1e-6


def test_bad_weights_and_delta_are_refused():
    with pytest.raises(ValueError, match=r"weights have shape \(2,\)"):
        mse_loss(np.zeros(3), np.zeros(3), weights=np.ones(2))
    with pytest.raises(ValueError, match="delta=0"):
        huber_loss(np.zeros(3), np.zeros(3), delta=0)
