# %% [markdown]
# # Lesson 10: DQN, a network in place of the table
#
# **You will learn** how DQN replaces the Q-table with the network of Lesson 8, why it
# needs a *replay buffer* and a *target network* (lesson 7 watched learning diverge
# without them), how one update is computed (and that it is still Lesson 1's TD target),
# and you will watch it solve CartPole-v1.
#
# **You need** Lessons 1, 8 and 9.
#
# **Key equations** (`qlearn/dqn.py`), for a mini-batch drawn from the replay buffer. The
# one-step target, worked by hand below:
#
#     y      = r + gamma * (1 - terminated) * max_a' Q(s', a'; theta_target)   # td_target
#     loss   = mean_i (Q(s_i, a_i; theta) - y_i)^2
#     theta  <- Adam step on d loss / d theta;  every N steps: theta_target <- theta
#
# and the *n-step* target the CartPole recipe actually trains on (`n_step = 20`; m = n,
# or fewer when the episode ends first; `qlearn.replay.NStep` builds these):
#
#     R_t = r_t + gamma r_{t+1} + ... + gamma^(m-1) r_{t+m-1}
#     y   = R_t + gamma^m * (1 - terminated) * max_a' Q(s_{t+m}, a'; theta_target)
#
# **Reading**: Mnih et al. (2015), "Human-level control through deep reinforcement
# learning", Nature 518 (Methods: experience replay, target network); Lin (1992) for replay;
# Sutton & Barto (2018), chapter 7 (n-step returns).

#
# **Time**: about 10 s on one CPU core (50,000 env steps); `QLEARN_FAST=1`: about 6 s (12,000).
# %%
import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

import qlearn
from qlearn.dqn import DQNAgent, DQNConfig, greedy_evaluate, train
from qlearn.drawing.plots import plot_learning_curve
from qlearn.replay import Batch, NStep, ReplayBuffer
from qlearn.teaching import fast_mode, show

# %% [markdown]
# ## Why replay, why a target network
# - Consecutive steps are almost the same state: a network trained on them in order sees
#   one corner of the state space at a time and forgets the rest. Sampling mini-batches
#   uniformly from the last 100k transitions breaks the correlation and reuses each one.
# - The target `y` depends on the network itself. If it moved with every step, the
#   regression would chase its own tail; a *copy* held fixed for N steps makes each stretch
#   of training an ordinary regression.
#
# ## One update, by hand
# A small agent and a batch of 4 CartPole transitions from a random policy: three drawn
# from the replay buffer and, on purpose, the step where the pole fell (`terminated = 1`).

# %%
env = gym.make("CartPole-v1")
rng = np.random.default_rng(0)
config = DQNConfig(hidden=[16, 16])
agent = DQNAgent(4, 2, config, rng)
buffer = ReplayBuffer(100, (4,), rng=rng)
obs, _ = env.reset(seed=0)
terminal_slot = None
while terminal_slot is None or len(buffer) < 40:
    action = int(rng.integers(2))
    next_obs, reward, terminated, truncated, _ = env.step(action)
    slot = buffer.add(obs, action, reward, next_obs, terminated)  # the real s', even at truncation
    if terminated and terminal_slot is None:
        terminal_slot = slot
    obs = next_obs if not (terminated or truncated) else env.reset()[0]
not_terminal = np.flatnonzero(buffer.terminated[: len(buffer)] == 0)
rows = np.append(rng.choice(not_terminal, 3, replace=False), terminal_slot)  # (4,) slots
batch = Batch(
    buffer.obs[rows],
    buffer.action[rows],
    buffer.reward[rows],
    buffer.next_obs[rows],
    buffer.terminated[rows],
    rows,
)

next_q = agent.target.predict(batch.next_obs)  # (B, A) from the target net; caches nothing
y = batch.reward + config.gamma * (1 - batch.terminated) * next_q.max(axis=1)
print(" r   terminated   max_a' Q_target(s', a')   y = r + 0.99 (1 - terminated) max")
for r, done, best, target in zip(batch.reward, batch.terminated, next_q.max(axis=1), y):
    print(f"{r:3.0f}   {done:5.0f}        {best:12.4f}            {target:8.4f}")
assert y[-1] == batch.reward[-1] == 1.0  # terminal row: y is just r
assert np.allclose(y, qlearn.td_target(batch.reward, next_q, batch.terminated, config.gamma))
assert np.allclose(y, agent.targets(batch))  # what the agent trains on

# %% [markdown]
# The last row is the pole falling: nothing follows a terminal state, so its target is the
# reward alone, whatever the network says about s'.
#
# The gradient only flows through Q(s_i, a_i) of the actions actually taken: the other
# action's output gets zero gradient. After one small step Q(s, a) is closer to y.

# %%
taken = np.arange(len(rows))
before = np.abs(agent.q_values(batch.obs)[taken, batch.action] - y).mean()
agent.update(batch)
after = np.abs(agent.q_values(batch.obs)[taken, batch.action] - y).mean()
print(f"mean |Q(s,a) - y| before {before:.4f}, after one update {after:.4f}")
assert after < before

# %% [markdown]
# ## Squared or Huber loss
# The update above minimises the mean squared TD error, whose gradient `2 d / N` grows with
# the error `d = Q(s, a) - y`: one wild target (a crash worth -100, a network still far
# off) can take one huge step. The Huber loss (`--loss huber`, the "error clipping" of
# Mnih et al. 2015) is the same parabola `0.5 d^2` within `delta` of 0 and a straight
# line beyond, so its gradient is `clip(d, -delta, delta) / N`: never more than `delta / N`.
# By hand, with `d = (0.5, 3)` and `delta = 1`: squared, the gradient is
# `2 (0.5, 3) / 2 = (0.5, 3)`; Huber, `(0.5, 1) / 2 = (0.25, 0.5)`.

# %%
d = np.array([0.5, 3.0])  # two TD errors, Q(s, a) - y
for name, loss_fn in (("squared", qlearn.losses.mse_loss), ("Huber", qlearn.losses.huber_loss)):
    loss, grad = loss_fn(d, np.zeros(2))
    print(f"{name:8s} loss {loss:.4f}  gradient {grad.tolist()}")
assert qlearn.losses.mse_loss(d, np.zeros(2))[1].tolist() == [0.5, 3.0]
assert qlearn.losses.huber_loss(d, np.zeros(2))[1].tolist() == [0.25, 0.5]

# %% [markdown]
# ## The n-step transition, by hand
# The recipe stores (s_t, a_t, R_t, s_{t+m}, terminated, gamma^m) instead of one step.
# Five steps of one episode through a 3-step `NStep`: the first transition it completes
# sums three rewards, and its discount is gamma^3.

# %%
n_step = NStep(3, gamma=0.99)
obs, _ = env.reset(seed=1)
completed = []
for t in range(5):
    next_obs, reward, terminated, truncated, _ = env.step(t % 2)
    completed += n_step.push(obs, t % 2, reward, next_obs, terminated, terminated or truncated)
    obs = next_obs
s0, a0, R0, s3, done0, discount0 = completed[0]
print(
    f"{len(completed)} transitions completed after 5 steps; the first: R = {R0:.4f} "
    f"(= 1 + 0.99 + 0.99^2 = {1 + 0.99 + 0.99**2:.4f}), discount {discount0:.6f} "
    f"(= 0.99^3)"
)
assert np.isclose(R0, 1 + 0.99 + 0.99**2) and np.isclose(discount0, 0.99**3)

# %% [markdown]
# ## Solving CartPole-v1 with the defaults
# The defaults and where each comes from are in `DQNConfig`'s docstring. Printed here,
# the settings that decide *when* learning happens:

# %%
recipe = DQNConfig(steps=12_000) if fast_mode() else DQNConfig()
for name in (
    "steps",
    "learning_starts",
    "train_every",
    "gradient_steps",
    "batch_size",
    "target_update_every",
    "n_step",
    "gamma",
    "epsilon",
):
    print(f"{name:20s} {getattr(recipe, name)}")
bursts = [s for s in range(recipe.learning_starts, recipe.steps) if s % recipe.train_every == 0]
print(
    f"-> {len(bursts)} bursts of {recipe.gradient_steps} gradient steps = "
    f"{len(bursts) * recipe.gradient_steps} updates of {recipe.batch_size} transitions"
)

# %% [markdown]
# - **Bursts.** The first `learning_starts` = 1,000 <!--out: learning_starts--> steps only
#   collect. After that, every `train_every` = 256 <!--out: train_every--> env steps the
#   agent stops and takes `gradient_steps` = 128 <!--out: gradient_steps--> gradient steps
#   in a row (0.5 updates per env step on average), then syncs the target network
#   (`target_update_every` = 256 <!--out: target_update_every-->: once per burst). So one
#   burst is exactly one "ordinary regression onto a fixed target" of the previous section.
#   It is also why a burst is cheap: with the buffer and the target network both fixed,
#   `train` draws all 128 batches first and computes their TD targets a few batches per
#   target-network forward, the same numbers for far fewer calls (the tutorial called
#   `predict` once per sample).
# - **n-step returns** (`n_step` = 20 <!--out: n_step-->) matter most: with one-step
#   targets, most failing runs balanced the pole but let the cart drift off the track: each
#   target sync moves the news of an episode's end back by one step, and 200 syncs were not
#   enough to reach the ~150 steps over which the drift builds. Measured on seeds 0-39:
#   one-step 12 of the first 20 reach a greedy 475; 20-step, 39 of 40. The price:
#   uncorrected n-step returns from epsilon-greedy data are biased toward the exploring
#   policy's values (the exact-optimum tests use `n_step=1`).
#
# Training's 50,000 <!--out full: trained--> env steps take about 8 s on one core of an
# idle machine (the whole lesson about 10 s; `benchmarks/README.md`, "BLAS threads").
# (`QLEARN_FAST=1` trains 12,000 <!--out fast: trained-->: enough to see the returns
# start to rise, not always enough to reach 475.)
#
# These defaults reach 475 on about 9 seeds in 10. `python -m qlearn train dqn --env
# CartPole-v1` runs CartPole's *recipe* instead: the same settings for three times the
# steps, with the learning rate falling to a tenth, so that the last updates polish the
# policy instead of shaking it. Its best evaluation's weights (the run folder's
# `best.npz`) reached 475 on all of 20 seeds it was not chosen on (benchmarks/README.md,
# "150k steps: the recipe that reaches 475 on every fresh seed"). The last weights missed
# on 5 of 140 seeds: a policy can still fall after its best, which is why it is kept.

# %%
result = train(gym.make("CartPole-v1"), recipe, seed=0)
returns = greedy_evaluate(result.agent, gym.make("CartPole-v1"), 20, seed=10_000)
print(
    f"trained {result.env_steps} env steps, {len(result.losses)} gradient steps, in "
    f"{result.wall_seconds:.1f} s; greedy evaluation over 20 episodes: {returns.mean():.1f}"
)
assert len(result.losses) == len(bursts) * recipe.gradient_steps  # the schedule above
if not fast_mode():
    assert returns.mean() >= 475

# %% [markdown]
# ## The learning curve and the loss
# The loss of single gradient steps is noise around a trend, so the right panel shows the
# mean loss of each burst (a dot per burst, at the env step it ran) and the range of its
# 128 steps, on a log scale.

# %%
burst_losses = np.reshape(result.losses, (len(bursts), recipe.gradient_steps))
means = burst_losses.mean(1)  # (bursts,)
peak = int(means.argmax())
print(
    f"mean loss of a burst: first {means[0]:.0f}, highest {means[peak]:.0f} "
    f"(at env step {bursts[peak]}), last {means[-1]:.0f}"
)
assert means[peak] > 2 * means[0]  # it rises while Q grows toward its values ...
if not fast_mode():
    assert means[-1] < 0.5 * means[peak]  # ... and falls as the fit catches up (below)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4))
title = "DQN on CartPole-v1: training returns, seed 0"
plot_learning_curve(result.returns, ax=ax1, title=title, env="CartPole-v1")
ax2.fill_between(
    bursts, burst_losses.min(1), burst_losses.max(1), alpha=0.25, label="min to max within a burst"
)
ax2.plot(bursts, burst_losses.mean(1), marker=".", label="mean over the burst")
ax2.set(
    yscale="log",
    xlabel="env step",
    ylabel="MSE loss (log scale)",
    title=f"TD loss: {recipe.gradient_steps} gradient steps every {recipe.train_every} env steps",
)
ax2.legend(loc="lower right")
ax2.grid(alpha=0.3)
show(
    fig,
    "10_dqn_cartpole.png",
    alt=(
        "Left: DQN's training returns on CartPole-v1 and their 100-episode mean against episode,"
        " with the maximum 500 and the solved level 475 as lines. Right, log scale: the mean TD"
        " loss of each burst of gradient steps (dots) and its range within the burst, against env"
        " step: it rises over the first few thousand steps, then falls."
    ),
)

# %% [markdown]
# The loss first *rises*, from about 70 <!--out full ~: a burst: first--> to about 250
# <!--out full ~: a burst...highest--> at env step 5,600 <!--out full ~: a burst...at env
# step-->: the network starts near Q = 0, and as the agent survives longer the values it
# must fit grow toward 1 / (1 - gamma) = 100, and the TD errors with them. Then, while the
# returns climb to 500, the fit catches up and the loss falls, to about 90 <!--out full ~:
# a burst...last--> at the end. It never falls to zero, and need not: the targets move at
# every sync. The loss is not a measure of progress; the returns are.
#
# ## Exercises
# 1. Train with `n_step=1` on seeds 0-4 and look at how the failing runs end: print the
#    cart position `obs[0]` at the last step of a greedy episode.
# 2. Train with `buffer_size=64` (almost no replay) on seeds 0-2. What happens?
# 3. Why does `buffer.add` store `terminated` but not `truncated`?
# 4. **Write it yourself.** Re-write `DQNAgent.targets` in `qlearn/dqn_agent.py` (call
#    `qlearn.bellman.td_target`), then run `python -m qlearn check dqn_targets`; and
#    `NStep.push`, checked by `python -m qlearn check n_step`; and `huber_loss` in
#    `qlearn/losses.py` (the loss and its gradient), checked by
#    `python -m qlearn check huber_loss`.
