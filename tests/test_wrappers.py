"""qlearn/envs/wrappers.py: binning by hand, bad bins refused, one-hot cells."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from qlearn.envs import DiscretizeObservation, OneHotObservation, RobotArmEnv


def cartpole(bins=(1, 1, 6, 3), low=(0, 0, -0.2, -1.0), high=(0, 0, 0.2, 1.0)):
    return DiscretizeObservation(gym.make("CartPole-v1"), bins, low, high)


def test_equal_width_bins_worked_by_hand():
    env = cartpole(bins=(2, 1, 4, 3), low=(-1, 0, -0.2, -1.0), high=(1, 0, 0.2, 1.0))
    # theta bins of width 0.1: [-0.2,-0.1) [-0.1,0) [0,0.1) [0.1,0.2]; theta_dot width 2/3
    cases = {
        (-0.5, 9, -0.15, -0.9): [0, 0, 0, 0],
        (0.5, -9, -0.05, 0.0): [1, 0, 1, 1],
        (0.0, 0, 0.0, 0.34): [1, 0, 2, 2],
        (0.99, 0, 0.19, 0.9): [1, 0, 3, 2],
    }
    for obs, expected in cases.items():
        np.testing.assert_array_equal(env.observation(np.array(obs)), expected)


def test_values_outside_are_clipped_into_the_edge_bins():
    env = cartpole()
    np.testing.assert_array_equal(env.observation(np.array([0, 0, -5.0, 50.0])), [0, 0, 0, 2])
    np.testing.assert_array_equal(env.observation(np.array([0, 0, 0.2, -50.0])), [0, 0, 5, 0])


def test_space_is_multidiscrete_bins_and_obs_belong_to_it():
    env = cartpole()
    assert env.observation_space == spaces.MultiDiscrete([1, 1, 6, 3])
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        assert env.observation_space.contains(obs)
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            obs, _ = env.reset()


def test_one_bin_dimension_is_ignored_even_with_infinite_bounds():
    env = DiscretizeObservation(
        gym.make("CartPole-v1"),
        (1, 1, 2, 2),
        (-np.inf, -np.inf, -0.2, -1),
        (np.inf, np.inf, 0.2, 1),
    )
    for x in (1e9, -1e9, 0.0, 1.0, -1.0):
        assert env.observation(np.array([x, x, 0.1, -0.5])).tolist() == [0, 0, 1, 0], x


def test_only_a_flat_box_can_be_discretized():
    grid = RobotArmEnv()
    with pytest.raises(
        ValueError,
        match=r"^DiscretizeObservation needs a 1-D Box observation; "
        r"got MultiDiscrete",
    ):
        DiscretizeObservation(grid, [2, 2], [0, 0], [1, 1])

    class Image(gym.Env):
        observation_space = spaces.Box(0, 1, (2, 2))
        action_space = spaces.Discrete(2)

    with pytest.raises(ValueError, match=r"needs a 1-D Box observation; got Box"):
        DiscretizeObservation(Image(), [2, 2], [0, 0], [1, 1])


@pytest.mark.parametrize(
    "bins, low, high, fragment",
    [
        (
            (1, 6, 3),
            (0, 0, 0),
            (1, 1, 1),
            "bins=\\[1, 6, 3\\] has 3 entries; the observation has 4",
        ),
        ((1, 1, 0, 3), (0,) * 4, (1,) * 4, "must be positive whole numbers"),
        ((1, 1, 6, 3), (0, 0, 0.2, -1), (0, 0, 0.2, 1), "dimension 2: low=0.2 and high=0.2"),
        ((1, 1, 6, 3), (0, 0, 0.3, -1), (0, 0, 0.2, 1), "low < high"),
        (
            (1, 1, 6, 3),
            (0, 0, -0.2),
            (0, 0, 0.2, 1),
            r"^low=\[0.0, 0.0, -0.2\] has 3 entries; the observation has 4 dimensions$",
        ),
        ((1, 1, 6, 3), (0, 0, -0.2, -1), (0, 0.2, 1), r"^high=\[0.0, 0.2, 1.0\] has 3 entries"),
    ],
)
def test_bad_bins_or_bounds_name_the_value(bins, low, high, fragment):
    with pytest.raises(ValueError, match=fragment):
        DiscretizeObservation(gym.make("CartPole-v1"), bins, low, high)


def test_one_hot_grid_cells():
    env = OneHotObservation(RobotArmEnv(width=3, height=2, target=(2, 1)))
    obs, _ = env.reset(seed=0, options={"start": (1, 1)})
    assert obs.shape == (6,) and obs[1 * 2 + 1] == 1.0 and obs.sum() == 1.0
    assert env.observation_space.contains(obs)
    assert env.observation_space == spaces.Box(0.0, 1.0, (6,), np.float32)


def test_one_hot_of_a_discrete_observation():
    class Chain(gym.Env):
        observation_space = spaces.Discrete(5)
        action_space = spaces.Discrete(2)

    env = OneHotObservation(Chain())
    assert env.observation_space == spaces.Box(0.0, 1.0, (5,), np.float32)
    np.testing.assert_array_equal(env.observation(3), [0, 0, 0, 1, 0])


def test_bounds_left_out_are_the_spaces_own_where_they_are_finite():
    # Acrobot's Box: cos and sin in [-1, 1], the joint velocities in [-4 pi, 4 pi] and
    # [-9 pi, 9 pi] (gymnasium's source); 2 bins split each at 0.
    env = DiscretizeObservation(gym.make("Acrobot-v1"), bins=(2,) * 6)
    np.testing.assert_allclose(env.high, [1, 1, 1, 1, 4 * np.pi, 9 * np.pi], rtol=1e-6)
    np.testing.assert_allclose(env.low, -env.high)
    obs = np.array([-0.5, 0.5, -0.01, 0.01, -12.0, 28.0])
    assert env.observation(obs).tolist() == [0, 1, 0, 1, 0, 1]
    # CartPole writes its unbounded velocities as float32's largest number: no default there
    with pytest.raises(ValueError) as e:
        DiscretizeObservation(gym.make("CartPole-v1"), bins=(3, 3, 3, 3))
    assert str(e.value) == (
        "dimension 1: low=-inf and high=inf (the observation space's own bounds) must be "
        "finite with low < high (it has 3 bins): give its low and high"
    )
    with pytest.raises(ValueError) as e:  # low given, high the space's: only high is named
        DiscretizeObservation(gym.make("CartPole-v1"), bins=(3, 3, 3, 3), low=(-1,) * 4)
    assert str(e.value).startswith(
        "dimension 1: low=-1.0 and high=inf (high: the observation space's own) must be"
    )


def test_discretized_cartpole_ends_its_episodes_exactly_as_the_env_inside():
    # an observation wrapper must not touch the episode ends: the same seeds and actions
    # give the same rewards, terminated and truncated as CartPole-v1 itself
    raw = gym.make("CartPole-v1", max_episode_steps=30)
    wrapped = DiscretizeObservation(
        gym.make("CartPole-v1", max_episode_steps=30),
        bins=(1, 1, 6, 3),
        low=(0, 0, -0.21, -0.87),
        high=(0, 0, 0.21, 0.87),
    )
    rng = np.random.default_rng(0)
    ends = set()
    for seed in range(20):
        raw.reset(seed=seed)
        wrapped.reset(seed=seed)
        done = False
        while not done:
            action = int(rng.integers(2))
            want = raw.step(action)[1:4]
            got = wrapped.step(action)[1:4]
            assert got == want, (seed, got, want)
            ends.add(want[1:])
            done = want[1] or want[2]
    assert {(True, False), (False, True)} <= ends, ends  # both kinds of end were seen


class Unbounded(gym.Env):
    """A float32 Box whose second dimension is 'unbounded' the old CartPole way: float32's
    largest number, not infinity."""

    big = np.finfo(np.float32).max
    observation_space = spaces.Box(np.array([0, -big], np.float32), np.array([1, big], np.float32))
    action_space = spaces.Discrete(2)


@pytest.mark.filterwarnings("ignore:invalid value encountered in multiply")  # sign(0) * inf
def test_the_dtypes_largest_number_as_a_bound_counts_as_no_bound():
    with pytest.raises(ValueError) as e:
        DiscretizeObservation(Unbounded(), bins=(2, 2))
    assert str(e.value) == (
        "dimension 1: low=-inf and high=inf (the observation space's own bounds) must be "
        "finite with low < high (it has 2 bins): give its low and high"
    )
    with pytest.raises(ValueError) as e:  # high given, low the space's: only low is named
        DiscretizeObservation(Unbounded(), bins=(2, 2), high=(1, 1))
    assert str(e.value).startswith(
        "dimension 1: low=-inf and high=1.0 (low: the observation space's own) must be"
    )
    env = DiscretizeObservation(Unbounded(), bins=(2, 2), low=(0, -1), high=(1, 1))
    assert env.observation(np.array([0.7, -0.2], np.float32)).tolist() == [1, 0]


@pytest.mark.filterwarnings("ignore:invalid value encountered in multiply")
def test_an_integer_box_is_binned_on_its_own_bounds():
    class Counts(gym.Env):
        observation_space = spaces.Box(0, 10, (2,), np.int64)
        action_space = spaces.Discrete(2)

    env = DiscretizeObservation(Counts(), bins=(2, 5))  # halves, and fifths of [0, 10]
    assert env.observation(np.array([4, 7])).tolist() == [0, 3]
    np.testing.assert_array_equal(env.high, [10, 10])


def test_a_nan_observation_and_a_box_for_one_hot_are_refused_in_one_sentence():
    env = cartpole()
    with pytest.raises(
        ValueError, match=r"^observation array\(\[nan, .*\]\) is not finite; it has"
    ):
        env.observation(np.array([np.nan, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError) as e:
        OneHotObservation(gym.make("CartPole-v1"))
    assert str(e.value).startswith(
        "OneHotObservation needs a Discrete or MultiDiscrete observation; got Box("
    )
