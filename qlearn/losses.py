"""Regression losses that return ``(loss, dpred)``: the value and its gradient.

With ``d = pred - target`` over ``N`` elements and optional per-sample weights ``w``
(prioritized replay's importance weights; 1 by default):

    mse:    loss = (1/N) sum_i w_i d_i^2                    dpred_i = 2 w_i d_i / N
    huber:  l_i  = 0.5 d_i^2            if |d_i| <= delta   dpred_i = w_i clip(d_i, -delta, delta) / N
                 = delta (|d_i| - delta/2)  otherwise
            loss = (1/N) sum_i w_i l_i

Huber (the "smooth L1" of Mnih et al. 2015's error clipping) is quadratic near 0 and linear
beyond ``delta``, so one wild TD error cannot blow up the gradient.

>>> loss, d = huber_loss(np.array([0.5, 3.0]), np.zeros(2))
>>> float(loss), d.tolist()                # (0.125 + 2.5) / 2; clip(0.5), clip(3) over 2
(1.3125, [0.25, 0.5])
"""

import numpy as np


def _weights(pred, weights):
    if weights is None:
        return None
    w = np.asarray(weights, dtype=pred.dtype)
    if w.shape != pred.shape[:1]:
        raise ValueError(f"weights have shape {w.shape}; expected one per sample "
                         f"{pred.shape[:1]}")
    return w.reshape(w.shape + (1,) * (pred.ndim - 1))


def mse_loss(pred, target, weights=None):
    """Mean squared error and its gradient with respect to ``pred``."""
    d = pred - target
    w = _weights(pred, weights)
    sq = d * d if w is None else w * d * d
    return float(sq.mean()), (2.0 / d.size) * (d if w is None else w * d)


def huber_loss(pred, target, delta=1.0, weights=None):
    """Huber loss with threshold ``delta`` and its gradient with respect to ``pred``."""
    if delta <= 0:
        raise ValueError(f"delta={delta!r} must be > 0")
    d = pred - target
    abs_d = np.abs(d)
    per = np.where(abs_d <= delta, 0.5 * d * d, delta * (abs_d - 0.5 * delta))
    grad = np.clip(d, -delta, delta)
    w = _weights(pred, weights)
    if w is not None:
        per, grad = w * per, w * grad
    return float(per.mean()), grad / d.size
