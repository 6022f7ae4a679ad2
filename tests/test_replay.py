"""qlearn/replay.py: ring-buffer bookkeeping and seeded uniform sampling."""

import numpy as np
import pytest

from qlearn.replay import ReplayBuffer


def fill(buf, n, start=0):
    for t in range(start, start + n):
        buf.add(
            obs=[t, -t],
            action=t % 3,
            reward=float(t),
            next_obs=[t + 1, -t - 1],
            terminated=t % 5 == 4,
        )


def test_shapes_and_dtypes():
    buf = ReplayBuffer(10, (2,), rng=np.random.default_rng(0))
    fill(buf, 7)
    b = buf.sample(5)
    assert b.obs.shape == b.next_obs.shape == (5, 2) and b.obs.dtype == np.float32
    assert b.action.shape == (5,) and b.action.dtype == np.int64
    assert b.reward.dtype == np.float32 and b.terminated.dtype == np.float32
    assert b.next_obs.dtype == np.float32 and b.weights is None and b.discount is None
    # each row is one transition, as stored
    np.testing.assert_array_equal(b.obs[:, 0], b.reward)
    np.testing.assert_array_equal(b.next_obs[:, 0], b.reward + 1)
    np.testing.assert_array_equal(b.terminated, (b.reward % 5 == 4).astype(np.float32))


def test_wrap_around_overwrites_the_oldest():
    buf = ReplayBuffer(4, (2,), rng=np.random.default_rng(0))
    fill(buf, 6)  # t = 0..5 into 4 slots
    assert len(buf) == 4 and buf.pos == 2
    np.testing.assert_array_equal(buf.reward, [4.0, 5.0, 2.0, 3.0])
    fill(buf, 2, start=6)
    np.testing.assert_array_equal(buf.reward, [4.0, 5.0, 6.0, 7.0])
    assert buf.pos == 0


def test_never_samples_an_unwritten_slot():
    buf = ReplayBuffer(100, (2,), rng=np.random.default_rng(1))
    fill(buf, 3, start=10)
    for _ in range(200):
        b = buf.sample(32)
        assert set(b.reward.tolist()) <= {10.0, 11.0, 12.0}
        assert b.indices.max() < 3


def test_uniform_sampling_covers_filled_slots_evenly():
    buf = ReplayBuffer(8, (2,), rng=np.random.default_rng(2))
    fill(buf, 8)
    counts = np.bincount(buf.sample(80_000).indices, minlength=8)
    assert np.all(np.abs(counts / 80_000 - 1 / 8) < 0.005), counts


def test_seeded_sampling_is_reproducible():
    def draw(seed):
        buf = ReplayBuffer(50, (2,), rng=np.random.default_rng(seed))
        fill(buf, 50)
        return buf.sample(16).indices

    np.testing.assert_array_equal(draw(3), draw(3))
    assert not np.array_equal(draw(3), draw(4))


def test_several_batches_at_once_are_the_draws_of_as_many_calls_back_to_back():
    one, many = (ReplayBuffer(50, (2,), rng=np.random.default_rng(7)) for _ in range(2))
    fill(one, 50)
    fill(many, 50)
    singles = [one.sample(16) for _ in range(3)]
    burst = many.sample(16, n_batches=3)
    assert burst.obs.shape == (48, 2)
    for k, single in enumerate(singles):
        rows = burst.rows(16 * k, 16 * (k + 1))
        for name, column in single._asdict().items():
            if column is None:
                assert getattr(rows, name) is None
            else:
                np.testing.assert_array_equal(getattr(rows, name), column, err_msg=name)
        assert np.shares_memory(rows.obs, burst.obs)  # views, not copies
    # the generators are left in the same state: what comes next is the same too
    np.testing.assert_array_equal(one.sample(4).indices, many.sample(4).indices)


def test_state_round_trip_restores_every_column_and_counter():
    # A buffer whose columns all differ from a fresh one's zeros; after load_state every
    # array of state() and every later draw must be the original's.
    a = ReplayBuffer(5, (2,), rng=np.random.default_rng(0), store_discount=True)
    for t in range(7):
        a.add(
            obs=[t, -t],
            action=t % 3 + 1,
            reward=t + 0.5,
            next_obs=[t + 1, 2 * t],
            terminated=t % 2 == 0,
            discount=0.9 ** (t % 3 + 1),
        )
    b = ReplayBuffer(5, (2,), rng=np.random.default_rng(0), store_discount=True)
    b.load_state({k: v.copy() for k, v in a.state().items()})
    assert sorted(a.state()) == [
        "action",
        "discount",
        "next_obs",
        "obs",
        "pos",
        "reward",
        "size",
        "terminated",
    ]
    for name, value in a.state().items():
        assert np.any(value != 0), f"{name} is all zeros: the round trip would prove nothing"
        np.testing.assert_array_equal(b.state()[name], value, err_msg=name)
    assert (b.pos, b.size) == (a.pos, a.size) == (2, 5)
    for x, y in zip(a.sample(6), b.sample(6)):
        np.testing.assert_array_equal(x, y)
    b.add([9, 9], 0, 9.0, [9, 9], False, discount=0.5)  # continues at the same slot
    assert b.reward[2] == 9.0


def test_obs_dtype_applies_to_obs_and_next_obs_and_discounts_are_float32():
    buf = ReplayBuffer(
        3, (2,), rng=np.random.default_rng(0), obs_dtype=np.uint8, store_discount=True
    )
    buf.add([200, 3], 1, 0.5, [255, 4], False, discount=0.99)
    assert buf.obs.dtype == buf.next_obs.dtype == np.uint8
    assert buf.discount.dtype == np.float32
    np.testing.assert_array_equal(buf.next_obs[0], [255, 4])


def test_a_one_slot_buffer_holds_the_latest_transition():
    buf = ReplayBuffer(1, (2,), rng=np.random.default_rng(0))
    fill(buf, 3)
    assert len(buf) == 1 and buf.pos == 0
    np.testing.assert_array_equal(buf.sample(4).reward, [2.0] * 4)


def test_bad_capacity_and_empty_sample():
    for bad in (0, -1, 2.5, "3"):
        with pytest.raises(ValueError, match=rf"^capacity={bad!r} must be a positive integer$"):
            ReplayBuffer(bad, (2,), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="^cannot sample from an empty replay buffer$"):
        ReplayBuffer(3, (2,), rng=np.random.default_rng(0)).sample(1)
    buf = ReplayBuffer(3, (2,), rng=np.random.default_rng(0))
    fill(buf, 3)
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError, match=rf"^n_batches={bad!r} must be a positive integer$"):
            buf.sample(2, n_batches=bad)


def test_n_step_buffers_store_a_discount_per_transition_and_others_refuse_one():
    buf = ReplayBuffer(4, (1,), rng=np.random.default_rng(0), store_discount=True)
    buf.add([0], 0, 1.0, [1], False, discount=0.5)
    buf.add([1], 1, 2.0, [2], True, discount=0.25)
    np.testing.assert_array_equal(buf._batch(np.array([1, 0])).discount, [0.25, 0.5])
    with pytest.raises(ValueError, match="store_discount=True"):
        buf.add([2], 0, 1.0, [3], False)
    plain = ReplayBuffer(4, (1,), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="store_discount=False"):
        plain.add([0], 0, 1.0, [1], False, discount=0.9)
    plain.add([0], 0, 1.0, [1], False)
    assert plain.sample(1).discount is None
