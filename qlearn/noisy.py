"""Noisy networks (Fortunato et al. 2018): a linear layer whose weights carry learned noise,
so that the network explores by itself and epsilon-greedy is no longer needed.

:class:`NoisyDense` is ``y = x @ W + b`` with ``W = W_mu + W_sigma * eps_W`` and
``b = b_mu + b_sigma * eps_b``: ``W_mu``, ``W_sigma``, ``b_mu`` and ``b_sigma`` are learned,
the noise is not. *Factorised* Gaussian noise (section 3.1), with ``p`` inputs, ``q``
outputs, ``f(x) = sgn(x) sqrt(|x|)`` and two draws ``eps_in ~ N(0, I_p)``,
``eps_out ~ N(0, I_q)``::

    eps_W = outer(f(eps_in), f(eps_out))     # (p, q): p + q draws, not p q
    eps_b = f(eps_out)                       # (q,)
    mu ~ U[-1/sqrt(p), 1/sqrt(p)],  sigma = sigma0 / sqrt(p),  sigma0 = 0.5   (section 3.2)

Backward at fixed noise, with ``dW = x.T @ dy`` and ``db = dy.sum(0)`` as for Dense::

    dW_mu = dW;   dW_sigma = dW * eps_W;   db_mu = db;   db_sigma = db * eps_b
    dx = dy @ W.T

The noise changes only when :func:`reset_noise` draws it again from the generator it is
given; the DQN agent does so before each acting step and each update, for the online and
the target net apart (easy to get wrong: one noise shared by both, or never resampled).
Greedy evaluation uses the mean weights ``W_mu``, ``b_mu``: ``with mean_weights(net): ...``.
The layer speaks :mod:`qlearn.nn`'s protocol, so :class:`qlearn.nn.Sequential` keeps its
four parameters in the one flat vector (Adam, clipping and the target copy are unchanged);
the noise arrays are not parameters: copying ``flat_params`` to the target net copies mu
and sigma, never the online net's noise.

>>> rng = np.random.default_rng(0)
>>> layer = NoisyDense(3, 2, rng=rng)
>>> [p.shape for p in layer.params]                # W_mu, W_sigma, b_mu, b_sigma
[(3, 2), (3, 2), (2,), (2,)]
>>> x = np.ones((1, 3), np.float32)
>>> with mean_weights(layer):                      # greedy: x @ W_mu + b_mu
...     bool(np.allclose(layer.predict(x), x @ layer.W_mu + layer.b_mu))
True
"""

from contextlib import contextmanager

import numpy as np

from qlearn.nn import _check_rng, _kept, _not_yet


def scale_noise(x):
    """``f(x) = sgn(x) sqrt(|x|)`` (Fortunato et al. 2018, section 3.1)."""
    return np.sign(x) * np.sqrt(np.abs(x))


class NoisyDense:
    """``y = x @ (W_mu + W_sigma * eps_W) + (b_mu + b_sigma * eps_b)``, factorised noise
    (see the module docstring). ``mean_weights = True`` uses ``W_mu``, ``b_mu`` alone."""

    param_names = ("W_mu", "W_sigma", "b_mu", "b_sigma")

    def __init__(self, in_features, out_features, *, rng, sigma0=0.5, dtype=np.float32):
        _check_rng(rng)
        if not 0 <= sigma0 < np.inf:
            raise ValueError(f"sigma0={sigma0!r} must be a finite number >= 0")
        bound = 1.0 / np.sqrt(in_features)  # 1 / sqrt(p): fan-in, not fan-out
        shape = (in_features, out_features)
        w_mu = rng.uniform(-bound, bound, shape)  # (p, q)
        b_mu = rng.uniform(-bound, bound, out_features)  # (q,)
        sigma = sigma0 / np.sqrt(in_features)
        params = [w_mu, np.full(shape, sigma), b_mu, np.full(out_features, sigma)]
        self.bind([a.astype(dtype) for a in params], [np.zeros_like(a, dtype) for a in params])
        self.mean_weights, self.x, self.dtype = False, None, np.dtype(dtype)
        self.eps_W, self.eps_b = np.zeros(shape, dtype), np.zeros(out_features, dtype)
        self.W, self._1 = np.zeros(shape, dtype), np.ones(0, dtype)  # forward's W; ones
        self._W_predict = np.zeros(shape, dtype)  # predict's W, apart from forward's
        self.reset_noise(rng)

    def bind(self, params, grads):
        (self.W_mu, self.W_sigma, self.b_mu, self.b_sigma) = params
        (self.dW_mu, self.dW_sigma, self.db_mu, self.db_sigma) = grads
        self.params, self.grads = list(params), list(grads)

    def reset_noise(self, rng):
        """Draw new ``eps_in`` then ``eps_out`` from ``rng``; fixed until the next call."""
        eps_in = scale_noise(rng.standard_normal(self.W_mu.shape[0]))  # (p,) f(eps_in)
        eps_out = scale_noise(rng.standard_normal(self.W_mu.shape[1]))  # (q,) f(eps_out)
        np.outer(eps_in, eps_out, out=self.eps_W)  # (p, q), in place: no new array
        self.eps_b[...] = eps_out  # (q,)

    def weights(self, out=None):
        """The ``(W, b)`` the forward pass uses now; a noisy ``W`` is written into ``out``
        (a ``(p, q)`` array) if given."""
        if self.mean_weights:
            return self.W_mu, self.b_mu
        w = np.multiply(self.W_sigma, self.eps_W, out=out)  # (p, q)
        w += self.W_mu  # W = W_mu + W_sigma * eps_W
        return w, self.b_mu + self.b_sigma * self.eps_b

    def forward(self, x):
        self.x = x  # kept for dW
        w, b = self.weights(out=self.W)  # a noisy W is written into the W kept for dx
        if self.mean_weights:
            self.W[...] = w  # W_mu, kept for dx too
        y = x.dot(self.W)  # (B, q)
        y += b
        return y

    def predict(self, x):
        w, b = self.weights(out=self._W_predict)  # a kept array: no new (p, q) one a call
        y = x.dot(w)  # (B, q)
        y += b
        return y

    def backward(self, dy):
        if self.x is None:
            raise _not_yet(self)
        # as Dense.backward: .dot into out= when the dtypes match, db as ones @ dy
        product = np.ndarray.dot if self.x.dtype == dy.dtype == self.dW_mu.dtype else np.matmul
        product(self.x.T, dy, out=self.dW_mu)  # (p, q) dW_mu = dW = x.T @ dy
        self._1 = _kept(self._1, dy.shape[:1], dy.dtype, 1.0)  # (B,) ones
        product(self._1, dy, out=self.db_mu)  # (q,) db_mu = db = dy.sum(0)
        if self.mean_weights:  # sigma took no part in the forward pass
            self.dW_sigma[...], self.db_sigma[...] = 0, 0
        else:
            np.multiply(self.dW_mu, self.eps_W, out=self.dW_sigma)  # dW * eps_W
            np.multiply(self.db_mu, self.eps_b, out=self.db_sigma)  # db * eps_b
        return dy.dot(self.W.T)  # (B, p)


def noisy_layers(net):
    """Every :class:`NoisyDense` in ``net``, in parameter order (through heads' streams)."""
    if isinstance(net, NoisyDense):
        return [net]
    children = getattr(net, "layers", []) + getattr(net, "streams", [])
    return [layer for child in children for layer in noisy_layers(child)]


def reset_noise(net, rng):
    """Draw new noise for every noisy layer of ``net`` from ``rng``."""
    for layer in noisy_layers(net):
        layer.reset_noise(rng)


@contextmanager
def mean_weights(net):
    """``with mean_weights(net):`` every noisy layer uses ``W_mu``, ``b_mu`` (greedy
    evaluation, Fortunato et al. 2018); the previous mode comes back afterwards."""
    layers = noisy_layers(net)
    before = [layer.mean_weights for layer in layers]
    for layer in layers:
        layer.mean_weights = True
    try:
        yield net
    finally:
        for layer, mode in zip(layers, before):
            layer.mean_weights = mode
