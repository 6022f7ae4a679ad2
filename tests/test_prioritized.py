"""qlearn/prioritized.py: the sum tree against brute force, sampling against
p^alpha / sum p^alpha, importance weights against Schaul et al. 2016's formula."""

import numpy as np
import pytest

from qlearn.dqn import DQNAgent, DQNConfig
from qlearn.prioritized import PrioritizedReplayBuffer, SumTree


def brute_force_find(values, u):
    """The leaf whose cumulative-sum interval holds u: the definition, written plainly."""
    return int(np.searchsorted(np.cumsum(values), u, side="right"))


@pytest.mark.parametrize("capacity", [1, 5, 8, 13])
def test_sum_tree_totals_and_prefix_search_match_brute_force(capacity):
    rng = np.random.default_rng(capacity)
    tree = SumTree(capacity)
    values = rng.uniform(0.1, 5.0, capacity)
    tree.update(np.arange(capacity), values)
    assert tree.total == pytest.approx(values.sum())
    u = rng.uniform(0, values.sum(), 500)
    np.testing.assert_array_equal(tree.find(u), [brute_force_find(values, x) for x in u])


def test_sum_tree_leaves_are_the_capacity_rounded_up_to_a_power_of_two():
    for capacity, n in ((1, 1), (2, 2), (3, 4), (4, 4), (5, 8), (8, 8), (9, 16), (1000, 1024)):
        tree = SumTree(capacity)
        assert (tree.n, tree.tree.shape, tree.depth) == (n, (2 * n,), n.bit_length() - 1), (
            capacity,
            tree.n,
            tree.tree.shape,
        )


def test_sum_tree_finds_integer_prefix_masses_too():
    tree = SumTree(4)
    tree.update(np.arange(4), np.array([1.0, 2.0, 3.0, 4.0]))
    u = [0, 1, 3, 6, 9]
    assert (
        tree.find(u).tolist() == [brute_force_find([1, 2, 3, 4], x) for x in u] == [0, 1, 2, 3, 3]
    )
    assert u == [0, 1, 3, 6, 9]  # the caller's list untouched


def test_sum_tree_single_set_matches_batched_update():
    rng = np.random.default_rng(9)
    a, b = SumTree(11), SumTree(11)
    for _ in range(40):
        i, v = int(rng.integers(11)), float(rng.uniform(0, 2))
        a.set(i, v)
        b.update([i], [v])
        np.testing.assert_array_equal(a.tree, b.tree)


def test_sum_tree_updates_keep_every_inner_node_a_sum():
    rng = np.random.default_rng(0)
    tree = SumTree(10)
    values = np.zeros(10)
    for _ in range(50):
        idx = rng.integers(10, size=3)
        new = rng.uniform(0, 3, 3)
        tree.update(idx, new)
        values[idx] = new  # with duplicates the last write wins in both
        assert tree.total == pytest.approx(values.sum())
        inner = np.arange(1, tree.n)
        np.testing.assert_allclose(
            tree.tree[inner], tree.tree[2 * inner] + tree.tree[2 * inner + 1]
        )


def filled(capacity=6, alpha=0.6, seed=0):
    buf = PrioritizedReplayBuffer(capacity, (1,), rng=np.random.default_rng(seed), alpha=alpha)
    for t in range(capacity):
        buf.add([t], 0, float(t), [t + 1], False)
    return buf


def test_new_transitions_get_the_maximum_priority():
    buf = filled(4)
    np.testing.assert_array_equal(buf.tree.values(np.arange(4)), 1.0)  # p = 1 at first
    assert buf.max_priority == 1.0
    buf.update_priorities(np.array([0, 1]), np.array([3.0, 0.5]))
    i = buf.add([9], 1, 9.0, [10], False)  # overwrites slot 0
    assert i == 0
    assert buf.tree.values([0])[0] == pytest.approx((3.0 + 1e-6) ** 0.6)


def test_sampling_frequencies_match_p_alpha_over_sum():
    buf = filled(6, alpha=0.6, seed=1)
    td = np.array([0.1, 0.5, 1.0, 2.0, 4.0, 8.0])
    buf.update_priorities(np.arange(6), td)
    expected = (td + 1e-6) ** 0.6 / np.sum((td + 1e-6) ** 0.6)
    n_draws, batch = 4000, 32
    counts = np.zeros(6)
    for _ in range(n_draws):
        counts += np.bincount(buf.sample(batch).indices, minlength=6)
    freq = counts / counts.sum()
    # Stratified draws have at most multinomial variance; allow 5 standard errors.
    se = np.sqrt(expected * (1 - expected) / counts.sum())
    assert np.all(np.abs(freq - expected) < 5 * se), (freq, expected)


def test_importance_weights_equal_the_formula():
    buf = filled(5, alpha=0.7, seed=2)
    td = np.array([0.2, 1.0, 3.0, 0.05, 2.0])
    buf.update_priorities(np.arange(5), td)
    batch = buf.sample(16, beta=0.5)
    p_alpha = (td + 1e-6) ** 0.7
    prob = p_alpha / p_alpha.sum()
    w = (5 * prob[batch.indices]) ** -0.5
    np.testing.assert_allclose(batch.weights, w / w.max(), rtol=1e-5)
    assert batch.weights.max() == pytest.approx(1.0) and batch.weights.dtype == np.float32
    default = buf.sample(16)  # beta defaults to 0.4
    w = (5 * prob[default.indices]) ** -0.4
    np.testing.assert_allclose(default.weights, w / w.max(), rtol=1e-5)


def test_each_stratum_draws_its_own_uniform():
    # 4 equal leaves, batch 2: segment [0, 2) holds leaves 0-1, segment [2, 4) leaves 2-3.
    # Independent draws per segment give all four pairs; one shared draw only (0, 2), (1, 3).
    buf = filled(4, seed=7)
    pairs = {tuple(buf.sample(2).indices.tolist()) for _ in range(200)}
    assert pairs == {(0, 2), (0, 3), (1, 2), (1, 3)}, pairs


def test_obs_dtype_is_passed_on():
    buf = PrioritizedReplayBuffer(2, (2,), rng=np.random.default_rng(0), obs_dtype=np.uint8)
    assert buf.obs.dtype == buf.next_obs.dtype == np.uint8


def test_updated_priorities_are_abs_td_error_plus_eps():
    buf = filled(4, alpha=1.0)
    buf.update_priorities(np.array([1, 3]), np.array([-2.5, 0.0]))
    np.testing.assert_allclose(buf.tree.values([1, 3]), [2.5 + 1e-6, 1e-6])


def test_priorities_are_computed_in_float64_from_float32_td_errors():
    # The network's TD errors arrive as float32; |delta| + eps is formed in float64, so a
    # zero error gets exactly eps (float32 would round 1e-6 to 9.99999997e-07).
    buf = filled(3, alpha=1.0)
    buf.update_priorities(np.array([0, 1]), np.array([0.0, -0.3], np.float32))
    np.testing.assert_allclose(
        buf.tree.values([0, 1]), [1e-6, float(np.float32(0.3)) + 1e-6], rtol=1e-13, atol=0
    )


def test_a_single_transition_can_be_sampled_and_an_empty_buffer_cannot():
    buf = PrioritizedReplayBuffer(4, (1,), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="^cannot sample from an empty replay buffer$"):
        buf.sample(2)
    buf.add([5], 1, 5.0, [6], False)
    batch = buf.sample(3)
    np.testing.assert_array_equal(batch.indices, [0, 0, 0])
    np.testing.assert_array_equal(batch.weights, [1.0, 1.0, 1.0])


def test_alpha_zero_is_uniform():
    buf = filled(4, alpha=0.0)
    buf.update_priorities(np.arange(4), np.array([0.1, 1.0, 10.0, 100.0]))
    np.testing.assert_allclose(buf.tree.values(np.arange(4)), 1.0)


def test_never_samples_an_unwritten_slot():
    buf = PrioritizedReplayBuffer(16, (1,), rng=np.random.default_rng(3))
    for t in range(3):
        buf.add([t], 0, float(t), [t], False)
    for _ in range(200):
        assert buf.sample(8).indices.max() < 3


def manual_q(params, x):
    """Q-values of a 1-hidden-layer ReLU net by plain matrix algebra, independent of nn.py."""
    w1, b1, w2, b2 = params
    return np.maximum(x @ w1 + b1, 0) @ w2 + b2


def test_the_loss_uses_the_importance_weights_and_returns_the_td_errors():
    # Huber (delta = 1) written out: 0.5 d^2 for |d| <= 1, |d| - 0.5 beyond; the weighted
    # loss is mean_i w_i huber(d_i); d_i = y_i - Q(s_i, a_i) with y_i from the target net.
    rng = np.random.default_rng(4)
    agent = DQNAgent(1, 2, DQNConfig(hidden=[8], prioritized=True, loss="huber"), rng)
    for p in agent.target.params:  # a target net unlike the online one
        p += rng.normal(scale=1.0, size=p.shape).astype(p.dtype)
    buf = filled(6)
    buf.update_priorities(np.arange(6), np.array([0.1, 0.5, 1.0, 2.0, 4.0, 8.0]))
    batch = buf.sample(8, beta=0.4)
    rows = np.arange(8)
    y = batch.reward + 0.99 * (1 - batch.terminated) * manual_q(
        agent.target.params, batch.next_obs
    ).max(axis=1)
    d = y - manual_q(agent.online.params, batch.obs)[rows, batch.action]
    huber = np.where(np.abs(d) <= 1, 0.5 * d**2, np.abs(d) - 0.5)
    assert np.any(np.abs(d) > 1) and np.any(np.abs(d) <= 1), d  # both branches
    assert not np.allclose(batch.weights, 1.0)
    loss, td_errors = agent.update(batch)
    assert loss == pytest.approx(np.mean(batch.weights * huber), rel=1e-5), (
        loss,
        np.mean(batch.weights * huber),
    )
    np.testing.assert_allclose(td_errors, d, rtol=1e-5, atol=1e-6)


def test_state_round_trip_restores_the_tree_and_max_priority():
    a = filled(5, alpha=0.7, seed=3)
    a.update_priorities(np.array([0, 2, 4]), np.array([3.0, 0.2, 7.5]))
    b = PrioritizedReplayBuffer(5, (1,), rng=np.random.default_rng(3), alpha=0.7)
    b.load_state({k: v.copy() for k, v in a.state().items()})
    np.testing.assert_array_equal(b.tree.tree, a.tree.tree)
    assert b.max_priority == a.max_priority == pytest.approx(7.5 + 1e-6)
    b.add([9], 0, 9.0, [9], False)  # a new transition: max priority
    assert b.tree.values([0])[0] == pytest.approx((7.5 + 1e-6) ** 0.7)
    np.testing.assert_array_equal(b.reward, [9.0, 1.0, 2.0, 3.0, 4.0])


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="alpha=1.5"):
        PrioritizedReplayBuffer(4, (1,), rng=np.random.default_rng(0), alpha=1.5)
    with pytest.raises(ValueError, match="eps=0"):
        PrioritizedReplayBuffer(4, (1,), rng=np.random.default_rng(0), eps=0)


def test_a_prefix_sum_that_rounds_past_the_last_filled_leaf_still_draws_a_stored_slot():
    # 3 transitions in a 4-leaf tree (leaf 3 empty). For these priorities the descent for
    # the largest draw, u just below the total, rounds into the right subtree's empty leaf:
    # (p0 + p1) + p2 is rounded up, so u - (p0 + p1) >= p2. The draw must be clamped to the
    # last stored slot (2), whose interval u is in, with a finite weight, not slot 3 (a
    # zero transition of probability 0 and weight inf).
    class LargestDraw:
        """Generator.random's largest value, 1 - 2^-53, every time."""

        def random(self, n):
            return np.full(n, 1.0 - 2.0**-53)

    p = np.array([0.09800928294619439, 0.03991038346781411, 0.5858657783472914])
    buf = PrioritizedReplayBuffer(4, (1,), rng=LargestDraw(), alpha=1.0)
    for i in range(3):
        buf.add(np.array([i + 1.0]), 0, 0.0, np.zeros(1), False)
    buf.tree.update(np.arange(3), p)
    assert int(buf.tree.find(np.array([np.nextafter(buf.tree.total, 0)]))[0]) == 3  # the case
    batch = buf.sample(1, beta=1.0)
    assert batch.indices.tolist() == [2], f"drew slot {batch.indices}, the last stored is 2"
    assert batch.obs[0, 0] == 3.0 and np.isfinite(batch.weights).all(), batch


def test_beta_is_keyword_only_so_a_uniform_buffers_call_cannot_set_it():
    # ReplayBuffer.sample(64, 4) draws 4 batches; on a prioritized buffer it must not
    # quietly mean beta = 4 (weights (N P)^-4)
    buf = PrioritizedReplayBuffer(8, (1,), rng=np.random.default_rng(0))
    buf.add(np.zeros(1), 0, 1.0, np.zeros(1), False)
    with pytest.raises(TypeError):
        buf.sample(1, 4)


@pytest.mark.parametrize("value", [-1.0, np.nan, np.inf])
def test_a_leaf_that_is_negative_nan_or_infinite_is_refused_and_zero_is_not(value):
    tree = SumTree(4)
    with pytest.raises(ValueError) as refused:
        tree.set(0, value)
    assert str(refused.value) == f"SumTree value {value!r} must be a finite number >= 0"
    with pytest.raises(ValueError) as refused:
        tree.update([0, 1], [1.0, value])
    assert str(refused.value) == (
        f"SumTree values must be finite numbers >= 0; got {np.array([1.0, value])}"
    )
    assert tree.total == 0.0  # nothing was written
    tree.set(0, 0.0)
    tree.update([1, 2], [0.0, 2.0])
    assert tree.total == 2.0


@pytest.mark.parametrize("u", [-0.5, 3.0, 3.5, np.nan])
def test_a_prefix_mass_outside_zero_to_the_total_is_refused(u):
    tree = SumTree(4)
    tree.update([0, 1, 2], [1.0, 1.0, 1.0])  # total 3: u must be in [0, 3)
    with pytest.raises(ValueError) as refused:
        tree.find(np.array([1.0, u]))
    assert str(refused.value) == (
        f"SumTree.find: u={np.array([1.0, u])} must be in [0, total=3.0)"
    )


def test_non_finite_td_errors_are_refused_naming_them():
    buf = PrioritizedReplayBuffer(4, (1,), rng=np.random.default_rng(0))
    buf.add(np.zeros(1), 0, 0.0, np.zeros(1), False)
    with pytest.raises(ValueError) as refused:
        buf.update_priorities([0], [np.nan])
    assert str(refused.value) == "td_errors must be finite; got [nan]"


def test_a_prioritized_buffer_keeps_each_transitions_own_discount():
    # n-step rows carry gamma^m (m <= n steps seen): the batch gives back each row's own
    buf = PrioritizedReplayBuffer(4, (1,), rng=np.random.default_rng(0), store_discount=True)
    for i, discount in enumerate([0.81, 0.9, 0.729]):
        buf.add(np.array([float(i)]), 0, 0.0, np.zeros(1), False, discount)
    batch = buf.sample(3)
    want = np.array([0.81, 0.9, 0.729], np.float32)[batch.indices]
    np.testing.assert_array_equal(batch.discount, want)
    with pytest.raises(ValueError, match="store_discount=True"):
        buf.add(np.zeros(1), 0, 0.0, np.zeros(1), False)  # a discount is required here


def test_the_top_of_the_last_stratum_is_drawn_below_a_total_under_one():
    # priorities 0.1 each: the tree's total is 0.30000000000000004 and the largest draw of
    # the last of 2 strata, (1 + (1 - 2^-53)) * total / 2, rounds up to the total itself. It
    # must be clamped below the total (to the last stored slot), not refused by find.
    class LargestDraw:
        def random(self, n):
            return np.full(n, 1.0 - 2.0**-53)

    buf = PrioritizedReplayBuffer(4, (1,), rng=LargestDraw(), alpha=1.0)
    for i in range(3):
        buf.add(np.array([i + 1.0]), 0, 0.0, np.zeros(1), False)
    buf.tree.update(np.arange(3), [0.1, 0.1, 0.1])
    total = buf.tree.total
    assert total < 1 and (1 + (1.0 - 2.0**-53)) * (total / 2) >= total  # the case
    assert buf.sample(2).indices.tolist() == [1, 2]
