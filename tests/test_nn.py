"""qlearn/nn.py: every backward pass against centred finite differences in float64."""

import numpy as np
import pytest

from qlearn.gradcheck import check_layer, numerical_gradient, relative_error
from qlearn.losses import mse_loss
from qlearn.nn import (
    MLP,
    Dense,
    DuelingHead,
    ReLU,
    Sequential,
    hard_update,
    load_state_dict,
    soft_update,
    state_dict,
)

TOL = 1e-6


def off_kink(rng, shape, margin=0.1):
    """Inputs at least ``margin`` away from 0, where ReLU has no derivative."""
    x = rng.normal(size=shape)
    return np.where(np.abs(x) < margin, np.sign(x + 1e-12) * margin, x)


def assert_gradients_match(errors):
    bad = {k: v for k, v in errors.items() if not v < TOL}
    assert not bad, f"relative error (mine vs finite differences) above {TOL}: {bad}"


def test_dense_gradients():
    rng = np.random.default_rng(0)
    layer = Dense(5, 3, rng=rng, dtype=np.float64)
    layer.b[:] = rng.normal(size=3)
    assert_gradients_match(check_layer(layer, rng.normal(size=(4, 5)), rng))


def test_relu_gradient_off_the_kink():
    rng = np.random.default_rng(1)
    assert_gradients_match(check_layer(ReLU(), off_kink(rng, (6, 7)), rng))


@pytest.mark.parametrize("dueling", [False, True])
def test_whole_mlp_gradients_of_every_parameter_and_the_input(dueling):
    rng = np.random.default_rng(2)
    net = MLP([3, 16, 8, 4], rng=rng, dtype=np.float64, dueling=dueling)
    for p in net.params:  # non-zero biases move hidden units off 0
        p += 0.1 * rng.normal(size=p.shape)
    x = rng.normal(size=(5, 3))
    errors = check_layer(net, x, rng)
    assert len(errors) == 1 + len(net.params)
    assert_gradients_match(errors)


def test_mlp_gradients_through_a_loss_on_chosen_actions():
    # The exact computation a DQN update does: Q(s, a) for the taken a, MSE to a target.
    rng = np.random.default_rng(3)
    net = MLP([4, 10, 2], rng=rng, dtype=np.float64)
    x, actions, target = rng.normal(size=(6, 4)), rng.integers(2, size=6), rng.normal(size=6)
    rows = np.arange(6)

    def loss():
        return mse_loss(net.forward(x)[rows, actions], target)[0]

    _, dpred = mse_loss(net.forward(x)[rows, actions], target)
    dq = np.zeros((6, 2))
    dq[rows, actions] = dpred
    net.backward(dq)
    for i, (p, g) in enumerate(zip(net.params, [g.copy() for g in net.grads])):
        err = relative_error(g, numerical_gradient(loss, p))
        assert err < TOL, f"param {i}: relative error {err:.2e}"


def test_dueling_head_equals_v_plus_a_minus_per_state_mean():
    rng = np.random.default_rng(4)
    head = DuelingHead(6, 3, rng=rng, dtype=np.float64)
    h = rng.normal(size=(5, 6))
    v = h @ head.value.W + head.value.b  # (5, 1)
    a = h @ head.advantage.W + head.advantage.b  # (5, 3)
    np.testing.assert_allclose(head.forward(h), v + a - a.mean(axis=1, keepdims=True))


def test_dueling_head_is_invariant_to_a_constant_added_to_the_advantages():
    rng = np.random.default_rng(5)
    head = DuelingHead(4, 3, rng=rng, dtype=np.float64)
    h = rng.normal(size=(2, 4))
    before = head.forward(h)
    head.advantage.b += 7.5  # A(s, a) + 7.5 for all a
    np.testing.assert_allclose(head.forward(h), before, atol=1e-12)


def test_dueling_head_differs_from_the_wrong_batch_mean_version():
    rng = np.random.default_rng(6)
    head = DuelingHead(4, 3, rng=rng, dtype=np.float64)
    h = rng.normal(size=(2, 4))  # two different states
    q = head.forward(h)
    a = h @ head.advantage.W + head.advantage.b
    v = h @ head.value.W + head.value.b
    batch_mean_version = v + a - a.mean()  # mean over batch and actions
    assert np.abs(q - batch_mean_version).max() > 1e-3
    np.testing.assert_allclose(q.mean(axis=1, keepdims=True), v)  # per-state mean of Q is V


def test_dense_inits_have_the_documented_scale():
    rng = np.random.default_rng(7)
    he = Dense(400, 300, rng=rng, init="he").W
    glorot = Dense(400, 300, rng=rng, init="glorot").W
    assert he.std() == pytest.approx(np.sqrt(2 / 400), rel=0.02)
    assert glorot.std() == pytest.approx(np.sqrt(6 / 700) / np.sqrt(3), rel=0.02)
    assert np.abs(glorot).max() <= np.sqrt(6 / 700)
    torch_like = Dense(400, 300, rng=rng, init="pytorch")
    assert np.abs(torch_like.W).max() <= 1 / np.sqrt(400) and np.abs(torch_like.b).max() <= 0.05
    assert torch_like.W.std() == pytest.approx(1 / np.sqrt(400) / np.sqrt(3), rel=0.02)
    # b ~ U(-k, k) too, k = 0.05: spread over both signs, std k / sqrt(3) (300 draws)
    b = torch_like.b
    assert b.min() < -0.04 and b.max() > 0.04, f"b in [{b.min()}, {b.max()}], want U(-k, k)"
    assert b.std() == pytest.approx(0.05 / np.sqrt(3), rel=0.15)
    with pytest.raises(ValueError, match="init=.xavier."):
        Dense(2, 2, rng=rng, init="xavier")


def test_float32_by_default_and_dtype_option():
    rng = np.random.default_rng(8)
    assert all(p.dtype == np.float32 for p in MLP([4, 8, 2], rng=rng).params)
    assert all(p.dtype == np.float64 for p in MLP([4, 8, 2], rng=rng, dtype=np.float64).params)
    x = np.ones((1, 4), np.float32)
    assert MLP([4, 8, 2], rng=rng).forward(x).dtype == np.float32


def test_same_seed_same_network():
    a = MLP([4, 8, 2], rng=np.random.default_rng(9))
    b = MLP([4, 8, 2], rng=np.random.default_rng(9))
    for p, q in zip(a.params, b.params):
        np.testing.assert_array_equal(p, q)


def test_single_observation_forward_equals_batched_row():
    rng = np.random.default_rng(10)
    net = MLP([4, 16, 2], rng=rng)
    x = rng.normal(size=(3, 4)).astype(np.float32)
    np.testing.assert_allclose(net.forward(x[1]), net.forward(x)[1], rtol=1e-6)


def test_sequential_param_names_follow_layers():
    rng = np.random.default_rng(14)
    net = Sequential(Dense(2, 3, rng=rng), ReLU(), DuelingHead(3, 2, rng=rng))
    assert net.param_names() == [
        "0.W",
        "0.b",
        "2.value.W",
        "2.value.b",
        "2.advantage.W",
        "2.advantage.b",
    ]


def test_bad_sizes_are_refused():
    with pytest.raises(ValueError, match=r"sizes=\[4\]"):
        MLP([4], rng=np.random.default_rng(0))


@pytest.mark.parametrize("dueling", [False, True])
def test_predict_equals_forward_bit_for_bit(dueling):
    rng = np.random.default_rng(15)
    net = MLP([4, 16, 16, 3], rng=rng, dueling=dueling)
    x = rng.normal(size=(7, 4)).astype(np.float32)
    np.testing.assert_array_equal(net.predict(x), net.forward(x))
    np.testing.assert_array_equal(net.predict(x[2]), net.forward(x[2]))  # one observation
    assert net.predict(x).dtype == np.float32


@pytest.mark.parametrize("dueling", [False, True])
def test_predict_between_forward_and_backward_leaves_the_gradients_unchanged(dueling):
    # A target-network forward or an acting step on the same net must not disturb the
    # cache backward differentiates at: same gradients as forward-then-backward alone.
    rng = np.random.default_rng(16)
    net = MLP([4, 12, 12, 2], rng=rng, dtype=np.float64, dueling=dueling)
    x, other = rng.normal(size=(6, 4)), rng.normal(size=(6, 4))
    dq = rng.normal(size=(6, 2))
    net.forward(x)
    dx_alone = net.backward(dq).copy()
    grads_alone = net.flat_grads.copy()
    net.forward(x)
    net.predict(other)
    net.predict(other[0])
    np.testing.assert_array_equal(net.backward(dq), dx_alone)
    np.testing.assert_array_equal(net.flat_grads, grads_alone)
    net.forward(other)  # while forward does move the cache
    net.backward(dq)
    assert not np.array_equal(net.flat_grads, grads_alone)


def test_params_and_grads_are_views_into_one_flat_vector_each():
    rng = np.random.default_rng(17)
    net = MLP([3, 5, 4, 2], rng=rng, dueling=True)
    sizes = [p.size for p in net.params]
    assert net.flat_params.shape == net.flat_grads.shape == (sum(sizes),)
    np.testing.assert_array_equal(net.flat_params, np.concatenate([p.ravel() for p in net.params]))
    net.params[2][0, 0] = 42.0  # writing a view writes the vector
    assert net.flat_params[sizes[0] + sizes[1]] == 42.0
    assert net.layers[2].W is net.params[2]  # the layer computes with the view
    net.forward(rng.normal(size=(3, 3)).astype(np.float32))
    net.backward(np.ones((3, 2), np.float32))
    np.testing.assert_array_equal(net.flat_grads, np.concatenate([g.ravel() for g in net.grads]))
    assert net.layers[-1].advantage.dW is net.grads[-2]


def test_backward_sets_rather_than_accumulates():
    rng = np.random.default_rng(18)
    net = MLP([3, 6, 2], rng=rng, dtype=np.float64)
    x, dq = rng.normal(size=(4, 3)), rng.normal(size=(4, 2))
    net.forward(x)
    net.backward(dq)
    first = net.flat_grads.copy()
    net.backward(dq)
    np.testing.assert_array_equal(net.flat_grads, first)
    W1, b1, W2, _ = net.params  # dW2 = relu(x W1 + b1).T @ dq
    np.testing.assert_allclose(net.grads[2], np.maximum(x @ W1 + b1, 0).T @ dq, rtol=1e-12)


@pytest.mark.parametrize(
    "make",
    [
        lambda: Dense(3, 2, rng=np.random.default_rng(0)),
        ReLU,
        lambda: DuelingHead(3, 2, rng=np.random.default_rng(0)),
        lambda: MLP([3, 4, 2], rng=np.random.default_rng(0)),
    ],
    ids=["Dense", "ReLU", "DuelingHead", "MLP"],
)
def test_backward_before_forward_is_refused(make):
    # The message names the layer that has nothing cached (a Dense inside the others). The
    # layer is built in the test, not at collection, so its __init__ is the one under test.
    layer = make()
    name = "ReLU" if isinstance(layer, ReLU) else "Dense"
    with pytest.raises(ValueError) as e:
        layer.backward(np.ones((2, 2), np.float32))
    expected = (
        f"{name}.backward(dy) called before forward(x): there is no cached input to "
        "differentiate at (predict() caches nothing)"
    )
    assert str(e.value) == expected, f"mine {str(e.value)!r} vs {expected!r}"


def test_a_network_without_a_generator_is_refused():
    with pytest.raises(TypeError, match="rng=None must be a numpy Generator"):
        MLP([4, 8, 2])
    with pytest.raises(TypeError, match="rng=0 must be a numpy Generator"):
        Dense(4, 8, rng=0)


def test_a_dueling_head_uses_the_init_it_is_given_for_both_streams():
    # init="pytorch" draws W and b ~ U(-k, k), k = 1 / sqrt(in) = 0.25 for 16 inputs; the
    # default "he" would leave b = 0. Both streams, and MLP's dueling head, must follow it.
    rng = np.random.default_rng(20)
    heads = [
        DuelingHead(16, 40, rng=rng, init="pytorch", dtype=np.float64),
        MLP([3, 16, 40], rng=rng, init="pytorch", dtype=np.float64, dueling=True).layers[-1],
    ]
    for head in heads:
        for stream in (head.value, head.advantage):
            b, W = stream.b, stream.W
            assert np.all(b != 0) and np.abs(b).max() <= 0.25, f"b = {b}, want U(-0.25, 0.25)"
            assert np.abs(W).max() <= 0.25, f"max |W| = {np.abs(W).max()}, bound 0.25"
    # the advantage stream's 40 x 16 = 640 weights: std of U(-k, k) is k / sqrt(3) = 0.144
    W = heads[0].advantage.W
    assert W.std() == pytest.approx(0.25 / np.sqrt(3), rel=0.1), f"std {W.std()} vs 0.144"


def test_layers_of_two_dtypes_are_refused():
    rng = np.random.default_rng(21)
    with pytest.raises(TypeError, match=r"^layers mix dtypes \['float32', 'float64'\]$"):
        Sequential(Dense(2, 3, rng=rng), ReLU(), Dense(3, 2, rng=rng, dtype=np.float64))


def test_mlp_builds_one_dense_relu_pair_per_hidden_size():
    # sizes [3, 5, 6, 7, 2]: three hidden layers, so Dense, ReLU three times, then Dense;
    # 3*5+5 + 5*6+6 + 6*7+7 + 7*2+2 = 20 + 36 + 49 + 16 = 121 parameters.
    net = MLP([3, 5, 6, 7, 2], rng=np.random.default_rng(25))
    kinds = [type(layer).__name__ for layer in net.layers]
    assert kinds == ["Dense", "ReLU"] * 3 + ["Dense"], kinds
    shapes = [p.shape for p in net.params]
    assert shapes == [(3, 5), (5,), (5, 6), (6,), (6, 7), (7,), (7, 2), (2,)], shapes
    assert net.flat_params.size == 121


def test_mlp_without_hidden_layers_is_one_dense_layer():
    # sizes [4, 2]: Q = x W + b, a linear function approximator.
    rng = np.random.default_rng(26)
    net = MLP([4, 2], rng=rng, dtype=np.float64)
    assert [type(layer).__name__ for layer in net.layers] == ["Dense"]
    x = rng.normal(size=(3, 4))
    W, b = net.params
    np.testing.assert_allclose(net.forward(x), x @ W + b, rtol=1e-12)


def test_a_network_without_parameters_has_empty_flat_vectors():
    # A ReLU alone: nothing to learn, so flat_params and flat_grads hold 0 numbers, and
    # forward / backward are ReLU's own: max(x, 0) and dy * (x > 0).
    net = Sequential(ReLU())
    assert net.params == [] and net.flat_params.shape == net.flat_grads.shape == (0,)
    x = np.array([[-1.0, 2.0], [3.0, -4.0]])
    np.testing.assert_array_equal(net.forward(x), [[0.0, 2.0], [3.0, 0.0]])
    np.testing.assert_array_equal(net.backward(np.ones((2, 2))), [[0.0, 1.0], [1.0, 0.0]])


@pytest.mark.parametrize(
    "make",
    [
        lambda rng: Dense(3, 2, rng=rng),
        lambda rng: DuelingHead(3, 2, rng=rng),
        lambda rng: MLP([3, 4, 2], rng=rng, dueling=True),
    ],
    ids=["Dense", "DuelingHead", "MLP"],
)
def test_float32_layers_keep_float32_gradients(make):
    # A layer built on its own (not inside a Sequential's flat vector) owns its gradient
    # arrays; they must be float32 like its parameters, and hold dL/dW = x.T @ dy.
    rng = np.random.default_rng(27)
    layer = make(rng)
    assert {p.dtype for p in layer.params} == {g.dtype for g in layer.grads} == {np.dtype("f4")}
    x = rng.normal(size=(5, 3)).astype(np.float32)
    layer.forward(x)
    layer.backward(np.ones((5, 2), np.float32))
    assert {g.dtype for g in layer.grads} == {np.dtype("f4")}, [g.dtype for g in layer.grads]
    if isinstance(layer, Dense):
        np.testing.assert_allclose(layer.grads[0], x.T @ np.ones((5, 2)), rtol=1e-5)
        np.testing.assert_allclose(layer.grads[1], [5.0, 5.0], rtol=1e-6)  # column sums


@pytest.mark.parametrize("dy_dtype", [np.float64, np.float32])
def test_a_float64_input_into_a_float32_layer_still_backpropagates(dy_dtype):
    # np.ones((B, 4)) is float64: the forward then computes in float64, and backward must
    # cast its gradients into the float32 arrays (np.dot(out=) would refuse them).
    rng = np.random.default_rng(3)
    layer = Dense(4, 3, rng=rng)
    x = rng.normal(size=(6, 4))  # float64
    assert layer.forward(x).dtype == np.float64
    dy = rng.normal(size=(6, 3)).astype(dy_dtype)
    dx = layer.backward(dy)
    assert layer.dW.dtype == layer.db.dtype == np.float32
    np.testing.assert_allclose(layer.dW, x.T @ dy.astype(np.float64), rtol=1e-6)
    np.testing.assert_allclose(layer.db, dy.astype(np.float64).sum(0), rtol=1e-6)
    np.testing.assert_allclose(dx, dy @ layer.W.T.astype(np.float64), rtol=1e-6)


# qlearn.nn: the target sync and Polyak averaging against their formulas, and a


def test_hard_and_soft_update():
    rng = np.random.default_rng(11)
    online, target = MLP([3, 5, 2], rng=rng), MLP([3, 5, 2], rng=rng)
    before = [t.copy() for t in target.params]
    soft_update(target.params, online.params, tau=0.25)
    for t, b, p in zip(target.params, before, online.params):
        np.testing.assert_allclose(t, 0.75 * b + 0.25 * p, rtol=1e-6)
    hard_update(target.params, online.params)
    for t, p in zip(target.params, online.params):
        np.testing.assert_array_equal(t, p)
    assert target.params[0] is not online.params[0]
    with pytest.raises(ValueError, match="tau=0"):
        soft_update(target.params, online.params, tau=0)


def test_state_dict_round_trip_through_an_npz_file_bit_for_bit(tmp_path):
    rng = np.random.default_rng(12)
    net, other = MLP([4, 8, 2], rng=rng, dueling=True), MLP([4, 8, 2], rng=rng, dueling=True)
    np.savez(tmp_path / "net.npz", **state_dict(net, prefix="online."))
    with np.load(tmp_path / "net.npz", allow_pickle=False) as saved:
        load_state_dict(other, dict(saved), prefix="online.")
    for p, q in zip(net.params, other.params):
        np.testing.assert_array_equal(p, q)
        assert p.dtype == q.dtype
    np.testing.assert_array_equal(other.flat_params, net.flat_params)  # the views were written


def test_load_refuses_wrong_shape_and_missing_array_and_changes_nothing():
    rng = np.random.default_rng(13)
    small = state_dict(MLP([4, 8, 2], rng=rng))
    bigger = MLP([4, 16, 2], rng=rng)
    before = [p.copy() for p in bigger.params]
    with pytest.raises(ValueError, match=r"0\.W has shape \(4, 8\), the network needs \(4, 16\)"):
        load_state_dict(bigger, small)
    for p, b in zip(bigger.params, before):  # nothing half-loaded
        np.testing.assert_array_equal(p, b)
    with pytest.raises(ValueError, match=r"missing 4\.W"):
        load_state_dict(MLP([4, 8, 8, 2], rng=rng), small)
    with pytest.raises(ValueError, match=r"unexpected 4\.W"):
        load_state_dict(MLP([4, 8, 2], rng=rng), state_dict(MLP([4, 8, 8, 2], rng=rng)))


def test_hard_and_soft_update_on_the_flat_vectors():
    rng = np.random.default_rng(19)
    online, target = MLP([3, 5, 2], rng=rng), MLP([3, 5, 2], rng=rng)
    before = target.flat_params.copy()
    soft_update([target.flat_params], [online.flat_params], tau=0.5)
    np.testing.assert_allclose(
        target.flat_params, 0.5 * before + 0.5 * online.flat_params, rtol=1e-6
    )
    np.testing.assert_array_equal(target.params[0].ravel(), target.flat_params[:15])  # (3, 5)
    hard_update([target.flat_params], [online.flat_params])
    for t, p in zip(target.params, online.params):
        np.testing.assert_array_equal(t, p)


def test_soft_update_accepts_tau_1_as_the_copy_and_refuses_tau_above_1():
    rng = np.random.default_rng(22)
    online, target = MLP([3, 5, 2], rng=rng), MLP([3, 5, 2], rng=rng)
    soft_update(target.params, online.params, tau=1.0)  # (1 - 1) * target + 1 * online
    np.testing.assert_array_equal(target.flat_params, online.flat_params)
    with pytest.raises(ValueError, match=r"^tau=1.5 must be in \(0, 1\]$"):
        soft_update(target.params, online.params, tau=1.5)


@pytest.mark.parametrize(
    "update", [hard_update, lambda t, p: soft_update(t, p, tau=0.5)], ids=["hard", "soft"]
)
def test_target_updates_refuse_lists_of_different_lengths_instead_of_syncing_part(update):
    # target.params of a 2-layer net against online.params of a 3-layer one: zip would stop
    # at the shorter list and leave the rest of the target silently unsynced.
    short, long = [np.zeros(2), np.zeros(3)], [np.ones(2), np.ones(3), np.ones(4)]
    for target, online in [(short, long), (long, short)]:
        with pytest.raises(ValueError, match="zip"):
            update(target, online)


def test_load_refusal_lists_every_problem_in_one_message():
    rng = np.random.default_rng(24)
    saved = state_dict(MLP([4, 8, 2], rng=rng))
    saved["0.W"] = np.zeros((4, 16))
    del saved["2.b"]
    saved["9.W"] = np.zeros(1)
    with pytest.raises(ValueError) as e:
        load_state_dict(MLP([4, 8, 2], rng=rng), saved)
    expected = (
        "the saved parameters do not fit this network: 0.W has shape (4, 16), the network "
        "needs (4, 8); missing 2.b (shape (2,)); unexpected 9.W"
    )
    assert str(e.value) == expected, f"mine {str(e.value)!r} vs {expected!r}"


@pytest.mark.parametrize("flat", [False, True], ids=["per array", "flat vectors"])
def test_a_hard_update_copies_so_later_changes_to_the_source_do_not_reach_the_target(flat):
    rng = np.random.default_rng(30)
    online, target = MLP([3, 5, 2], rng=rng), MLP([3, 5, 2], rng=rng)
    pick = (lambda net: [net.flat_params]) if flat else (lambda net: net.params)
    hard_update(pick(target), pick(online))
    synced = [p.copy() for p in online.params]
    for p in online.params:  # the online net keeps learning after the sync
        p += 1.0
    for t, s in zip(target.params, synced):
        np.testing.assert_array_equal(t, s)
    assert not np.shares_memory(target.flat_params, online.flat_params)


def test_state_dict_and_load_state_dict_copy_in_both_directions():
    rng = np.random.default_rng(31)
    net, other = MLP([3, 4, 2], rng=rng), MLP([3, 4, 2], rng=rng)
    saved = state_dict(net)
    kept = {k: v.copy() for k, v in saved.items()}
    net.flat_params += 1.0  # training on after the save must not change what was saved
    for k in kept:
        np.testing.assert_array_equal(saved[k], kept[k], err_msg=k)
    load_state_dict(other, saved)
    for a in saved.values():  # and changing the loaded arrays must not change the network
        a += 5.0
    for p, k in zip(other.params, other.param_names()):
        np.testing.assert_array_equal(p, kept[k], err_msg=k)


def test_an_array_of_the_right_size_but_the_wrong_shape_is_refused():
    rng = np.random.default_rng(32)
    net = MLP([4, 8, 2], rng=rng)
    saved = state_dict(net)
    before = net.flat_params.copy()
    for name, wrong in (("0.W", (8, 4)), ("0.b", (1, 8)), ("2.W", (16,))):
        bad = saved | {name: saved[name].reshape(wrong)}  # the same numbers, transposed or flat
        with pytest.raises(ValueError, match=rf"{name} has shape \({wrong[0]}, ?"):
            load_state_dict(net, bad)
        np.testing.assert_array_equal(net.flat_params, before)


def test_an_mlp_may_have_layers_of_one_unit():
    # a state-value net V(s) has one output; a one-feature input is allowed too
    net = MLP([1, 3, 1], rng=np.random.default_rng(0))
    assert net.predict(np.ones((2, 1), np.float32)).shape == (2, 1)
    assert [layer.W.shape for layer in net.layers[::2]] == [(1, 3), (3, 1)]


def test_an_mlps_hidden_layers_use_the_init_it_is_given():
    # glorot: |W| <= sqrt(6 / (in + out)) = 0.0926 for 400 -> 300; he's N(0, 2 / 400) draws
    # would pass that bound on thousands of the 120,000 weights
    hidden = MLP([400, 300, 2], rng=np.random.default_rng(1), init="glorot").layers[0].W
    assert np.abs(hidden).max() <= np.sqrt(6 / 700)
    assert hidden.std() == pytest.approx(np.sqrt(6 / 700) / np.sqrt(3), rel=0.02)
