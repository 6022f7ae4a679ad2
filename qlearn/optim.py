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
        # m and v are single flat vectors over all parameters: one array op per line of
        # Algorithm 1 instead of one per parameter array (6x fewer NumPy calls for an MLP).
        ends = np.cumsum([p.size for p in params])
        self._slices = [slice(int(e - p.size), int(e)) for p, e in zip(params, ends)]
        self.m = np.zeros(int(ends[-1]), dtype=params[0].dtype)
        self.v = np.zeros_like(self.m)
        self.t = 0

    def step(self, grads):
        self.t += 1
        g = np.concatenate([g.ravel() for g in grads])              # all gradients, flat
        m, v, b1, b2 = self.m, self.v, self.beta1, self.beta2
        m *= b1
        m += (1.0 - b1) * g
        v *= b2
        v += (1.0 - b2) * (g * g)
        # The bias corrections folded into one step size (Kingma & Ba, end of section 2):
        # lr * m_hat / (sqrt(v_hat) + eps) == step_size * m / (sqrt(v) + eps_hat).
        c1, c2 = 1.0 - b1 ** self.t, 1.0 - b2 ** self.t
        step_size, eps_hat = self.lr * np.sqrt(c2) / c1, self.eps * np.sqrt(c2)
        update = m / (np.sqrt(v) + eps_hat)
        update *= step_size
        for p, sl in zip(self.params, self._slices):
            p -= update[sl].reshape(p.shape)

    def state(self):
        """Arrays to checkpoint (``m``, ``v``, ``t``) so a resumed run is identical."""
        return {"m": self.m, "v": self.v, "t": np.array(self.t)}

    def load_state(self, arrays):
        self.m[...], self.v[...] = arrays["m"], arrays["v"]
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
