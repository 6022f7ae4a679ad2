"""qlearn/dqn_agent.py: the agent is the network its config describes, acts greedily on the
online net by default, and its update regresses on the loss, weights, discount and chooser
the config and the batch name, each against a value worked outside the agent.

(The agent's older tests, from before it had its own module, are in tests/test_dqn.py.)"""

import numpy as np
import pytest

from qlearn.bellman import categorical_projection
from qlearn.dqn import DQNAgent, DQNConfig
from qlearn.losses import cross_entropy_loss, quantile_huber_loss
from qlearn.noisy import noisy_layers
from qlearn.replay import Batch

TINY = dict(hidden=[8], batch_size=4, learning_starts=0, n_step=1)


def agent_of(seed=0, **settings):
    """3 inputs, 8 hidden units, 2 actions."""
    return DQNAgent(3, 2, DQNConfig(**(TINY | settings)), np.random.default_rng(seed))


def batch_of(rng, n=6, **fields):
    return Batch(
        obs=rng.normal(size=(n, 3)).astype(np.float32),
        action=rng.integers(2, size=n),
        reward=rng.normal(size=n).astype(np.float32),
        next_obs=rng.normal(size=(n, 3)).astype(np.float32),
        terminated=(np.arange(n) == 1).astype(np.float32),  # row 1 terminal
        indices=np.arange(n),
    )._replace(**fields)


def forward(net, x):
    """A plain (not dueling, not noisy) net's output by matrix algebra: W, b per Dense."""
    w1, b1, w2, b2 = net.params
    return np.maximum(x @ w1 + b1, 0) @ w2 + b2


def perturb(net, seed, scale=1.0):
    rng = np.random.default_rng(seed)
    for p in net.params:
        p += rng.normal(scale=scale, size=p.shape).astype(p.dtype)


def softmax(logits):
    e = np.exp(logits - logits.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


# -- the network the config describes ----------------------------------------------------


@pytest.mark.parametrize("distributional", ["none", "c51"])
def test_every_dense_layer_takes_the_configured_init(distributional):
    # pytorch (the default): W, b ~ U(-k, k), k = 1 / sqrt(fan-in); "he" and "glorot" set
    # b = 0. Hidden layer: 3 inputs; the head: 8.
    agent = agent_of(distributional=distributional, atoms=5)
    w1, b1, w2, b2 = agent.online.params
    for w, b, fan_in in ((w1, b1, 3), (w2, b2, 8)):
        k = 1 / np.sqrt(fan_in)
        assert np.abs(w).max() <= k and np.abs(b).max() <= k
        assert np.all(b != 0), "a zero bias: not pytorch's init"
    glorot = agent_of(distributional=distributional, atoms=5, init="glorot")
    assert all(np.all(b == 0) for b in glorot.online.params[1::2])
    assert np.abs(glorot.online.params[0]).max() <= np.sqrt(6 / (3 + 8))


@pytest.mark.parametrize(
    "settings, n_params",
    [
        ({}, 3 * 8 + 8 + 8 * 2 + 2),  # hidden, then one Q per action: 50
        ({"dueling": True}, 3 * 8 + 8 + (8 + 1) + (8 * 2 + 2)),  # V and A streams: 59
        ({"distributional": "c51", "atoms": 5}, 32 + 8 * 10 + 10),  # 2 x 5 logits: 122
        ({"distributional": "c51", "atoms": 5, "dueling": True}, 32 + 8 * 5 + 5 + 90),
        # noisy: mu and sigma for every weight and bias
        ({"noisy": True, "dueling": True}, 2 * 32 + 2 * 9 + 2 * 18),
    ],
    ids=["plain", "dueling", "c51", "c51 dueling", "noisy dueling"],
)
def test_the_network_has_the_parameters_counted_by_hand(settings, n_params):
    agent = agent_of(**settings)
    assert agent.online.flat_params.size == agent.target.flat_params.size == n_params


def test_the_c51_support_spans_the_configured_atoms_from_v_min_to_v_max():
    agent = agent_of(distributional="c51", atoms=5, v_min=-2.0, v_max=6.0)
    np.testing.assert_array_equal(agent.head.support, [-2.0, 0.0, 2.0, 4.0, 6.0])
    out = agent.online.predict(np.zeros((1, 3), np.float32))
    assert out.shape == (1, 2, 5)  # (B, A, atoms)


def test_each_noisy_sigma_starts_at_sigma0_over_the_square_root_of_its_fan_in():
    agent = agent_of(noisy=True, sigma0=0.3)
    layers = noisy_layers(agent.online)
    assert len(layers) == 2
    for layer, fan_in in zip(layers, (3, 8)):
        np.testing.assert_allclose(layer.W_sigma, 0.3 / np.sqrt(fan_in), rtol=1e-6)
        np.testing.assert_allclose(layer.b_sigma, 0.3 / np.sqrt(fan_in), rtol=1e-6)


def test_the_target_starts_as_a_copy_of_the_online_net_whatever_tau():
    agent = agent_of(tau=0.1)  # a Polyak tau: the first sync is a copy all the same
    np.testing.assert_array_equal(agent.target.flat_params, agent.online.flat_params)
    assert agent.target is not agent.online


# -- acting ----------------------------------------------------------------------------


def test_act_without_an_epsilon_is_greedy_and_draws_nothing():
    agent = agent_of()
    perturb(agent.online, 1)
    obs = np.random.default_rng(2).normal(size=(40, 3)).astype(np.float32)
    state = agent.rng.bit_generator.state
    acted = [agent.act(o) for o in obs]
    np.testing.assert_array_equal(acted, forward(agent.online, obs).argmax(axis=1))
    assert agent.rng.bit_generator.state == state


def test_a_c51_agents_q_is_the_mean_of_its_distribution_and_it_acts_on_it():
    agent = agent_of(distributional="c51", atoms=5, v_min=-2.0, v_max=2.0)
    perturb(agent.online, 3, scale=2.0)
    obs = np.random.default_rng(4).normal(size=(40, 3)).astype(np.float32)
    logits = agent.online.predict(obs)  # (40, 2, 5)
    q = softmax(logits.astype(np.float64)) @ np.linspace(-2, 2, 5)  # sum_i p_i z_i
    np.testing.assert_allclose(agent.q_values(obs), q, rtol=1e-5, atol=1e-6)
    # the greedy action by the mean, which here differs from the largest logit's action
    by_logit = logits.max(axis=2).argmax(axis=1)
    assert (q.argmax(axis=1) != by_logit).any()
    np.testing.assert_array_equal([agent.act(o) for o in obs], q.argmax(axis=1))


def test_a_noisy_agents_greedy_action_is_the_argmax_of_its_mean_weights_net():
    agent = agent_of(noisy=True, sigma0=2.0)  # large noise: noisy and mean nets disagree
    obs = np.random.default_rng(5).normal(size=(60, 3)).astype(np.float32)
    (l1, l2) = noisy_layers(agent.online)
    h = np.maximum(obs @ l1.W_mu + l1.b_mu, 0)
    mean_best = (h @ l2.W_mu + l2.b_mu).argmax(axis=1)  # the mu weights alone, by hand
    noisy_best = agent.online.predict(obs).argmax(axis=1)  # the current noise
    assert (mean_best != noisy_best).any()  # the test can tell the two apart
    np.testing.assert_array_equal([agent.greedy_action(o) for o in obs], mean_best)
    assert not any(layer.mean_weights for layer in noisy_layers(agent.online))


# -- the update --------------------------------------------------------------------------


def test_a_huber_agent_regresses_with_the_huber_loss():
    # TD errors past delta = 1: Huber is |d| - 1/2 there, mse d^2
    agent = agent_of(loss="huber")
    batch = batch_of(np.random.default_rng(6))._replace(reward=np.full(6, 30.0, np.float32))
    q_sa = forward(agent.online, batch.obs)[np.arange(6), batch.action]
    y = 30.0 + 0.99 * (1 - batch.terminated) * forward(agent.target, batch.next_obs).max(1)
    loss, td = agent.update(batch)
    np.testing.assert_allclose(td, y - q_sa, rtol=1e-5)
    assert np.abs(td).min() > 1
    assert loss == pytest.approx(np.mean(np.abs(y - q_sa) - 0.5), rel=1e-5)


@pytest.mark.parametrize("loss_name", ["mse", "huber"])
def test_importance_weights_scale_each_rows_loss(loss_name):
    agent = agent_of(loss=loss_name)
    rng = np.random.default_rng(7)
    w = np.array([0.1, 1.0, 0.5, 0.25, 0.8, 0.05], np.float32)
    batch = batch_of(rng, weights=w)
    d = agent.targets(batch) - forward(agent.online, batch.obs)[np.arange(6), batch.action]
    per_row = d**2 if loss_name == "mse" else np.where(abs(d) <= 1, d**2 / 2, abs(d) - 0.5)
    loss, _ = agent.update(batch)
    assert loss == pytest.approx(np.mean(w * per_row), rel=1e-5)


def test_a_weighted_c51_update_is_the_weighted_mean_of_the_rows_cross_entropies():
    agent = agent_of(distributional="c51", atoms=5, v_min=-2.0, v_max=2.0)
    w = np.array([0.1, 1.0, 0.5, 0.25, 0.8, 0.05], np.float32)
    batch = batch_of(np.random.default_rng(8), weights=w)
    m = agent.distributional_targets(batch)  # (B, atoms): tested in test_dqn.py
    logits = agent.online.predict(batch.obs)[np.arange(6), batch.action]  # (B, atoms)
    ce = -(m * np.log(softmax(logits.astype(np.float64)))).sum(axis=1)  # (B,)
    loss, priorities = agent.update(batch)
    assert loss == pytest.approx(np.mean(w * ce), rel=1e-5)
    np.testing.assert_allclose(priorities, ce, rtol=1e-5)  # unweighted, per row


def quantile_huber_by_loops(theta, targets, kappa):
    """Dabney et al. 2018 eq. 9-10, one row: (1/M) sum_i sum_j |tau_i - 1{u<0}| L_kappa(u)."""
    n, total = len(theta), 0.0
    for i, th in enumerate(theta):
        tau = (2 * i + 1) / (2 * n)
        for t in targets:
            u = t - th
            huber = 0.5 * u * u if abs(u) <= kappa else kappa * (abs(u) - kappa / 2)
            total += abs(tau - (u < 0)) * huber
    return total / len(targets)


def test_a_qr_update_takes_the_configured_kappa_and_the_target_by_hand():
    agent = agent_of(distributional="qr", quantiles=3, kappa=0.25)
    perturb(agent.online, 9)
    batch = batch_of(np.random.default_rng(10))._replace(
        reward=np.array([2.0, -1.0, 0.5, 3.0, -2.0, 1.0], np.float32)
    )
    theta_next = agent.target.predict(batch.next_obs)  # (B, A, N)
    a_star = theta_next.mean(axis=2).argmax(axis=1)
    y = (
        batch.reward[:, None]
        + 0.99 * (1 - batch.terminated[:, None]) * theta_next[np.arange(6), a_star]
    )
    theta = agent.online.predict(batch.obs)[np.arange(6), batch.action]  # (B, N)
    expected = np.mean([quantile_huber_by_loops(theta[b], y[b], 0.25) for b in range(6)])
    loss, td = agent.update(batch)  # computes its own targets
    assert loss == pytest.approx(expected, rel=1e-5)
    np.testing.assert_allclose(td, y.mean(axis=1) - theta.mean(axis=1), rtol=1e-5, atol=1e-6)


def test_a_qr_target_discounts_each_row_by_its_stored_gamma_m():
    agent = agent_of(distributional="qr", quantiles=3)
    discount = np.array([0.5, 0.9, 0.25, 1.0, 0.0, 0.81], np.float32)  # gamma^m per row
    batch = batch_of(np.random.default_rng(11), discount=discount)
    theta_next = agent.target.predict(batch.next_obs)
    a_star = theta_next.mean(axis=2).argmax(axis=1)
    chosen = theta_next[np.arange(6), a_star]  # (B, N)
    expected = batch.reward[:, None] + (discount * (1 - batch.terminated))[:, None] * chosen
    np.testing.assert_allclose(agent.distributional_targets(batch), expected, rtol=1e-6)


@pytest.mark.parametrize("distributional", ["c51", "qr"])
def test_double_distributional_targets_choose_a_star_by_the_online_nets_q(distributional):
    agent = agent_of(distributional=distributional, atoms=5, quantiles=3, double=True)
    perturb(agent.online, 12, scale=2.0)  # an online net that disagrees with the target
    batch = batch_of(np.random.default_rng(13), n=60)
    online, target = agent.online.predict(batch.next_obs), agent.target.predict(batch.next_obs)
    rows = np.arange(60)
    if distributional == "c51":
        support = agent.head.support.astype(np.float64)
        a_online = (softmax(online.astype(np.float64)) @ support).argmax(axis=1)
        a_target = (softmax(target.astype(np.float64)) @ support).argmax(axis=1)
        expected = categorical_projection(  # test_bellman.py checks it by hand
            batch.reward, softmax(target)[rows, a_online], batch.terminated, 0.99, support
        )
    else:  # r + gamma (1 - terminated) theta_target(s', a*_online)
        a_online, a_target = online.mean(axis=2).argmax(1), target.mean(axis=2).argmax(1)
        bootstrap = 0.99 * (1 - batch.terminated[:, None]) * target[rows, a_online]
        expected = batch.reward[:, None] + bootstrap
    assert (a_online != a_target).any()  # the test can tell the two choosers apart
    y = agent.distributional_targets(batch)
    np.testing.assert_allclose(y, expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("distributional", ["c51", "qr"])
def test_a_distributional_update_backpropagates_the_float32_loss_gradient_bit_for_bit(
    distributional,
):
    # dL/dout on the taken actions, zeros elsewhere, in the net's float32: the losses'
    # gradients (test_losses.py checks them by hand and by differences), backpropagated
    # through an identical net; a float64 dout would change the float32 gradients' last bits.
    agent = agent_of(distributional=distributional, atoms=5, quantiles=3, grad_clip=0.0)
    reference = agent_of(distributional=distributional, atoms=5, quantiles=3, grad_clip=0.0)
    batch = batch_of(np.random.default_rng(15))
    y = agent.distributional_targets(batch)
    out = reference.online.forward(batch.obs)
    rows = np.arange(6)
    loss = cross_entropy_loss if distributional == "c51" else quantile_huber_loss
    d = loss(out[rows, batch.action], y)[1]
    assert d.dtype == np.float32
    dout = np.zeros(out.shape, np.float32)
    dout[rows, batch.action] = d
    reference.online.backward(dout)
    agent.update(batch, y=y)
    assert agent.online.flat_grads.dtype == np.float32
    np.testing.assert_array_equal(agent.online.flat_grads, reference.online.flat_grads)
