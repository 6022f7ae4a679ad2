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

from qlearn.config import check_positive_int, check_seed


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
