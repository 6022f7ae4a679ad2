"""qlearn/optim.py: Adam against Algorithm 1 worked by hand; learning a small problem."""

import numpy as np
import pytest

from qlearn.losses import mse_loss
from qlearn.nn import MLP
from qlearn.optim import SGD, Adam, clip_grad_norm, flat_view


def test_sgd_step():
    p = [np.array([1.0, 2.0])]
    SGD(p, lr=0.1).step([np.array([10.0, -5.0])])
    np.testing.assert_allclose(p[0], [0.0, 2.5])


def test_adam_three_steps_against_algorithm_1_written_out():
    lr, b1, b2, eps = 0.01, 0.9, 0.999, 1e-8
    # The first step by hand: m_hat = g, v_hat = g^2, so theta = 0.5 - 0.01 * 2 / (2 + 1e-8).
    first = [np.array([0.5])]
    Adam(first, lr=lr, beta1=b1, beta2=b2, eps=eps).step([np.array([2.0])])
    assert first[0][0] == pytest.approx(0.5 - 0.01 * 2 / (2 + 1e-8), rel=1e-12)
    p = [np.array([0.5])]
    opt = Adam(p, lr=lr, beta1=b1, beta2=b2, eps=eps)
    grads = [2.0, -1.0, 4.0]
    # Algorithm 1, written out for one scalar:
    theta, m, v = 0.5, 0.0, 0.0
    for t, g in enumerate(grads, start=1):
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        m_hat, v_hat = m / (1 - b1**t), v / (1 - b2**t)
        theta -= lr * m_hat / (np.sqrt(v_hat) + eps)
        opt.step([np.array([g])])
        assert p[0][0] == pytest.approx(theta, rel=1e-12, abs=1e-12), f"step {t}"


@pytest.mark.parametrize("layout", ["separate arrays", "one array"])
def test_adam_two_steps_worked_by_hand_from_algorithm_1(layout):
    # Kingma & Ba 2015, Algorithm 1, with lr = 0.1, beta1 = 0.5, beta2 = 0.96 and a large
    # eps = 0.5 (so that eps's place in the formula shows), every number by hand; three
    # coordinates start at 1 and get the gradients (2, -2), (-2, 2) and (2, 1).
    #
    # t = 1: 1 - beta1 = 0.5, 1 - beta2 = 0.04.
    #   m = 0.5 g = (1, -1, 1);  v = 0.04 g^2 = 0.16;  m_hat = m / 0.5 = (2, -2, 2);
    #   v_hat = 0.16 / 0.04 = 4, sqrt 2;  step = 0.1 * m_hat / (2 + 0.5) = (0.08, -0.08, 0.08)
    #   theta = (0.92, 1.08, 0.92)
    # t = 2: 1 - beta1^2 = 0.75, 1 - beta2^2 = 0.0784.
    #   m = 0.5 m + 0.5 g = (-0.5, 0.5, 1);  v = 0.96 * 0.16 + 0.04 g^2 = (0.3136, 0.3136, 0.1936)
    #   m_hat = m / 0.75 = (-2/3, 2/3, 4/3);  sqrt(v_hat) = sqrt(v) / 0.28 = (2, 2, 11/7)
    #   step = 0.1 * m_hat / (sqrt(v_hat) + 0.5) = (-2/75, 2/75, 28/435)
    #   theta = (0.92 + 2/75, 1.08 - 2/75, 0.92 - 28/435) = (71/75, 79/75, 1861/2175)
    g1, g2 = np.array([2.0, -2.0, 2.0]), np.array([-2.0, 2.0, 1.0])
    if layout == "separate arrays":  # the parameters do not tile one vector
        params = [np.ones(1), np.ones((2, 1))]
        grads = [[g[:1], g[1:].reshape(2, 1)] for g in (g1, g2)]
    else:
        params, grads = [np.ones(3)], [[g1], [g2]]
    opt = Adam(params, lr=0.1, beta1=0.5, beta2=0.96, eps=0.5)

    def theta():
        return np.concatenate([p.ravel() for p in params])

    opt.step(grads[0])
    np.testing.assert_allclose(theta(), [0.92, 1.08, 0.92], rtol=1e-12, err_msg="t=1: by hand")
    opt.step(grads[1])
    np.testing.assert_allclose(
        theta(), [71 / 75, 79 / 75, 1861 / 2175], rtol=1e-12, err_msg="t=2: mine vs by hand"
    )
    state = opt.state()
    np.testing.assert_allclose(state["m"], [-0.5, 0.5, 1.0], rtol=1e-12, err_msg="m")
    np.testing.assert_allclose(state["v"], [0.3136, 0.3136, 0.1936], rtol=1e-12, err_msg="v")
    assert int(state["t"]) == 2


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
        opt.step([2 * (p[0] - target)])  # gradient of ||p - target||^2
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
    np.testing.assert_allclose([grads[0][0], grads[1][0]], [3.0, 4.0])  # under: untouched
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


def algorithm_1(p, grads, lr, b1=0.9, b2=0.999, eps=1e-8):
    """Kingma & Ba's Algorithm 1 for one array, in float64, straight from the paper."""
    m, v = np.zeros_like(p), np.zeros_like(p)
    for t, g in enumerate(grads, start=1):
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        p = p - lr * (m / (1 - b1**t)) / (np.sqrt(v / (1 - b2**t)) + eps)
    return p


@pytest.mark.parametrize("flat", [False, True])
def test_adam_on_a_network_updates_every_layer_as_algorithm_1_does(flat):
    # The network's parameters are views into one flat vector; with net.params /
    # net.grads or with [net.flat_params] / [net.flat_grads], each array must move as
    # Algorithm 1 applied to it alone, and the layers must compute with the new values.
    rng = np.random.default_rng(1)
    net = MLP([3, 6, 5, 2], rng=rng, dtype=np.float64, dueling=True)
    start = [p.copy() for p in net.params]
    opt = Adam([net.flat_params] if flat else net.params, lr=0.01)
    history = [[] for _ in net.params]
    for _ in range(3):
        x, dq = rng.normal(size=(4, 3)), rng.normal(size=(4, 2))
        net.forward(x)
        net.backward(dq)
        for h, g in zip(history, net.grads):
            h.append(g.copy())
        opt.step([net.flat_grads] if flat else net.grads)
    for i, (p, p0, gs) in enumerate(zip(net.params, start, history)):
        np.testing.assert_allclose(
            p,
            algorithm_1(p0, gs, lr=0.01),
            rtol=1e-12,
            atol=1e-15,
            err_msg=f"params[{i}]: mine vs Algorithm 1",
        )
    assert net.layers[0].W is net.params[0]


def test_adam_float32_stays_float32():
    p = [np.ones(4, np.float32)]
    opt = Adam(p, lr=0.1)
    opt.step([np.array([1.0, -1.0, 2.0, 0.0], np.float32)])
    assert p[0].dtype == opt.m.dtype == opt.v.dtype == np.float32
    np.testing.assert_allclose(p[0], [0.9, 1.1, 0.9, 1.0], rtol=1e-6)


def test_clip_one_flat_vector_equals_clipping_its_pieces():
    rng = np.random.default_rng(2)
    flat = rng.normal(size=10)
    pieces = [flat[:3].copy(), flat[3:].copy()]
    norm = np.sqrt(np.sum(flat**2))
    assert clip_grad_norm([flat], 1.0) == pytest.approx(norm, rel=1e-12)
    assert clip_grad_norm(pieces, 1.0) == pytest.approx(norm, rel=1e-12)
    np.testing.assert_allclose(np.concatenate(pieces), flat, rtol=1e-12)
    assert np.linalg.norm(flat) == pytest.approx(1.0)


@pytest.mark.parametrize("max_norm", [-1.0, 0.0, float("nan"), float("inf")])
def test_clip_refuses_a_max_norm_it_cannot_honour(max_norm):
    grads = [np.array([3.0, 4.0])]
    with pytest.raises(ValueError, match="max_norm="):
        clip_grad_norm(grads, max_norm)
    np.testing.assert_array_equal(grads[0], [3.0, 4.0])  # untouched, not flipped


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"lr": float("inf")}, "lr=inf"),
        ({"lr": float("nan")}, "lr=nan"),
        ({"lr": "0.1"}, "lr='0.1'"),
        ({"eps": -1.0}, "eps=-1.0"),
        ({"eps": 0.0}, "eps=0.0"),
        ({"beta2": float("nan")}, "beta2=nan"),
    ],
)
def test_bad_adam_settings_are_refused_with_the_argument_named(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        Adam([np.zeros(1)], **kwargs)


def test_adam_needs_float_arrays_to_optimize():
    with pytest.raises(
        ValueError, match=r"^params is empty: nothing to optimize \(pass net.params\)$"
    ):
        Adam([])
    with pytest.raises(TypeError, match=r"^params\[1\] is list ; expected a float NumPy array$"):
        Adam([np.zeros(2), [0.0]])
    with pytest.raises(TypeError, match=r"params\[0\] is ndarray int64"):
        SGD([np.zeros(2, np.int64)], lr=0.1)


def test_adam_refuses_gradients_of_another_size():
    opt = Adam([np.zeros(3)])
    with pytest.raises(ValueError, match="grads hold 1 numbers; params hold 3"):
        opt.step([np.ones(1)])  # would broadcast over all three


def test_clip_leaves_a_norm_equal_to_the_limit_untouched_and_never_ends_above_it():
    # ||(3, 4)|| = 5: at the limit nothing is scaled (not even by 5 / (5 + 1e-12)); above
    # it, (6, 8) of norm 10 becomes (0.6, 0.8) and its norm is at most 1, not 1 + 1e-13.
    grads = [np.array([3.0, 4.0])]
    assert clip_grad_norm(grads, 5.0) == 5.0
    np.testing.assert_array_equal(grads[0], [3.0, 4.0])
    grads = [np.array([6.0]), np.array([8.0])]
    assert clip_grad_norm(grads, 1.0) == 10.0
    np.testing.assert_allclose(np.concatenate(grads), [0.6, 0.8], rtol=1e-12)
    norm = np.linalg.norm(np.concatenate(grads))
    assert norm <= 1.0, f"clipped norm {norm!r} is above max_norm 1.0"


def test_clip_refusal_says_why():
    with pytest.raises(ValueError) as e:
        clip_grad_norm([np.ones(2)], 0.0)
    expected = (
        "max_norm=0.0 must be a finite number > 0 (0 or less would flip or zero the gradient)"
    )
    assert str(e.value) == expected, f"mine {str(e.value)!r} vs {expected!r}"


def test_adam_defaults_move_the_first_step_by_1e_3():
    # lr = 1e-3 by default (Kingma & Ba's suggested setting): the first step is
    # lr * g / (|g| + eps) = 1e-3 / (1 + 1e-8) against the gradient's sign.
    p = [np.zeros(2)]
    Adam(p).step([np.array([1.0, -1.0])])
    np.testing.assert_allclose(p[0], [-1e-3 / (1 + 1e-8), 1e-3 / (1 + 1e-8)], rtol=1e-12)


def test_adam_with_both_betas_0_is_sign_like_steps_worked_by_hand():
    # beta1 = beta2 = 0 is allowed ([0, 1)): m = g, v = g^2, no bias correction to make
    # (1 - 0^t = 1), so each step is lr * g / (|g| + eps). lr 0.1, eps 0.5, from 1:
    # g = 2: 1 - 0.1 * 2 / 2.5 = 0.92;  g = -1: 0.92 + 0.1 * 1 / 1.5 = 0.92 + 1/15.
    p = [np.ones(1)]
    opt = Adam(p, lr=0.1, beta1=0.0, beta2=0.0, eps=0.5)
    opt.step([np.array([2.0])])
    assert p[0][0] == pytest.approx(0.92, rel=1e-12), p[0][0]
    opt.step([np.array([-1.0])])
    assert p[0][0] == pytest.approx(0.92 + 1 / 15, rel=1e-12), p[0][0]


def test_adam_refuses_an_infinite_eps_and_says_why():
    with pytest.raises(ValueError) as e:
        Adam([np.zeros(1)], eps=float("inf"))
    expected = (
        "eps=inf must be a finite number > 0 (it keeps m / (sqrt(v) + eps) finite where v = 0)"
    )
    assert str(e.value) == expected, f"mine {str(e.value)!r} vs {expected!r}"


def test_flat_view_finds_the_vector_that_the_arrays_tile_and_nothing_else():
    # The documented contract: the 1-D array the arrays tile back to back and in order;
    # None for anything else (then Adam updates array by array, with the same numbers).
    net = MLP([3, 4, 2], rng=np.random.default_rng(3))
    assert flat_view(net.params) is net.flat_params
    assert flat_view(net.params[:-1]) is None  # not the whole vector
    assert flat_view(net.params[::-1]) is None  # out of order
    assert flat_view([net.params[0], net.params[2]]) is None  # a gap
    one = np.arange(6.0).reshape(2, 3)
    view = flat_view([one])  # one contiguous array: itself, flattened
    assert view.shape == (6,) and np.shares_memory(view, one)
    x = np.arange(8.0)
    assert flat_view([x[0:8:2]]) is None  # strided: not contiguous
    y = np.arange(4.0)
    assert flat_view([y[0:4:2], y[2:4]]) is None  # strided, though addresses and sizes add up
    assert flat_view([x[4:8], x[0:4]]) is None  # both halves, swapped
    assert flat_view([x[0:4], x[4:8]]) is x
    assert flat_view([one[0], one[1]]) is one.base  # rows of a reshaped 1-D vector: it
    two = np.zeros((2, 3))
    assert flat_view([two[0], two[1]]) is None  # rows of an array that is 2-D itself
    assert flat_view([np.zeros(2), np.zeros(3)]) is None  # separate arrays
    assert flat_view([x[0:4], np.arange(8.0)[4:8]]) is None  # two different bases


def test_betas_changed_after_construction_are_used_in_every_line():
    # m, v and the bias corrections must all use the betas of the step, not a copy made
    # in __init__ (lesson 9's exercise changes beta2)
    rng = np.random.default_rng(5)
    grads = [rng.normal(size=7).astype(np.float32) for _ in range(3)]
    a, b = ([np.ones(7, np.float32)] for _ in range(2))
    built = Adam(a, lr=0.01, beta1=0.5, beta2=0.9)
    changed = Adam(b, lr=0.01)
    changed.beta1, changed.beta2 = 0.5, 0.9
    for g in grads:
        built.step([g])
        changed.step([g])
    np.testing.assert_array_equal(b[0], a[0])
    np.testing.assert_array_equal(changed.v, built.v)


def test_float32_parameters_get_adams_moments_in_float32_arithmetic():
    # After one step from m = v = 0: m = (1 - beta1) g and v = (1 - beta2) g^2, each product
    # rounded once in float32, the parameters' own precision (a float64 constant would
    # round differently on some of these 10,000 gradients, and cost float64 passes).
    rng = np.random.default_rng(3)
    w = np.zeros(10_000, np.float32)
    g = rng.standard_normal(10_000).astype(np.float32)
    adam = Adam([w], lr=1e-3)
    adam.step([g])
    np.testing.assert_array_equal(adam.m, np.float32(1 - 0.9) * g)
    np.testing.assert_array_equal(adam.v, (g * g) * np.float32(1 - 0.999))
    assert adam.m.dtype == adam.v.dtype == w.dtype == np.float32
