"""Check a backward pass against centred finite differences (cs231n's gradient check).

For each entry ``x_i`` of an array, the centred difference

    (f(x + h e_i) - f(x - h e_i)) / (2 h)

has error O(h^2), against O(h) for a one-sided one. Run it in float64 with ``h ~ 1e-6``
and compare with the analytic gradient by relative error
``|a - n| / max(|a| + |n|, tiny)``: below 1e-6 is right; 1e-2 is a bug. Keep inputs away
from kinks (ReLU at 0), where the function has no derivative to match.

>>> x = np.array([1.0, -2.0, 3.0])
>>> numeric = numerical_gradient(lambda: float(np.sum(x ** 3)), x)
>>> relative_error(3 * x ** 2, numeric) < 1e-8
True
"""

import numpy as np


def numerical_gradient(f, x, h=1e-6):
    """dF/dx by centred differences, perturbing ``x`` in place (restored afterwards).
    ``f()`` must read ``x`` (e.g. a closure over it) and return a float."""
    grad = np.zeros(x.shape, dtype=np.float64)
    for i in np.ndindex(x.shape):
        old = x[i]
        x[i] = old + h
        f_plus = f()
        x[i] = old - h
        f_minus = f()
        x[i] = old
        grad[i] = (f_plus - f_minus) / (2 * h)
    return grad


def relative_error(analytic, numeric, tiny=1e-8):
    """``max_i |a_i - n_i| / max(|a_i| + |n_i|, tiny)``."""
    a, n = np.asarray(analytic, np.float64), np.asarray(numeric, np.float64)
    return float(np.max(np.abs(a - n) / np.maximum(np.abs(a) + np.abs(n), tiny)))


def check_layer(layer, x, rng, h=1e-6):
    """Gradient-check a layer (or network) at input ``x``: with a random upstream gradient
    ``dy``, ``L = sum(forward(x) * dy)`` has ``dL/dy = dy``. Returns
    ``{"x": err, "param0": err, ...}`` relative errors of ``backward``'s dx and grads."""
    dy = rng.normal(size=layer.forward(x).shape)
    dx = layer.backward(dy)

    def loss():
        return float(np.sum(layer.forward(x) * dy))

    errors = {"x": relative_error(dx, numerical_gradient(loss, x, h))}
    analytic = [g.copy() for g in layer.grads]
    for i, (p, g) in enumerate(zip(layer.params, analytic)):
        errors[f"param{i}"] = relative_error(g, numerical_gradient(loss, p, h))
    return errors
