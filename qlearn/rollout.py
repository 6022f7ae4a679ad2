"""Running a fixed policy: one episode (:func:`rollout`) or many (:func:`evaluate`).

Every greedy episode in qlearn, whether evaluation at the end of training, ``qlearn
evaluate``, ``qlearn play`` or a test, goes through :func:`rollout`, so "how well does this
policy do" is measured one way everywhere: no exploration, undiscounted return, the episode
run until ``terminated`` or ``truncated``.

>>> from qlearn.envs import RobotArmEnv
>>> env = RobotArmEnv(width=3, height=1, start=(0, 0), target=(2, 0))
>>> rollout(lambda obs: 1, env, seed=0)            # "right", twice: -1 for the step, then 0
(-1.0, 2)
"""

import numpy as np

from qlearn.harness.config import check_positive_int, check_seed


def rollout(policy, env, *, seed=None, on_step=None):
    """One episode of ``policy`` (``obs -> action``) from ``env.reset(seed=seed)``; returns
    ``(undiscounted return, length)``. ``on_step(t, obs, action, reward)``, if given, sees
    every step (pictures and printouts hang on it)."""
    obs, _ = env.reset(seed=seed)
    ret, t, done = 0.0, 0, False
    while not done:
        action = policy(obs)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        if on_step is not None:
            on_step(t, obs, action, reward)
        ret, t, obs = ret + float(reward), t + 1, next_obs
        done = terminated or truncated
    return ret, t


def evaluate(policy, env, episodes, seed):
    """Undiscounted return of each of ``episodes`` episodes of ``policy`` with no
    exploration. The first reset uses ``seed``; later ones continue its stream."""
    check_positive_int("episodes", episodes)
    check_seed("seed", seed)
    return np.array(
        [rollout(policy, env, seed=seed if i == 0 else None)[0] for i in range(episodes)]
    )


def evaluate_side_by_side(act, envs, seeds):
    """Undiscounted return of one episode on each of ``envs``, env ``i`` reset with
    ``seeds[i]``, the episodes run in lockstep: at every step one call ``act(obs)`` of
    ``(B, obs_dim) -> (B,)`` actions for the ``B`` episodes still running (one batched
    forward pass of a network instead of ``B``). Each episode is what :func:`rollout` of
    ``lambda o: act(o[None])[0]`` plays from ``reset(seed=seeds[i])``; an env whose episode
    has ended is stepped no more (nothing like a vector env's autoreset starts another)."""
    if len(envs) != len(seeds) or not envs:
        raise ValueError(f"{len(envs)} envs and {len(seeds)} seeds: one seed per env, >= 1")
    for seed in seeds:
        check_seed("seed", seed)
    return play_side_by_side(act, envs, [env.reset(seed=int(s))[0] for env, s in zip(envs, seeds)])


def play_side_by_side(act, envs, obs):
    """The rest of one episode on each of ``envs``, each from its observation ``obs[i]``
    (the env just reset), in lockstep as :func:`evaluate_side_by_side` plays them."""
    returns = np.zeros(len(envs))
    running = list(range(len(envs)))
    while running:
        actions = act(np.stack([obs[i] for i in running]))
        still = []
        for i, action in zip(running, actions):
            obs[i], reward, terminated, truncated, _ = envs[i].step(int(action))
            returns[i] += float(reward)
            if not (terminated or truncated):
                still.append(i)
        running = still
    return returns


# Looking inside a trained agent: how its value estimates compare with what its greedy policy
# earns (lesson 11, benchmarks/dqn_variants.py): a positive gap between predicted Q and the
# realised return is overestimation (van Hasselt et al. 2016).


def q_estimate_vs_return(agent, env, episodes, seed, horizon=100):
    """How far the agent's value estimates are from what its greedy policy really earns.

    Runs greedy episodes and, for each of the first ``horizon`` steps, compares the
    predicted ``Q(s_t, a_t)`` with the discounted return actually collected from ``t`` on.
    Returns ``(mean predicted Q, mean realised return)``; a positive difference is
    overestimation. (An episode cut by a time limit at step ``T`` makes the realised return
    short by the value of the state it was cut in, discounted: ``gamma^(T - t) V(s_T)``.
    Keeping ``t`` below ``horizon`` keeps that under ``gamma^(T - horizon) max V``: on
    CartPole, ``0.99^400 * 100 ~ 1.8`` against Q-values near 100.)
    """
    gamma, predicted, realised = agent.config.gamma, [], []
    for i in range(episodes):
        qs, rewards = greedy_episode(agent, env, seed + i)
        g, returns_to_go = 0.0, []
        for r in reversed(rewards):
            g = r + gamma * g
            returns_to_go.append(g)
        returns_to_go.reverse()
        predicted += qs[:horizon]
        realised += returns_to_go[:horizon]
    return float(np.mean(predicted)), float(np.mean(realised))


def greedy_episode(agent, env, seed):
    """One greedy episode: ``Q(s_t, a_t)`` of each action taken, and each reward."""
    qs, rewards = [], []

    def act(obs):
        q = agent.q_values(obs[None])[0]
        qs.append(float(q.max()))  # Q(s_t, a_t) of the greedy action taken
        return int(q.argmax())

    rollout(act, env, seed=seed, on_step=lambda t, obs, action, reward: rewards.append(reward))
    return qs, rewards


def greedy_path_length(env, q, max_steps):
    """Steps the greedy policy ``argmax_a q[s]`` (first maximum) takes from a reset to a
    terminal state; None if it has not ended within ``max_steps`` (it loops)."""
    obs, _ = env.reset(seed=0)
    for step in range(1, max_steps + 1):
        obs, _, terminated, truncated, _ = env.step(int(np.argmax(q[obs])))
        if terminated or truncated:
            return step if terminated else None
    return None
