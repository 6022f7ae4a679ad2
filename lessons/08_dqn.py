# %% [markdown]
# # Lesson 8: DQN, a network in place of the table
#
# **You will learn** how DQN replaces the Q-table with the network of Lesson 6, why it
# needs a *replay buffer* and a *target network*, how one update is computed (and that it
# is still Lesson 1's TD target), and you will watch it solve CartPole-v1.
#
# **You need** Lessons 1, 6 and 7.
#
# **Key equations** (`qlearn/dqn.py`), for a mini-batch drawn from the replay buffer:
#
#     y      = r + gamma * (1 - terminated) * max_a' Q(s', a'; theta_target)   # td_target
#     loss   = mean_i (Q(s_i, a_i; theta) - y_i)^2
#     theta  <- Adam step on d loss / d theta;  every N steps: theta_target <- theta
#
# **Reading**: Mnih et al. (2015), "Human-level control through deep reinforcement
# learning", Nature 518 (Methods: experience replay, target network); Lin (1992) for replay.

# %%
import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

import qlearn
from qlearn.dqn import DQNAgent, DQNConfig, greedy_evaluate, train
from qlearn.plots import plot_learning_curve
from qlearn.replay import ReplayBuffer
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
# A small agent and a batch of 4 CartPole transitions from a random policy.

# %%
env = gym.make("CartPole-v1")
rng = np.random.default_rng(0)
config = DQNConfig(hidden=[16, 16])
agent = DQNAgent(4, 2, config, rng)
buffer = ReplayBuffer(100, (4,), rng=rng)
obs, _ = env.reset(seed=0)
for _ in range(40):
    action = int(rng.integers(2))
    next_obs, reward, terminated, truncated, _ = env.step(action)
    buffer.add(obs, action, reward, next_obs, terminated)     # the real s', even at truncation
    obs = next_obs if not (terminated or truncated) else env.reset()[0]
batch = buffer.sample(4)

next_q = agent.target.forward(batch.next_obs)                  # (B, A) from the target net
y = batch.reward + config.gamma * (1 - batch.terminated) * next_q.max(axis=1)
print("terminated:", batch.terminated, "\ntargets by hand:", y.round(4))
assert np.allclose(y, qlearn.td_target(batch.reward, next_q, batch.terminated, config.gamma))
assert np.allclose(y, agent.targets(batch))                    # what the agent trains on

# %% [markdown]
# The gradient only flows through Q(s_i, a_i) of the actions actually taken: the other
# action's output gets zero gradient. After one small step Q(s, a) is closer to y.

# %%
rows = np.arange(4)
before = np.abs(agent.q_values(batch.obs)[rows, batch.action] - y).mean()
agent.update(batch)
after = np.abs(agent.q_values(batch.obs)[rows, batch.action] - y).mean()
print(f"mean |Q(s,a) - y| before {before:.4f}, after one update {after:.4f}")
assert after < before

# %% [markdown]
# ## Solving CartPole-v1 with the default recipe
# 50,000 env steps (a few seconds in NumPy). The defaults and where each comes from are in
# `DQNConfig`'s docstring. One refinement matters most: **n-step returns**. The target
# sums 20 real rewards before it bootstraps,
#
#     y = r_t + gamma r_{t+1} + ... + gamma^19 r_{t+19} + gamma^20 (1 - terminated) max_a' Q_target(s_{t+20}, a')
#
# (`qlearn.replay.NStep` builds these transitions; `td_target` is unchanged, with
# `gamma = gamma^20`). With one-step targets, most failing runs balanced the pole but let
# the cart drift off the track: each target sync moves the news of an episode's end back
# by one step, and 200 syncs were not enough to reach the ~150 steps over which the drift
# builds. Measured on seeds 0-39: one-step 12 of the first 20 reach a greedy 475; 20-step,
# 39 of 40. The price: uncorrected n-step returns from epsilon-greedy data are biased
# toward the exploring policy's values (the exact-optimum tests use `n_step=1`).

# %%
result = train(gym.make("CartPole-v1"), DQNConfig(), seed=0)
returns = greedy_evaluate(result.agent, gym.make("CartPole-v1"), 20, seed=10_000)
print(f"trained {result.env_steps} steps in {result.wall_seconds:.1f} s; "
      f"greedy evaluation over 20 episodes: {returns.mean():.1f}")
assert returns.mean() >= 475

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4))
plot_learning_curve(result.returns, ax=ax1, title="DQN on CartPole-v1 (training returns)")
ax2.plot(result.losses, lw=0.5)
ax2.set(yscale="log", xlabel="gradient step", ylabel="loss", title="TD loss")
show(fig, "08_dqn_cartpole.png")

# %% [markdown]
# The loss does not fall to zero and need not: the targets move at every sync, and Q grows
# toward 1 / (1 - gamma) = 100 as the agent survives longer.
#
# ## Exercises
# 1. Train with `n_step=1` on seeds 0-4 and look at how the failing runs end: print the
#    cart position `obs[0]` at the last step of a greedy episode.
# 2. Train with `buffer_size=64` (almost no replay) on seeds 0-2. What happens?
# 3. Why does `buffer.add` store `terminated` but not `truncated`?
# 4. **Write it yourself.** Re-write `DQNAgent.targets` in `qlearn/dqn.py` (call
#    `qlearn.bellman.td_target`), then run `python -m qlearn check dqn_targets`; and
#    `NStep.push`, checked by `python -m qlearn check n_step`.
