"""Environments: the RobotArm grid and wrappers that make gymnasium envs tabular or
network-friendly. Importing :mod:`qlearn` registers ``qlearn/RobotArm-v0``."""

from qlearn.envs.make import make
from qlearn.envs.robot_arm import ACTION_ARROWS, RobotArmEnv
from qlearn.envs.wrappers import DiscretizeObservation, OneHotObservation

__all__ = ["RobotArmEnv", "ACTION_ARROWS", "DiscretizeObservation", "OneHotObservation", "make"]
