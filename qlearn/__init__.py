"""qlearn: Q-learning from scratch in NumPy, to read, run and test.

Read the package in this order; each module imports only what comes before it:

1. ``qlearn.envs``       - the RobotArm grid (an exactly solvable MDP) and observation wrappers
2. ``qlearn.bellman``    - the TD target and the tabular Q-learning update (pure functions)
3. ``qlearn.schedules``  - epsilon and alpha as functions of time
4. ``qlearn.tabular``    - Q-learning on a table, and value iteration for the exact Q*
5. ``qlearn.nn``         - Dense, ReLU, the dueling head, MLP: forward and backward by hand
6. ``qlearn.losses``     - MSE and Huber, each returning (loss, dpred)
7. ``qlearn.optim``      - SGD and Adam, kept apart from the layers; gradient clipping
8. ``qlearn.gradcheck``  - centred finite differences, to prove every backward pass right

>>> import qlearn
>>> qlearn.td_target(1.0, [0.0, 2.0], terminated=False, gamma=0.5)
2.0
"""

import gymnasium

from qlearn import schedules
from qlearn.bellman import double_td_target, q_update, td_target
from qlearn.envs import DiscretizeObservation, RobotArmEnv
from qlearn.losses import huber_loss, mse_loss
from qlearn.nn import MLP, Dense, DuelingHead, ReLU, Sequential
from qlearn.optim import SGD, Adam, clip_grad_norm
from qlearn.tabular import evaluate, greedy_policy, train, value_iteration

__version__ = "0.1.0"

if "qlearn/RobotArm-v0" not in gymnasium.registry:
    gymnasium.register(id="qlearn/RobotArm-v0", entry_point="qlearn.envs.robot_arm:RobotArmEnv")

__all__ = ["td_target", "double_td_target", "q_update", "RobotArmEnv", "DiscretizeObservation",
           "schedules", "value_iteration", "train", "evaluate", "greedy_policy",
           "Dense", "ReLU", "DuelingHead", "Sequential", "MLP", "mse_loss", "huber_loss",
           "SGD", "Adam", "clip_grad_norm"]
