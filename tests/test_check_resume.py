"""qlearn/harness/run.py's check_resume: a resume state ``(arrays, meta)`` that Run.pack
could not have written is refused, in a ResumeError naming the field, and one it could
have written is let through, up to the edge of every range.

The reference is the format Run.pack writes (its docstring and check_resume's): a step
count, NumPy's PCG64 state for the run's and the env's generators, the first seed, and the
history arrays; each case changes one thing of a state that is valid by hand.
"""

import numpy as np
import pytest

from qlearn.harness.run import ResumeError, check_resume

PCG64 = np.random.default_rng(0).bit_generator.state


def valid():
    """Two episodes of 2 and 3 steps, then 1 step of the third: 6 env steps, 4 actions."""
    meta = {"env_steps": 6, "rng": PCG64, "env_rng": None, "first_seed": 0}
    arrays = {
        "q": np.zeros((3, 4)),
        "returns": np.array([1.0, -2.0]),
        "lengths": np.array([2, 3]),
        "losses": np.array([0.5]),
        "episode_actions": np.array([3]),
    }
    return meta, arrays


def check(meta, arrays, **budget):
    check_resume(meta, arrays, n_actions=4, **budget)


def refused(meta, arrays, **budget):
    """check_resume's message for a state it must refuse."""
    with pytest.raises(ResumeError) as e:
        check(meta, arrays, **budget)
    return str(e.value)


def generator(**changes):
    """PCG64's state with ``changes``; ``state``/``inc`` change the inner pair."""
    inner = PCG64["state"] | {k: changes.pop(k) for k in ("state", "inc") if k in changes}
    return PCG64 | {"state": inner} | changes


def test_a_state_run_pack_could_write_passes_up_to_every_edge():
    meta, arrays = valid()
    check(meta, arrays)
    check(meta, arrays, max_env_steps=6, max_episodes=2)  # the budgets are inclusive
    edges = generator(state=2**128 - 1, inc=0, has_uint32=1, uinteger=2**32 - 1)
    check(meta | {"rng": edges, "first_seed": 7}, arrays)
    check(meta | {"first_seed": None, "env_rng": generator(uinteger=0)}, arrays)
    actions = {"episode_actions": np.array([0, 3], np.uint8), "window.action": np.array([])}
    check(meta | {"env_steps": 7}, arrays | actions | {"next_action": np.array([-1])})
    empty = {"returns": np.array([]), "lengths": np.array([], np.int64)}
    check(meta | {"env_steps": 1}, arrays | empty | {"losses": np.array([])})
    nothing = empty | {"losses": np.array([]), "episode_actions": np.array([], np.int64)}
    check(meta | {"env_steps": 0}, arrays | nothing)  # no step taken yet
    one_step = {"returns": np.array([0.0]), "lengths": np.array([1])}
    check(meta | {"env_steps": 2}, arrays | one_step)  # an episode of a single step


def test_the_meta_must_be_an_object_with_every_field():
    meta, arrays = valid()
    assert refused([meta], arrays) == "resume is list, not an object"
    for field in ("env_steps", "rng", "env_rng", "first_seed"):
        rest = {k: v for k, v in meta.items() if k != field}
        assert refused(rest, arrays) == f"resume.{field} is missing"
    assert refused({}, arrays) == "resume.env_steps is missing"  # the first missing one


@pytest.mark.parametrize("steps", [-1, "6", 6.0, True])
def test_the_step_count_is_an_integer_at_least_zero(steps):
    meta, arrays = valid()
    assert refused(meta | {"env_steps": steps}, arrays) == (
        f"resume.env_steps={steps!r} must be an integer >= 0"
    )


def test_the_step_count_and_the_episodes_stay_within_the_budget():
    meta, arrays = valid()
    assert refused(meta, arrays, max_env_steps=5) == (
        "resume.env_steps=6 is beyond the run's budget of 5"
    )
    assert refused(meta, arrays, max_episodes=1) == (
        "resume array 'returns' holds 2 episodes, beyond the run's budget of 1"
    )


TOP = 2**128


@pytest.mark.parametrize(
    "field, state, message",
    [
        ("rng", None, "resume.rng names bit generator None; qlearn uses PCG64 only"),
        ("rng", [1], "resume.rng names bit generator [1]; qlearn uses PCG64 only"),
        (
            "rng",
            generator(bit_generator="MT19937"),
            "resume.rng names bit generator 'MT19937'; qlearn uses PCG64 only",
        ),
        (
            "rng",
            PCG64 | {"state": [1, 2]},
            "resume.rng.state=[1, 2] must be an object of state and inc",
        ),
        (
            "rng",
            generator(state=TOP),
            f"resume.rng.state.state={TOP} must be an integer in [0, {TOP})",
        ),
        (
            "rng",
            generator(state=-1),
            f"resume.rng.state.state=-1 must be an integer in [0, {TOP})",
        ),
        (
            "rng",
            generator(inc=TOP),
            f"resume.rng.state.inc={TOP} must be an integer in [0, {TOP})",
        ),
        ("rng", generator(inc=1.0), f"resume.rng.state.inc=1.0 must be an integer in [0, {TOP})"),
        ("rng", generator(has_uint32=2), "resume.rng.has_uint32=2 must be an integer in [0, 2)"),
        (
            "rng",
            generator(has_uint32=True),
            "resume.rng.has_uint32=True must be an integer in [0, 2)",
        ),
        (
            "rng",
            generator(uinteger=-1),
            "resume.rng.uinteger=-1 must be an integer in [0, 4294967296)",
        ),
        (
            "rng",
            generator(uinteger=2**32),
            "resume.rng.uinteger=4294967296 must be an integer in [0, 4294967296)",
        ),
        (
            "env_rng",
            generator(uinteger=None),
            "resume.env_rng.uinteger=None must be an integer in [0, 4294967296)",
        ),
    ],
)
def test_a_generator_is_a_pcg64_state_with_every_field_in_range(field, state, message):
    meta, arrays = valid()
    meta = meta | {field: state} | ({"first_seed": None} if field == "env_rng" else {})
    assert refused(meta, arrays) == message


def test_the_env_generator_is_checked_only_when_there_is_no_first_seed():
    meta, arrays = valid()
    check(meta | {"env_rng": "anything"}, arrays)  # replayed from first_seed: never read
    assert refused(meta | {"first_seed": None}, arrays) == (
        "resume.env_rng names bit generator None; qlearn uses PCG64 only"
    )


@pytest.mark.parametrize("seed", [-1, "0", 0.0, False])
def test_the_first_seed_is_null_or_an_integer_at_least_zero(seed):
    meta, arrays = valid()
    assert refused(meta | {"first_seed": seed}, arrays) == (
        f"resume.first_seed={seed!r} must be null or an integer >= 0"
    )


@pytest.mark.parametrize(
    "name, array, kind, what",
    [
        ("returns", None, "f", "missing"),
        ("returns", np.array([1, 2]), "f", "int64 of shape (2,)"),
        ("lengths", np.array([2.0, 3.0]), "i", "float64 of shape (2,)"),
        ("lengths", np.array([[2, 3]]), "i", "int64 of shape (1, 2)"),
        ("losses", np.array(0.5), "f", "float64 of shape ()"),
        ("losses", None, "f", "missing"),
    ],
)
def test_the_history_is_three_one_dimensional_arrays_of_their_kind(name, array, kind, what):
    meta, arrays = valid()
    arrays = {k: v for k, v in arrays.items() if k != name}
    if array is not None:
        arrays[name] = array
    assert refused(meta, arrays) == f"resume array {name!r} is {what}, not a 1-D {kind} array"


@pytest.mark.parametrize("lengths", [[2], [2, 3, 1], [2, 0], [-1, 6]])
def test_every_return_has_one_length_of_at_least_one_step(lengths):
    meta, arrays = valid()
    assert refused(meta, arrays | {"lengths": np.array(lengths)}) == (
        f"resume array 'lengths' ({len(lengths)} episodes) must hold one length >= 1 per "
        "return (2)"
    )


@pytest.mark.parametrize(
    "name, actions, low",
    [
        ("episode_actions", [4], 0),
        ("episode_actions", [-1], 0),
        ("episode_actions", [1.0], 0),
        ("window.action", [0, 4], 0),
        ("buffer.actions", [-1, 2], 0),
        ("next_action", [-2], -1),
        ("sarsa.next_action", [4], -1),
    ],
)
def test_every_saved_action_is_an_integer_below_the_number_of_actions(name, actions, low):
    meta, arrays = valid()
    a = np.array(actions)
    message = refused(meta, arrays | {name: a})
    assert message == (
        f"resume array {name!r} holds {a.dtype} {a.min()}..{a.max()}; actions are integers "
        f"in [{low}, 4)"
    )


def test_arrays_not_named_for_actions_are_not_held_to_the_action_range():
    meta, arrays = valid()
    check(meta, arrays | {"q": np.full((3, 4), 9.5), "actions_taken": np.array([-5.0])})


def test_the_episode_under_way_is_a_one_dimensional_array():
    meta, arrays = valid()
    rest = {k: v for k, v in arrays.items() if k != "episode_actions"}
    message = "resume array 'episode_actions' is missing or not 1-D"
    assert refused(meta | {"env_steps": 5}, rest) == message
    assert refused(meta, arrays | {"episode_actions": np.array([[3]])}) == message


@pytest.mark.parametrize("steps", [5, 7])
def test_the_episodes_and_the_one_under_way_add_up_to_the_step_count(steps):
    meta, arrays = valid()
    assert refused(meta | {"env_steps": steps}, arrays) == (
        f"resume.env_steps={steps} but the episodes and the one under way hold 6 steps"
    )
