"""Optimizers, kept apart from the layers: each holds a list of parameter arrays and
updates them in place from a matching list of gradients with ``step(grads)``.

SGD:  ``p <- p - lr * g``

Adam (Kingma & Ba 2015, Algorithm 1), at step ``t = 1, 2, ...``::

    m <- beta1 * m + (1 - beta1) * g            # first moment (mean of g)
    v <- beta2 * v + (1 - beta2) * g^2          # second moment (uncentred variance)
    m_hat = m / (1 - beta1^t)                   # bias correction: m, v start at 0
    v_hat = v / (1 - beta2^t)
    p <- p - lr * m_hat / (sqrt(v_hat) + eps)

On the first step ``m_hat = g`` and ``v_hat = g^2``, so every parameter moves by almost
exactly ``lr``, whatever the scale of its gradient.

>>> p = [np.array([1.0, -2.0])]
>>> opt = Adam(p, lr=0.1)
>>> opt.step([np.array([1000.0, -0.001])])
>>> p[0].round(4).tolist()        # each moved by ~lr against its gradient's sign
[0.9, -1.9]
"""

import numpy as np


class SGD:
    def __init__(self, params, lr):
        if not lr > 0:
            raise ValueError(f"lr={lr!r} must be > 0")
        self.params, self.lr = params, lr

    def step(self, grads):
        for p, g in zip(self.params, grads):
            p -= self.lr * g


class Adam:
    def __init__(self, params, lr=1e-3, beta1=0.9, beta2=0.999, eps=1e-8):
        if not lr > 0:
            raise ValueError(f"lr={lr!r} must be > 0")
        for name, beta in (("beta1", beta1), ("beta2", beta2)):
            if not 0.0 <= beta < 1.0:
                raise ValueError(f"{name}={beta!r} must be in [0, 1)")
        self.params, self.lr, self.beta1, self.beta2, self.eps = params, lr, beta1, beta2, eps
        self.m = [np.zeros_like(p) for p in params]
        self.v = [np.zeros_like(p) for p in params]
        self.t = 0

    def step(self, grads):
        self.t += 1
        # Algorithm 1 with the bias corrections folded into one step size (Kingma & Ba,
        # end of section 2): identical to m_hat / (sqrt(v_hat) + eps), fewer array ops.
        c1, c2 = 1.0 - self.beta1 ** self.t, 1.0 - self.beta2 ** self.t
        step_size = self.lr * np.sqrt(c2) / c1
        eps_hat = self.eps * np.sqrt(c2)
        for p, g, m, v in zip(self.params, grads, self.m, self.v):
            m *= self.beta1
            m += (1.0 - self.beta1) * g
            v *= self.beta2
            v += (1.0 - self.beta2) * (g * g)
            p -= step_size * m / (np.sqrt(v) + eps_hat)

    def state(self):
        """Arrays to checkpoint (``m.i``, ``v.i``, ``t``) so a resumed run is identical."""
        arrays = {f"m.{i}": m for i, m in enumerate(self.m)}
        arrays |= {f"v.{i}": v for i, v in enumerate(self.v)}
        return arrays | {"t": np.array(self.t)}

    def load_state(self, arrays):
        for i, (m, v) in enumerate(zip(self.m, self.v)):
            m[...], v[...] = arrays[f"m.{i}"], arrays[f"v.{i}"]
        self.t = int(arrays["t"])


def clip_grad_norm(grads, max_norm):
    """Scale all gradients in place so their global L2 norm is at most ``max_norm``;
    returns the norm before clipping."""
    total = float(np.sqrt(sum(float(np.vdot(g, g)) for g in grads)))
    if total > max_norm:
        scale = max_norm / (total + 1e-12)
        for g in grads:
            g *= scale
    return total
