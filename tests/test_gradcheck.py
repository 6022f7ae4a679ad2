"""qlearn/gradcheck.py, the tool every gradient test leans on: exact on a quadratic (whose
centred difference has no truncation error), the relative error worked by hand, and a
layer with a wrong backward caught."""

import numpy as np
import pytest

from qlearn.gradcheck import check_layer, numerical_gradient, relative_error


def test_centred_differences_of_a_quadratic_match_its_gradient_and_restore_x():
    rng = np.random.default_rng(0)
    a, x = rng.normal(size=(4, 4)), rng.normal(size=4)
    before = x.copy()
    numeric = numerical_gradient(lambda: float(x @ a @ x), x)
    np.testing.assert_allclose(numeric, (a + a.T) @ before, atol=1e-8)  # d(x'Ax)/dx
    np.testing.assert_array_equal(x, before)  # every entry put back


def test_relative_error_worked_by_hand():
    assert relative_error([1.0], [1.1]) == pytest.approx(0.1 / 2.1, rel=1e-12)
    assert relative_error([2.0, -1.0], [2.0, -1.0]) == 0.0
    assert relative_error([0.0], [0.0]) == 0.0  # no 0 / 0: the denominator is at least tiny
    assert relative_error([1e-9], [0.0]) == pytest.approx(0.1, rel=1e-12)  # 1e-9 / tiny


class Scale:
    """``y = w * x`` elementwise; ``wrong=True`` forgets the 2 of a squared weight."""

    def __init__(self, w, squared=False, wrong=False):
        self.w, self.squared, self.wrong = w, squared, wrong
        self.params, self.grads = [w], [np.zeros_like(w)]

    def forward(self, x):
        self.x = x
        return (self.w**2 if self.squared else self.w) * x

    def backward(self, dy):
        factor = 1.0 if self.wrong else 2.0
        dw = factor * self.w if self.squared else np.ones_like(self.w)  # d(w^2)/dw = 2w
        self.grads[0][...] = dw * (self.x * dy).sum(axis=0)  # (5,): summed over the batch
        return (self.w**2 if self.squared else self.w) * dy


def test_check_layer_passes_a_right_backward_and_flags_a_wrong_one():
    rng = np.random.default_rng(1)
    x, w = rng.normal(size=(3, 5)), rng.normal(size=5)
    right = check_layer(Scale(w.copy(), squared=True), x.copy(), rng)
    assert max(right.values()) < 1e-7, right
    wrong = check_layer(Scale(w.copy(), squared=True, wrong=True), x.copy(), rng)
    assert wrong["x"] < 1e-7 and wrong["param0"] > 0.3, wrong  # 1 vs 2: error 1/3
