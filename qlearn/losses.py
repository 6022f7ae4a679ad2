"""Regression losses that return ``(loss, dpred)``: the value and its gradient.

With ``d = pred - target`` over ``N`` elements and optional per-sample weights ``w``
(prioritized replay's importance weights; 1 by default):

    mse:    loss = (1/N) sum_i w_i d_i^2        dpred_i = 2 w_i d_i / N
    huber:  l_i  = 0.5 d_i^2            if |d_i| <= delta
                 = delta (|d_i| - delta/2)  otherwise
            loss = (1/N) sum_i w_i l_i          dpred_i = w_i clip(d_i, -delta, delta) / N

Huber (the "smooth L1" of Mnih et al. 2015's error clipping) is quadratic near 0 and linear
beyond ``delta``, so one wild TD error cannot blow up the gradient.

Both sums are computed as dot products, one NumPy call each instead of a square, a
weighting and a mean (each a new array). For Huber that uses, with ``c = clip(d, -delta,
delta)`` (which is also the gradient), ``l_i = c_i d_i - 0.5 c_i^2``: it is ``0.5 d_i^2``
where ``c = d``, and ``delta |d_i| - 0.5 delta^2`` where ``c = +-delta``, so no branch.

>>> loss, d = huber_loss(np.array([0.5, 3.0]), np.zeros(2))
>>> float(loss), d.tolist()                # (0.125 + 2.5) / 2; clip(0.5), clip(3) over 2
(1.3125, [0.25, 0.5])
"""

import numpy as np


def _difference(pred, target):
    d = pred - target  # (B, ...), a new array we may reuse
    return d if d.dtype.kind == "f" else d.astype(np.float64)


def _weights(pred, weights):
    if weights is None:
        return None
    w = np.asarray(weights, dtype=pred.dtype)
    if w.shape != pred.shape[:1]:
        raise ValueError(f"weights have shape {w.shape}; expected one per sample {pred.shape[:1]}")
    return w.reshape(w.shape + (1,) * (pred.ndim - 1))


def mse_loss(pred, target, weights=None):
    """Mean squared error and its gradient with respect to ``pred``."""
    d = _difference(pred, target)
    w = _weights(pred, weights)
    wd = d if w is None else w * d
    loss = float(np.vdot(wd, d)) / d.size  # (1/N) sum_i w_i d_i^2
    wd *= 2.0 / d.size  # in place: wd is our own array
    return loss, wd


def huber_loss(pred, target, delta=1.0, weights=None):
    """Huber loss with threshold ``delta`` and its gradient with respect to ``pred``."""
    if not 0 < delta < np.inf:
        raise ValueError(f"delta={delta!r} must be a finite number > 0")
    d = _difference(pred, target)
    grad = np.clip(d, -delta, delta)
    w = _weights(pred, weights)
    wgrad = grad if w is None else w * grad
    loss = float(np.vdot(wgrad, d) - 0.5 * np.vdot(wgrad, grad)) / d.size  # w_i l_i summed
    wgrad /= d.size
    return loss, wgrad
