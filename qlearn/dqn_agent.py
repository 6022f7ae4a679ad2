"""The DQN agent (Mnih et al. 2015): an online network ``Q(s, .; theta)``, its lagged copy
(the *target network*) and Adam; how it acts, the TD targets it regresses on, and one
gradient step. :mod:`qlearn.dqn` holds its settings (:class:`qlearn.dqn.DQNConfig`) and the
training loop that feeds it from replay.

Each variant is a flag of the config, one visible branch here: ``double`` (the online net
picks ``a'``, :func:`qlearn.bellman.double_td_target`), ``dueling`` (another head),
``noisy`` (noisy layers instead of epsilon-greedy, :mod:`qlearn.noisy`) and
``distributional`` (C51 or QR-DQN heads and their targets, :mod:`qlearn.distributional`).
"""

import numpy as np

from qlearn.bellman import double_td_target, td_target
from qlearn.distributional import build_net, distributional_loss, distributional_target
from qlearn.losses import huber_loss, mse_loss
from qlearn.nn import MLP, hard_update, load_state_dict, soft_update, state_dict
from qlearn.noisy import mean_weights, reset_noise
from qlearn.optim import Adam, clip_grad_norm
from qlearn.schedules import parse


class DQNAgent:
    """An online network, its target copy and Adam. ``rng`` draws the initial weights and
    the exploration."""

    def __init__(self, obs_dim, n_actions, config, rng):
        sizes = [obs_dim, *config.hidden, n_actions]
        self.config, self.rng, self.n_actions = config, rng, n_actions
        self.noisy, self.distributional = config.noisy, config.distributional != "none"
        self.online, self.target = self.make_net(sizes, rng), self.make_net(sizes, rng)
        self.head = self.online.layers[-1]  # a distributional head turns outputs into Q
        self.sync_target(tau=1.0)
        if config.target_update_every == 0:  # no target network: bootstrap on the online net
            self.target = self.online
        # One flat vector each (qlearn.nn.Sequential): Adam, clipping and the target sync
        # are then one array operation instead of one per weight matrix.
        self.optimizer = Adam([self.online.flat_params], lr=parse(config.lr)(0))
        self.loss_fn = huber_loss if config.loss == "huber" else mse_loss

    def make_net(self, sizes, rng):
        c = self.config
        if not (self.noisy or self.distributional):
            return MLP(sizes, rng=rng, init=c.init, dueling=c.dueling)
        head = c.distributional if self.distributional else None
        return build_net(sizes, rng=rng, init=c.init, dueling=c.dueling, noisy=c.noisy,
                         head=head, atoms=c.atoms, v_min=c.v_min, v_max=c.v_max,
                         quantiles=c.quantiles, sigma0=c.sigma0)  # fmt: skip

    def _q(self, out):
        return self.head.q_values(out) if self.distributional else out  # (B, A)

    def q_values(self, obs_batch):
        """``Q(s, .)`` of the online network, ``(B, n_actions)``; caches nothing."""
        return self._q(self.online.predict(np.asarray(obs_batch, np.float32)))

    def act(self, obs, epsilon=0.0):
        """Epsilon-greedy on the online network; ``epsilon=0`` is greedy. A noisy agent
        draws new noise instead (its config has ``epsilon = 0``)."""
        if self.noisy:  # a new draw for every acting step (Fortunato et al. 2018, Alg. 1)
            reset_noise(self.online, self.rng)
        elif epsilon > 0.0 and self.rng.random() < epsilon:
            return int(self.rng.integers(self.n_actions))
        return int(self._q(self.online.predict(obs)).argmax())  # np.argmax costs more

    def greedy_action(self, obs):
        """The greedy action, with a noisy net's mean weights (greedy evaluation)."""
        if not self.noisy:
            return self.act(obs, 0.0)
        with mean_weights(self.online):
            return int(self._q(self.online.predict(obs)).argmax())

    def greedy_actions(self, obs_batch):
        """:meth:`greedy_action` of each row of ``obs_batch`` ``(B, obs_dim)``, in one
        forward pass: ``(B,)`` actions (evaluation episodes run side by side)."""
        if not self.noisy:
            return self.q_values(obs_batch).argmax(axis=1)
        with mean_weights(self.online):
            return self.q_values(obs_batch).argmax(axis=1)

    def targets(self, batch):
        """The TD targets ``y`` (B,) the update regresses Q(s, a) on, from the target net
        (for any number of rows: :func:`burst` asks for several batches' at once)."""
        gamma = self.config.gamma if batch.discount is None else batch.discount  # n-step: gamma^m
        next_q_target = self.target.predict(batch.next_obs)  # (B, A)
        if self.config.double:
            next_q_online = self.online.predict(batch.next_obs)  # (B, A)
            return double_td_target(
                batch.reward, next_q_online, next_q_target, batch.terminated, gamma
            )
        return td_target(batch.reward, next_q_target, batch.terminated, gamma)

    def distributional_targets(self, batch):
        """:meth:`targets` for a distributional head: the target distributions, (B, atoms)
        or (B, quantiles), at a* = argmax of the target net's Q (Double: the online's)."""
        gamma = self.config.gamma if batch.discount is None else batch.discount
        next_out_target = self.target.predict(batch.next_obs)  # (B, A, K)
        chooser = self.online.predict(batch.next_obs) if self.config.double else next_out_target
        a_star = self.head.q_values(chooser).argmax(axis=1)  # (B,)
        return distributional_target(
            self.head, next_out_target, a_star, batch.reward, batch.terminated, gamma
        )

    def update(self, batch, lr=None, y=None):
        """One gradient step on the batch (at learning rate ``lr``, if given); returns
        ``(loss, td_errors)``, the TD errors ``y - Q(s, a)`` (B,) for prioritized replay
        (distributional: see :func:`qlearn.distributional.distributional_loss`).
        ``y``: the batch's TD targets when they are already known (see :func:`burst`).
        ``batch.action`` must hold actions in [0, n_actions): they index the flat q
        unchecked, as every batch the replay buffer gives does."""
        if self.noisy:  # independent new noise for both nets at every update
            reset_noise(self.online, self.rng)
            reset_noise(self.target, self.rng)
        if y is None:
            y = self.distributional_targets(batch) if self.distributional else self.targets(batch)
        out = self.online.forward(batch.obs)  # (B, A[, K])
        if self.distributional:
            rows = np.arange(len(batch.action))
            loss, dtaken, td_errors = distributional_loss(
                self.head, out[rows, batch.action], y, batch.weights, self.config.kappa
            )
            dout = np.zeros(out.shape, out.dtype)
            dout[rows, batch.action] = dtaken  # only the taken actions get a gradient
        else:
            # Q(s_i, a_i) is entry i * A + a_i of the flat q: one index array, not a pair
            taken = np.arange(0, out.size, out.shape[1]) + batch.action  # (B,)
            q_sa = out.take(taken)  # (B,) = q[rows, batch.action]
            loss, dq_sa = self.loss_fn(q_sa, y, weights=batch.weights)
            dout = np.zeros(out.shape, out.dtype)  # np.zeros_like wraps this in Python
            dout.put(taken, dq_sa)  # only the taken actions get a gradient
            td_errors = y - q_sa
        self.online.backward(dout)
        if self.config.grad_clip > 0:
            clip_grad_norm([self.online.flat_grads], self.config.grad_clip)
        if lr is not None:
            self.optimizer.lr = lr
        self.optimizer.step([self.online.flat_grads])
        return loss, td_errors

    def sync_target(self, tau=None):
        """``target <- online`` (``tau`` = 1) or Polyak ``target <- (1 - tau) target + tau
        online``; ``tau`` defaults to ``config.tau``."""
        tau = self.config.tau if tau is None else tau
        if tau >= 1.0:
            hard_update([self.target.flat_params], [self.online.flat_params])
        else:
            soft_update([self.target.flat_params], [self.online.flat_params], tau)

    def state(self):
        """Everything that defines the trained agent, as named arrays for a checkpoint."""
        return (
            state_dict(self.online, "online.")
            | state_dict(self.target, "target.")
            | {f"adam.{k}": v for k, v in self.optimizer.state().items()}
        )

    def load_state(self, arrays):
        """The inverse of :meth:`state` (names and shapes are checked first; a mismatch
        raises ``ValueError``)."""
        load_state_dict(self.online, arrays, "online.")
        load_state_dict(self.target, arrays, "target.")
        self.optimizer.load_state({k[5:]: v for k, v in arrays.items() if k.startswith("adam.")})
