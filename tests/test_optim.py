"""qlearn/optim.py: Adam against Algorithm 1 worked by hand; learning a small problem."""

import numpy as np
import pytest

from qlearn.losses import mse_loss
from qlearn.nn import MLP
from qlearn.optim import SGD, Adam, clip_grad_norm


def test_sgd_step():
    p = [np.array([1.0, 2.0])]
    SGD(p, lr=0.1).step([np.array([10.0, -5.0])])
    np.testing.assert_allclose(p[0], [0.0, 2.5])


def test_adam_three_steps_against_algorithm_1_by_hand():
    lr, b1, b2, eps = 0.01, 0.9, 0.999, 1e-8
    p = [np.array([0.5])]
    opt = Adam(p, lr=lr, beta1=b1, beta2=b2, eps=eps)
    grads = [2.0, -1.0, 4.0]
    # Algorithm 1, written out for one scalar:
    theta, m, v = 0.5, 0.0, 0.0
    for t, g in enumerate(grads, start=1):
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        m_hat, v_hat = m / (1 - b1 ** t), v / (1 - b2 ** t)
        theta -= lr * m_hat / (np.sqrt(v_hat) + eps)
        opt.step([np.array([g])])
        assert p[0][0] == pytest.approx(theta, rel=1e-12, abs=1e-12), f"step {t}"
    # and the first step, by hand: m_hat = g, v_hat = g^2 -> 0.5 - 0.01 * 2 / 2
    assert theta < 0.5


def test_adam_first_step_moves_by_lr_whatever_the_gradient_scale():
    for scale in (1e-4, 1.0, 1e4):
        p = [np.zeros(3)]
        Adam(p, lr=0.003).step([scale * np.array([1.0, -2.0, 0.5])])
        np.testing.assert_allclose(np.abs(p[0]), 0.003, rtol=1e-3)


def test_adam_minimises_a_quadratic():
    target = np.array([3.0, -1.0, 0.5])
    p = [np.zeros(3)]
    opt = Adam(p, lr=0.05)
    for _ in range(2000):
        opt.step([2 * (p[0] - target)])                 # gradient of ||p - target||^2
    np.testing.assert_allclose(p[0], target, atol=1e-3)


def test_adam_state_round_trip_continues_identically():
    rng = np.random.default_rng(0)
    grads = [[rng.normal(size=(2, 2))] for _ in range(6)]
    p1 = [np.ones((2, 2))]
    a = Adam(p1)
    for g in grads[:3]:
        a.step(g)
    p2 = [p1[0].copy()]
    b = Adam(p2)
    b.load_state({k: v.copy() for k, v in a.state().items()})
    for g in grads[3:]:
        a.step(g)
        b.step(g)
    np.testing.assert_array_equal(p1[0], p2[0])


def test_clip_grad_norm():
    grads = [np.array([3.0]), np.array([4.0])]
    assert clip_grad_norm(grads, 10.0) == pytest.approx(5.0)
    np.testing.assert_allclose([grads[0][0], grads[1][0]], [3.0, 4.0])   # under: untouched
    clip_grad_norm(grads, 1.0)
    np.testing.assert_allclose([grads[0][0], grads[1][0]], [0.6, 0.8])


def test_mlp_with_adam_fits_a_sine():
    rng = np.random.default_rng(0)
    x = rng.uniform(-np.pi, np.pi, (256, 1))
    y = np.sin(x)
    net = MLP([1, 32, 32, 1], rng=rng, dtype=np.float64)
    opt = Adam(net.params, lr=3e-3)
    for _ in range(1500):
        loss, dpred = mse_loss(net.forward(x), y)
        net.backward(dpred)
        opt.step(net.grads)
    assert loss < 2e-3, f"sine fit MSE {loss:.4f} (stated bar 2e-3)"


def test_bad_learning_rates_are_refused():
    with pytest.raises(ValueError, match="lr=0"):
        Adam([np.zeros(1)], lr=0)
    with pytest.raises(ValueError, match="lr=-1"):
        SGD([np.zeros(1)], lr=-1)
    with pytest.raises(ValueError, match="beta1=1.0"):
        Adam([np.zeros(1)], beta1=1.0)
