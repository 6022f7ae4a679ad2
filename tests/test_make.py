"""qlearn/envs/make.py: gymnasium.make with its keyword arguments and bins passed through,
and errors that name the unknown id or the bad keyword."""

import warnings

import numpy as np
import pytest
from gymnasium import spaces

from qlearn.envs import DiscretizeObservation, make


def test_make_passes_kwargs_and_render_mode_and_wraps_with_bins():
    env = make(
        "qlearn/RobotArm-v0", {"width": 3, "height": 2, "target": [2, 1]}, render_mode="ansi"
    )
    assert env.unwrapped.width == 3 and env.render_mode == "ansi"
    assert env.observation_space == spaces.MultiDiscrete([3, 2])
    plain = make("CartPole-v1")
    assert isinstance(plain.observation_space, spaces.Box) and plain.render_mode is None
    binned = make("CartPole-v1", bins=[1, 1, 6, 3], low=[0, 0, -0.2, -1], high=[0, 0, 0.2, 1])
    assert isinstance(binned, DiscretizeObservation)
    assert binned.observation_space == spaces.MultiDiscrete([1, 1, 6, 3])


def test_make_names_an_unknown_id_or_a_bad_keyword():
    with pytest.raises(
        ValueError,
        match=r"^unknown env id 'NoSuchEnv-v0': .*NoSuchEnv.*[^.]\. "
        r"Examples: "
        r"CartPole-v1, Acrobot-v1, qlearn/RobotArm-v0$",
    ):
        make("NoSuchEnv-v0")
    with pytest.raises(ValueError) as e:  # not unknown: replaced, and gymnasium says by what
        make("Taxi-v3")
    assert str(e.value).startswith("Taxi-v3: ") and "Please use `Taxi-v4` instead" in str(e.value)
    with pytest.raises(
        ValueError,
        match=r"^env 'qlearn/RobotArm-v0' does not take "
        r"env_kwargs=\{'colour': 'red'\}: ",
    ):
        make("qlearn/RobotArm-v0", {"colour": "red"})


@pytest.mark.parametrize(
    "message, expected",
    [
        # gymnasium's own message when Box2D is missing names the box2d extra
        (
            "Box2D is not installed, you can install it by run `pip install swig` followed "
            'by `pip install "gymnasium[box2d]"`',
            r'^LunarLander-v3 needs Box2D, an optional extra: pip install -e "\.\[box2d\]"$',
        ),
        (
            "pygame is not installed, run `pip install gymnasium[classic-control]`",
            r"^LunarLander-v3 needs a package that is not installed: pygame is not installed",
        ),
    ],
    ids=["box2d", "another package"],
)
def test_a_missing_optional_package_is_named_with_the_command_that_installs_it(
    message, expected, monkeypatch
):
    import gymnasium

    def missing(*args, **kwargs):
        raise gymnasium.error.DependencyNotInstalled(message)

    monkeypatch.setattr(gymnasium, "make", missing)
    with pytest.raises(ValueError, match=expected):
        make("LunarLander-v3")


def test_a_replaced_version_is_one_plain_line_with_no_warning_before_it():
    """Taxi-v3: gymnasium warned in terminal colour codes before qlearn's own refusal."""
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        with pytest.raises(ValueError, match="Taxi-v3: .*Please use `Taxi-v4` instead"):
            make("Taxi-v3")
    assert said == []
    with warnings.catch_warnings(record=True) as said:  # a working old version still warns
        warnings.simplefilter("always")
        make("CartPole-v0")
    texts = [str(w.message) for w in said]
    assert any("CartPole-v0 is out of date" in t for t in texts), texts
    assert not any("\x1b[" in t for t in texts), texts


# -- issue 33, fifth mutation pass: what test_make.py did not reach ------------------------


def test_a_boolean_for_a_numeric_argument_is_refused_and_for_a_boolean_one_passed_on():
    with pytest.raises(ValueError) as e:  # RobotArm's width defaults to 10
        make("qlearn/RobotArm-v0", {"width": True})
    assert str(e.value) == (
        "env_kwargs width=true is a boolean; qlearn/RobotArm-v0 takes a number there "
        "(its default is 10)"
    )
    # CartPole's sutton_barto_reward defaults to False: a boolean is what it takes
    assert make("CartPole-v1", {"sutton_barto_reward": True}).unwrapped._sutton_barto_reward


def test_a_window_without_pygame_is_refused_and_with_it_or_without_one_made(monkeypatch):
    import importlib.util

    installed = {"pygame": False}
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name: object() if installed.get(name) else None
    )
    with pytest.raises(ValueError) as e:
        make("CartPole-v1", render_mode="human")
    assert str(e.value) == (
        "render_mode='human' draws CartPole-v1 in a window with pygame, which is not "
        "installed: pip install pygame, or leave render_mode out"
    )
    assert make("CartPole-v1").render_mode is None  # no window: pygame not needed
    installed["pygame"] = True  # made, not opened: CartPole draws at its first reset
    assert make("CartPole-v1", render_mode="human").render_mode == "human"


def test_each_refusal_of_make_is_one_whole_sentence():
    with pytest.raises(ValueError) as e:
        make("nosuchmodule:Foo-v0")
    assert str(e.value) == (
        "env id 'nosuchmodule:Foo-v0' names module 'nosuchmodule', which cannot be imported; "
        "give an id without 'module:', e.g. CartPole-v1"
    )
    with pytest.raises(ValueError) as e:
        make("FrozenLake-v1", {"map_name": "5x5"})
    assert str(e.value) == (
        "env 'FrozenLake-v1' cannot be built with env_kwargs={'map_name': '5x5'}: KeyError '5x5'"
    )
    with pytest.raises(ValueError) as e:  # gymnasium's sentence, without its full stop
        make("Taxi-v3")
    assert str(e.value) == (
        "Taxi-v3: Environment version v3 for `Taxi` is deprecated. Please use `Taxi-v4` instead"
    )


def test_gymnasiums_warning_is_passed_on_word_for_word_without_its_colour_codes():
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        make("CartPole-v0")
    assert [str(w.message) for w in said] == [
        "WARN: The environment CartPole-v0 is out of date. You should consider upgrading to "
        "version `v1`."
    ]


def test_bins_without_edges_take_the_spaces_own_bounds():
    # MountainCar-v0: position in [-1.2, 0.6], velocity in [-0.07, 0.07] (gymnasium's docs)
    env = make("MountainCar-v0", bins=[3, 3])
    np.testing.assert_allclose(env.low, [-1.2, -0.07], rtol=1e-6)
    np.testing.assert_allclose(env.high, [0.6, 0.07], rtol=1e-6)
    low_only = make("MountainCar-v0", bins=[3, 3], low=[-1.0, -0.05])
    np.testing.assert_allclose(low_only.low, [-1.0, -0.05])
    np.testing.assert_allclose(low_only.high, [0.6, 0.07], rtol=1e-6)
    high_only = make("MountainCar-v0", bins=[3, 3], high=[0.5, 0.05])
    np.testing.assert_allclose(high_only.low, [-1.2, -0.07], rtol=1e-6)
    np.testing.assert_allclose(high_only.high, [0.5, 0.05])
