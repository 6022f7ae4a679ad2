"""A network's parameters as data: copied or averaged into another network (DQN's target
network, :meth:`qlearn.dqn.DQNAgent.sync_target`), and named for a checkpoint.

``hard_update`` and ``soft_update`` take two matching lists of arrays: ``net.params``, or
``[net.flat_params]`` (:class:`qlearn.nn.Sequential`) for one operation over every weight
at once. ``state_dict`` and ``load_state_dict`` take the network itself and name each array
as ``net.param_names()`` does (``"0.W"``, ``"0.b"``, ...), behind an optional prefix.

>>> import numpy as np
>>> target, online = [np.array([0.0, 4.0])], [np.array([2.0, 2.0])]
>>> soft_update(target, online, tau=0.25)    # 0.75 * target + 0.25 * online
>>> target[0].tolist()
[0.5, 3.5]
>>> from qlearn.nn import MLP
>>> sorted(state_dict(MLP([2, 3, 1], rng=np.random.default_rng(0)), prefix="online."))
['online.0.W', 'online.0.b', 'online.2.W', 'online.2.b']
"""


def hard_update(target_params, params):
    """``target <- online``, in place (DQN's periodic target-network sync). Pass
    ``[target.flat_params], [online.flat_params]`` for one copy instead of one per array."""
    for t, p in zip(target_params, params, strict=True):
        t[...] = p


def soft_update(target_params, params, tau):
    """Polyak averaging ``target <- (1 - tau) * target + tau * online``, in place."""
    if not 0.0 < tau <= 1.0:
        raise ValueError(f"tau={tau!r} must be in (0, 1]")
    for t, p in zip(target_params, params, strict=True):
        t *= 1.0 - tau
        t += tau * p


def state_dict(net, prefix=""):
    """``{name: array}`` of the network's parameters (copies)."""
    return {prefix + n: p.copy() for n, p in zip(net.param_names(), net.params)}


def load_state_dict(net, arrays, prefix=""):
    """Copy ``arrays`` into the network's parameters, after checking that every name is
    there with the right shape; the ``ValueError`` lists what does not fit, and nothing
    is changed then."""
    problems = []
    for name, p in zip(net.param_names(), net.params):
        a = arrays.get(prefix + name)
        if a is None:
            problems.append(f"missing {prefix + name} (shape {p.shape})")
        elif a.shape != p.shape:
            problems.append(f"{prefix + name} has shape {a.shape}, the network needs {p.shape}")
    expected = {prefix + n for n in net.param_names()}
    extra = sorted(k for k in arrays if k.startswith(prefix) and k not in expected)
    problems += [f"unexpected {k}" for k in extra]
    if problems:
        raise ValueError("the saved parameters do not fit this network: " + "; ".join(problems))
    for name, p in zip(net.param_names(), net.params):
        p[...] = arrays[prefix + name]
