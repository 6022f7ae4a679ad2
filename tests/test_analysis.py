"""qlearn/analysis.py: predicted Q against the discounted return actually earned, on a
3-step episode worked by hand."""

import numpy as np
import pytest

from qlearn.analysis import greedy_episode, q_estimate_vs_return
from qlearn.envs import RobotArmEnv


class FixedQ:
    """An agent whose Q(s, .) is the same everywhere: [0, 3, 1, 2], so greedy is 1 (right)."""

    class config:
        gamma = 0.5

    def q_values(self, obs_batch):
        return np.tile([0.0, 3.0, 1.0, 2.0], (len(obs_batch), 1))


def env():
    # 4 cells in a row, start x=0, target x=3: "right" x3 scores -2, -1, 0 (terminated).
    return RobotArmEnv(width=4, height=1, target=(3, 0), start=(0, 0), max_steps=10)


def test_greedy_episode_records_the_chosen_q_and_each_reward():
    qs, rewards = greedy_episode(FixedQ(), env(), seed=0)
    assert qs == [3.0, 3.0, 3.0] and rewards == [-2.0, -1.0, 0.0]


def test_predicted_q_is_compared_with_the_discounted_return_to_go():
    # Returns to go with gamma 0.5: G2 = 0, G1 = -1 + 0.5 * 0 = -1, G0 = -2 + 0.5 * -1 = -2.5.
    predicted, realised = q_estimate_vs_return(FixedQ(), env(), episodes=2, seed=0)
    assert predicted == 3.0 and realised == pytest.approx((-2.5 - 1.0 + 0.0) / 3)
    # horizon=2 keeps only the first two steps of each episode
    _, first_two = q_estimate_vs_return(FixedQ(), env(), episodes=1, seed=0, horizon=2)
    assert first_two == pytest.approx((-2.5 - 1.0) / 2)
