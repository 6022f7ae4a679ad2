"""qlearn/cli/saved_run.py: a saved run's agent loaded from its folder or its checkpoint
file, checked against the config its header holds, and evaluated.

The checkpoints here are written by hand (checkpoint.save of a Q-table whose values the
test chose), so that what is loaded is held against numbers the test knows: the greedy
action and Q(s, .) of every cell, and greedy returns played out by hand.
"""

import json

import numpy as np
import pytest
from test_experiment import greedy_returns_by_hand  # first-argmax play, written out

from qlearn.cli import experiment, saved_run
from qlearn.harness import checkpoint
from qlearn.harness.config import to_dict

CONFIG = experiment.resolve_config(
    "tabular",
    flags={
        "env_kwargs": {"width": 3, "height": 2, "target": [2, 1], "start": None, "max_steps": 9},
        "seed": 4,
    },
)
SHAPE = (3, 2, 4)  # width x height cells, 4 actions


def table(seed):
    """A Q-table with one clear greedy action per cell (ties would hide argmax mistakes)."""
    return np.random.default_rng(seed).permutation(24).reshape(SHAPE).astype(float)


def save_run(folder, q, *, name="checkpoint.npz", agent="tabular", config=None, **arrays):
    folder.mkdir(exist_ok=True)
    path = folder / name
    arrays = {"q": q, "visits": np.zeros(SHAPE, np.int64)} | arrays
    config = to_dict(CONFIG) if config is None else config
    checkpoint.save(path, arrays, agent=agent, env=CONFIG.env, config=config)
    return path


def test_the_expected_arrays_are_the_shapes_and_dtypes_of_the_headers_own_agent(tmp_path):
    path = save_run(tmp_path / "run", table(0))
    expect = saved_run.expected_arrays(path)
    assert expect(checkpoint.read_header(path)) == {
        "q": (SHAPE, np.dtype(np.float64)),
        "visits": (SHAPE, np.dtype(np.int64)),
    }


def test_a_header_whose_config_cannot_make_its_env_is_refused_naming_the_file(tmp_path):
    config = to_dict(CONFIG) | {"env_kwargs": {"width": 0}}
    path = save_run(tmp_path / "run", table(0), config=config)
    with pytest.raises(checkpoint.CheckpointError) as e:
        saved_run.expected_arrays(path)(checkpoint.read_header(path))
    assert str(e.value).startswith(f"{path}: its config cannot be used: ")
    assert "width" in str(e.value)


def test_a_header_of_an_unknown_agent_or_a_bad_config_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "checkpoint.npz"
    with pytest.raises(checkpoint.CheckpointError) as e:
        saved_run.config_of(path, {"agent": "ppo", "config": {}})
    assert str(e.value) == f"{path} holds agent='ppo'; qlearn can load tabular, dqn, linear"
    with pytest.raises(checkpoint.CheckpointError, match="agent=None"):
        saved_run.config_of(path, {})
    for bad in ({"gamma": 2.0}, None, [1]):
        with pytest.raises(checkpoint.CheckpointError) as e:
            saved_run.config_of(path, {"agent": "tabular", "config": bad})
        assert str(e.value).startswith(f"{path} has a bad config in its header: "), bad
    agent, config = saved_run.config_of(path, {"agent": "tabular", "config": to_dict(CONFIG)})
    assert agent == "tabular" and config == CONFIG


@pytest.mark.parametrize("where", ["folder", "file", "folder without config.json"])
def test_a_loaded_agent_acts_greedily_on_the_saved_table_and_values_each_cell_by_it(
    tmp_path, where
):
    q = table(1)
    path = save_run(tmp_path / "run", q)
    if where != "folder without config.json":
        (tmp_path / "run" / "config.json").write_text(json.dumps({"agent": "tabular"}))
    policy, env, header, q_values = saved_run.load_agent(path if where == "file" else path.parent)
    assert header["agent"] == "tabular" and header["config"] == to_dict(CONFIG)
    assert env.unwrapped.width == 3 and env.unwrapped.height == 2 and env.render_mode is None
    for x, y in np.ndindex(3, 2):
        obs = np.array([x, y])
        np.testing.assert_array_equal(q_values(obs), q[x, y])
        assert policy(obs) == int(np.argmax(q[x, y]))


def test_a_loaded_agent_renders_in_the_mode_asked_for(tmp_path):
    path = save_run(tmp_path / "run", table(1))
    _, env, _, _ = saved_run.load_agent(path, render_mode="rgb_array")
    assert env.render_mode == "rgb_array"


def test_a_folder_whose_config_names_another_agent_than_its_checkpoint_is_refused(tmp_path):
    path = save_run(tmp_path / "run", table(1))
    (tmp_path / "run" / "config.json").write_text(json.dumps({"agent": "dqn"}))
    with pytest.raises(checkpoint.CheckpointError) as e:
        saved_run.load_agent(tmp_path / "run")
    assert str(e.value) == (
        f"{path} holds a tabular agent but its folder's config.json says agent='dqn'"
    )


def test_a_run_folders_other_file_is_refused_but_a_lone_file_is_read_as_a_checkpoint(tmp_path):
    save_run(tmp_path / "run", table(1))
    other = tmp_path / "run" / "returns.csv"
    other.write_text("episode,return,length\n")
    with pytest.raises(ValueError) as e:
        saved_run.load_agent(other)
    assert str(e.value) == (
        f"{other} is one of its run's files; give the run folder ({tmp_path / 'run'}) or "
        "its checkpoint.npz"
    )
    lone = tmp_path / "elsewhere" / "returns.csv"
    lone.parent.mkdir()
    lone.write_text("episode,return,length\n")
    with pytest.raises(checkpoint.CheckpointError, match="is not an .npz archive"):
        saved_run.load_agent(lone)
    # a checkpoint saved under another name beside checkpoint.npz is still read as one
    q = table(2)
    policy, *_ = saved_run.load_agent(save_run(tmp_path / "run", q, name="copy.npz"))
    assert policy(np.array([0, 1])) == int(np.argmax(q[0, 1]))


def test_a_stopped_double_q_run_acts_on_the_mean_of_its_two_tables(tmp_path):
    q1, q2 = table(3), table(4)
    path = save_run(tmp_path / "run", q1, q2=q2)
    _, _, _, q_values = saved_run.load_agent(path)
    np.testing.assert_array_equal(q_values(np.array([1, 0])), (q1[1, 0] + q2[1, 0]) / 2)


def test_best_loads_the_best_npz_beside_the_run_or_its_checkpoint_and_refuses_without(tmp_path):
    run = tmp_path / "run"
    path = save_run(run, table(1))
    assert saved_run.best_checkpoint(run, False) is run
    assert saved_run.best_checkpoint(path, False) is path
    with pytest.raises(ValueError) as e:
        saved_run.best_checkpoint(path, True)
    assert str(e.value) == (
        f"--best: {run} has no best.npz (training writes it from its first evaluation, "
        "--eval-every; runs made before qlearn evaluated during training have none)"
    )
    save_run(run, table(2), name="best.npz")
    assert saved_run.best_checkpoint(run, True) == run / "best.npz"
    assert saved_run.best_checkpoint(path, True) == run / "best.npz"
    assert saved_run.best_checkpoint(str(run), True) == run / "best.npz"


def test_a_saved_run_is_evaluated_greedily_from_its_seed_plus_ten_thousand_or_the_one_given(
    tmp_path,
):
    q, best = table(5), table(10)  # greedy returns that differ from seed to seed
    run = tmp_path / "run"
    save_run(run, q)
    save_run(run, best, name="best.npz")
    env = saved_run.load_agent(run)[1]
    for t in (q, best):  # returns that tell the seeds apart
        by_seed = {tuple(greedy_returns_by_hand(t, env, 3, s)) for s in (0, 4, 7, 10_004)}
        assert len(by_seed) >= 3, by_seed
    returns, header, seed = saved_run.evaluate_run(run, 4)
    assert seed == 4 + 10_000 == CONFIG.seed + saved_run.EVAL_SEED_OFFSET
    assert header["agent"] == "tabular"
    np.testing.assert_array_equal(returns, greedy_returns_by_hand(q, env, 4, 10_004))
    for given in (0, 7):
        returns, _, seed = saved_run.evaluate_run(run, 3, seed=given)
        assert seed == given
        np.testing.assert_array_equal(returns, greedy_returns_by_hand(q, env, 3, given))
    returns, header, seed = saved_run.evaluate_run(run, 3, best=True)
    assert seed == 10_004
    np.testing.assert_array_equal(returns, greedy_returns_by_hand(best, env, 3, 10_004))


def test_a_checkpoint_of_an_unknown_agent_is_refused_naming_its_file(tmp_path):
    path = save_run(tmp_path / "run", table(1), agent="ppo")
    with pytest.raises(checkpoint.CheckpointError) as e:
        saved_run.load_agent(tmp_path / "run")
    assert str(e.value) == f"{path} holds agent='ppo'; qlearn can load tabular, dqn, linear"


def test_a_saved_array_the_agent_cannot_take_is_refused_naming_the_file_and_the_env(tmp_path):
    # q2, the second table of a stopped Double Q-learning run, of the wrong shape: the
    # header's agent does not list it, so only loading it into the agent can refuse it
    path = save_run(tmp_path / "run", table(1), q2=np.zeros(5))
    with pytest.raises(checkpoint.CheckpointError) as e:
        saved_run.load_agent(path)
    assert str(e.value).startswith(f"{path} does not fit qlearn/RobotArm-v0: ")


def test_a_loaded_dqn_values_a_state_by_its_saved_online_networks_forward_pass(tmp_path):
    config = experiment.resolve_config("dqn", flags={"hidden": [3]})
    rng = np.random.default_rng(8)
    w0, b0 = rng.normal(size=(4, 3)), rng.normal(size=3)  # CartPole: 4 numbers, 2 actions
    w2, b2 = rng.normal(size=(3, 2)), rng.normal(size=2)
    arrays = {}
    for net, scale in (("online", 1.0), ("target", -1.0)):  # the target must not act
        for name, a in (("0.W", w0), ("0.b", b0), ("2.W", w2), ("2.b", b2)):
            arrays[f"agent.{net}.{name}"] = (scale * a).astype(np.float32)
    n = 4 * 3 + 3 + 3 * 2 + 2
    arrays |= {
        "agent.adam.m": np.zeros(n, np.float32),
        "agent.adam.v": np.zeros(n, np.float32),
        "agent.adam.t": np.array(0),
    }
    path = tmp_path / "checkpoint.npz"
    checkpoint.save(path, arrays, agent="dqn", env=config.env, config=to_dict(config))
    policy, env, header, q_values = saved_run.load_agent(path)
    assert header["agent"] == "dqn" and env.unwrapped.spec.id == "CartPole-v1"
    params = {k: v.astype(np.float64) for k, v in arrays.items()}
    for obs in rng.normal(size=(5, 4)).astype(np.float32):
        hidden = np.maximum(obs @ params["agent.online.0.W"] + params["agent.online.0.b"], 0.0)
        q = hidden @ params["agent.online.2.W"] + params["agent.online.2.b"]
        np.testing.assert_allclose(q_values(obs), q, rtol=1e-5, atol=1e-6)
        assert policy(obs) == int(np.argmax(q))
