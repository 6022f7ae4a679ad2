"""qlearn/noisy.py: the noisy layer against Fortunato et al. 2018's formulas, written out
here independently, and its backward pass against centred finite differences in float64 at
fixed noise."""

import numpy as np
import pytest

from qlearn.distributional import build_net
from qlearn.gradcheck import check_layer
from qlearn.nn import hard_update
from qlearn.noisy import NoisyDense, mean_weights, noisy_layers, reset_noise

TOL = 1e-6


def assert_gradients_match(errors):
    bad = {k: v for k, v in errors.items() if not v < TOL}
    assert not bad, f"relative error (mine vs finite differences) above {TOL}: {bad}"


def f(x):
    return np.sign(x) * np.sqrt(np.abs(x))


def test_noisy_forward_is_mu_plus_sigma_times_factorised_noise_drawn_in_then_out():
    layer = NoisyDense(5, 3, rng=np.random.default_rng(0), dtype=np.float64)
    layer.W_sigma[...] = np.random.default_rng(9).uniform(0.1, 1.0, (5, 3))  # not constant
    layer.reset_noise(np.random.default_rng(1))
    draws = np.random.default_rng(1)
    eps_in, eps_out = f(draws.standard_normal(5)), f(draws.standard_normal(3))
    w = layer.W_mu + layer.W_sigma * np.outer(eps_in, eps_out)  # Fortunato et al. eq. 11
    b = layer.b_mu + layer.b_sigma * eps_out
    x = np.random.default_rng(2).normal(size=(4, 5))
    np.testing.assert_allclose(layer.forward(x), x @ w + b, rtol=1e-12)
    np.testing.assert_array_equal(layer.predict(x), layer.forward(x))


def test_backward_uses_its_forwards_weights_whatever_predict_does_in_between():
    # an acting step between an update's forward and backward may draw new noise and
    # predict: the gradient of the input must still be dy @ W.T of the forward's W
    layer = NoisyDense(5, 3, rng=np.random.default_rng(0), dtype=np.float64)
    x, dy = np.random.default_rng(2).normal(size=(4, 5)), np.ones((4, 3))
    layer.forward(x)
    w = layer.W_mu + layer.W_sigma * layer.eps_W  # by hand, at the forward's noise
    layer.reset_noise(np.random.default_rng(7))
    layer.predict(x)
    np.testing.assert_allclose(layer.backward(dy), dy @ w.T, rtol=1e-12)


def test_noisy_init_draws_mu_on_the_fan_in_and_sets_sigma_to_sigma0_over_sqrt_p():
    layer = NoisyDense(400, 300, rng=np.random.default_rng(3))
    bound = 1 / np.sqrt(400)  # p = in_features = 400, not 300
    assert np.abs(layer.W_mu).max() <= bound and np.abs(layer.b_mu).max() <= bound
    assert layer.W_mu.std() == pytest.approx(bound / np.sqrt(3), rel=0.02)  # U[-l, l]
    np.testing.assert_array_equal(layer.W_sigma, np.float32(0.5 / np.sqrt(400)))
    np.testing.assert_array_equal(layer.b_sigma, np.float32(0.5 / np.sqrt(400)))
    other = NoisyDense(400, 300, rng=np.random.default_rng(3), sigma0=0.1)
    np.testing.assert_array_equal(other.b_sigma, np.float32(0.1 / 20))


@pytest.mark.parametrize("mean", [False, True])
def test_noisy_gradients_of_mu_sigma_and_the_input_at_fixed_noise(mean):
    rng = np.random.default_rng(4)
    layer = NoisyDense(6, 4, rng=rng, dtype=np.float64)
    for p in layer.params:
        p += 0.3 * rng.normal(size=p.shape)  # sigma of either sign, not all equal
    layer.mean_weights = mean
    errors = check_layer(layer, rng.normal(size=(5, 6)), rng)
    assert set(errors) == {"x", "param0", "param1", "param2", "param3"}
    assert_gradients_match(errors)
    if mean:  # sigma takes no part: its gradient is 0 (the difference is 0 too)
        assert not layer.dW_sigma.any() and not layer.db_sigma.any()


def test_reset_noise_draws_new_noise_from_the_generator_it_is_given_and_nothing_else():
    layer = NoisyDense(3, 2, rng=np.random.default_rng(5), dtype=np.float64)
    x = np.ones((1, 3))
    first = layer.predict(x)
    np.testing.assert_array_equal(layer.predict(x), first)  # fixed between resets
    layer.reset_noise(np.random.default_rng(6))
    second = layer.predict(x)
    assert np.abs(second - first).min() > 0
    layer.reset_noise(np.random.default_rng(6))  # the same generator state: the same noise
    np.testing.assert_array_equal(layer.predict(x), second)


def test_mean_weights_mode_is_x_at_w_mu_plus_b_mu_and_is_restored_afterwards():
    net = build_net([3, 8, 2], rng=np.random.default_rng(7), noisy=True, dtype=np.float64)
    x = np.random.default_rng(8).normal(size=(4, 3))
    noisy = net.predict(x)
    first, last = net.layers[0], net.layers[-1].streams[0]
    expected = np.maximum(x @ first.W_mu + first.b_mu, 0) @ last.W_mu + last.b_mu
    with mean_weights(net):
        np.testing.assert_allclose(net.predict(x), expected, rtol=1e-12)
    np.testing.assert_array_equal(net.predict(x), noisy)


def test_noisy_parameters_live_in_the_flat_vector_and_a_target_copy_keeps_its_own_noise():
    rng = np.random.default_rng(9)
    online = build_net([4, 8, 8, 3], rng=rng, noisy=True, dueling=True)
    target = build_net([4, 8, 8, 3], rng=rng, noisy=True, dueling=True)
    n = sum(p.size for p in online.params)
    assert online.flat_params.size == n and len(noisy_layers(online)) == 4  # 2 hidden, V, A
    assert all(np.shares_memory(p, online.flat_params) for p in online.params)
    hard_update([target.flat_params], [online.flat_params])  # copies mu and sigma only
    x = np.ones((2, 4), np.float32)
    assert np.abs(online.predict(x) - target.predict(x)).max() > 1e-4  # its own noise
    with mean_weights(online), mean_weights(target):
        np.testing.assert_array_equal(online.predict(x), target.predict(x))
    reset_noise(online, np.random.default_rng(10))
    reset_noise(target, np.random.default_rng(10))
    np.testing.assert_array_equal(online.predict(x), target.predict(x))


def test_sigma0_0_is_a_layer_without_noise_and_a_negative_infinite_or_nan_sigma0_is_refused():
    layer = NoisyDense(3, 2, rng=np.random.default_rng(11), sigma0=0.0, dtype=np.float64)
    assert not layer.W_sigma.any() and not layer.b_sigma.any()
    x = np.random.default_rng(12).normal(size=(2, 3))
    np.testing.assert_array_equal(layer.forward(x), x @ layer.W_mu + layer.b_mu)
    for bad in (-0.5, np.inf, np.nan):
        with pytest.raises(ValueError, match=f"^sigma0={bad!r} must be a finite number >= 0$"):
            NoisyDense(3, 2, rng=np.random.default_rng(0), sigma0=bad)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_every_array_of_a_layer_is_in_its_dtype_and_float32_gradients_match_float64(dtype):
    layer = NoisyDense(5, 3, rng=np.random.default_rng(13), dtype=dtype)
    arrays = [*layer.params, *layer.grads, layer.eps_W, layer.eps_b]
    assert layer.dtype == dtype and {a.dtype for a in arrays} == {np.dtype(dtype)}
    rng = np.random.default_rng(14)
    x, dy = rng.normal(size=(4, 5)).astype(dtype), rng.normal(size=(4, 3)).astype(dtype)
    y, dx = layer.forward(x), layer.backward(dy)
    assert y.dtype == dx.dtype == layer.predict(x).dtype == dtype
    # the formulas of the module docstring, in float64 on the same numbers
    w_wide = layer.W_mu.astype(np.float64) + layer.W_sigma * layer.eps_W.astype(np.float64)
    dw = x.T.astype(np.float64) @ dy
    tol = dict(rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(layer.dW_mu, dw, **tol, err_msg="dW_mu = x.T @ dy")
    np.testing.assert_allclose(layer.dW_sigma, dw * layer.eps_W, **tol, err_msg="dW * eps_W")
    np.testing.assert_allclose(layer.db_mu, dy.sum(0, dtype=np.float64), **tol)
    np.testing.assert_allclose(layer.db_sigma, dy.sum(0, dtype=np.float64) * layer.eps_b, **tol)
    np.testing.assert_allclose(dx, dy.astype(np.float64) @ w_wide.T, **tol, err_msg="dy @ W.T")


@pytest.mark.parametrize("dy_dtype", [np.float32, np.float64])
def test_a_float64_input_into_a_float32_noisy_layer_still_backpropagates(dy_dtype):
    # as Dense: the forward computes in float64, and backward casts into the float32 grads
    rng = np.random.default_rng(15)
    layer = NoisyDense(4, 3, rng=rng)
    x = rng.normal(size=(6, 4))  # float64
    layer.forward(x)
    dy = rng.normal(size=(6, 3)).astype(dy_dtype)
    layer.backward(dy)
    assert {g.dtype for g in layer.grads} == {np.dtype(np.float32)}
    np.testing.assert_allclose(layer.dW_mu, x.T @ dy.astype(np.float64), rtol=1e-5)
    np.testing.assert_allclose(layer.db_mu, dy.astype(np.float64).sum(0), rtol=1e-5)


def test_backward_before_forward_is_refused_naming_the_layer():
    layer = NoisyDense(2, 2, rng=np.random.default_rng(16))
    with pytest.raises(ValueError, match=r"^NoisyDense\.backward\(dy\) called before forward"):
        layer.backward(np.ones((1, 2), np.float32))
