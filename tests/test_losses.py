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


def test_weighted_loss_on_b_by_k_predictions_hand_worked():
    # One weight per sample (row), shared by its k = 2 columns; N = 4 elements.
    # d = [[1, 2], [3, -1]], w = [1, 0.5]:
    #   mse   = (1 * (1 + 4) + 0.5 * (9 + 1)) / 4 = 2.5,  grad = 2 w d / 4
    #   huber = (1 * (0.5 + 1.5) + 0.5 * (2.5 + 0.5)) / 4 = 0.875,  grad = w clip(d, -1, 1) / 4
    pred, target, w = np.array([[1.0, 2.0], [3.0, -1.0]]), np.zeros((2, 2)), np.array([1.0, 0.5])
    for loss_fn, expected_loss, expected_grad in [
        (mse_loss, 2.5, [[0.5, 1.0], [0.75, -0.25]]),
        (huber_loss, 0.875, [[0.25, 0.25], [0.125, -0.125]]),
    ]:
        loss, grad = loss_fn(pred, target, weights=w)
        name = loss_fn.__name__
        assert loss == pytest.approx(expected_loss), f"{name}: {loss} vs {expected_loss} by hand"
        np.testing.assert_allclose(grad, expected_grad, err_msg=f"{name}: mine vs by hand")


@pytest.mark.parametrize("loss_fn", [mse_loss, huber_loss])
def test_float32_predictions_keep_a_float32_gradient_even_with_float64_weights(loss_fn):
    # The network is float32; prioritized replay's weights come as float64. Hand-worked as
    # above: d = [1, 3], w = [1, 0.5], N = 2: mse grad = 2 w d / 2 = [1, 1.5], huber
    # grad = w clip(d) / 2 = [0.5, 0.25].
    pred, target = np.array([1.0, 3.0], np.float32), np.zeros(2, np.float32)
    expected = {"mse_loss": [1.0, 1.5], "huber_loss": [0.5, 0.25]}[loss_fn.__name__]
    for weights in (None, np.array([1.0, 0.5])):
        _, grad = loss_fn(pred, target, weights=weights)
        assert grad.dtype == np.float32, f"weights {weights}: dtype {grad.dtype}, not float32"
    np.testing.assert_allclose(grad, expected, rtol=1e-7)


def test_integer_predictions_and_targets_give_float_losses_and_gradients():
    # Integer arrays are differences in float64, not integer arithmetic: the same numbers
    # as test_mse_hand_worked, and huber d = [3, 0]: (2.5 + 0) / 2 = 1.25, grad [0.5, 0].
    loss, grad = mse_loss(np.array([1, 2, 4]), np.array([0, 2, 1]))
    assert loss == pytest.approx(10 / 3) and grad.dtype == np.float64, (loss, grad.dtype)
    np.testing.assert_allclose(grad, [2 / 3, 0.0, 2.0])
    loss, grad = huber_loss(np.array([3, 0]), np.array([0, 0]))
    assert loss == pytest.approx(1.25) and grad.dtype == np.float64, (loss, grad.dtype)
    np.testing.assert_allclose(grad, [0.5, 0.0])


def test_weights_of_the_wrong_shape_for_b_by_k_and_an_infinite_delta_are_refused():
    with pytest.raises(ValueError, match=r"^weights have shape \(2, 2\); expected one per "):
        mse_loss(np.zeros((2, 2)), np.zeros((2, 2)), weights=np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"expected one per sample \(3,\)$"):
        huber_loss(np.zeros((3, 2)), np.zeros((3, 2)), weights=np.ones(2))
    with pytest.raises(ValueError, match="delta=inf must be a finite number > 0"):
        huber_loss(np.zeros(3), np.zeros(3), delta=np.inf)
