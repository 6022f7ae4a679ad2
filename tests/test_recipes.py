"""DQN's per-env recipes: picked by the env id alone, overridden by flags; LunarLander's
optional Box2D extra."""

import dataclasses
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from qlearn.cli import experiment
from qlearn.dqn import RECIPES, DQNConfig, default_config, greedy_evaluate, train
from qlearn.envs import make
from qlearn.schedules import parse

ROOT = Path(__file__).resolve().parent.parent
HAS_BOX2D = importlib.util.find_spec("Box2D") is not None
NO_BOX2D = 'Box2D is not installed: pip install -e ".[box2d]"'


def test_cartpole_recipe_is_the_defaults_three_times_as_long_with_the_lr_falling_to_a_tenth():
    thrice = dict(steps=150_000, eval_every=25_000, lr="linear(2.3e-3, 2.3e-4, 150000)")
    assert RECIPES["CartPole-v1"] == thrice
    assert default_config("CartPole-v1") == DQNConfig(**thrice)
    assert DQNConfig().steps * 3 == thrice["steps"] and DQNConfig().lr == "2.3e-3"


@pytest.mark.parametrize("env_id", sorted(RECIPES))
def test_env_id_alone_picks_its_recipe(env_id):
    gym.spec(env_id)  # a real gymnasium id
    config = experiment.resolve_config("dqn", None, {"env": env_id})
    defaults = DQNConfig()
    for f in dataclasses.fields(DQNConfig):
        want = RECIPES[env_id].get(
            f.name, env_id if f.name == "env" else getattr(defaults, f.name)
        )
        assert getattr(config, f.name) == want, (env_id, f.name, getattr(config, f.name), want)


def test_flags_and_a_config_file_override_the_recipe():
    recipe = RECIPES["Acrobot-v1"]
    assert recipe, "Acrobot-v1 has a recipe"
    config = experiment.resolve_config(
        "dqn", {"gamma": 0.9}, {"env": "Acrobot-v1", "lr": "1e-3", "steps": 500}
    )
    assert (config.lr, config.steps, config.gamma) == ("1e-3", 500, 0.9)
    for name, value in recipe.items():
        if name not in ("lr", "steps", "gamma"):
            assert getattr(config, name) == value, (name, getattr(config, name), value)


def test_an_env_without_a_recipe_gets_the_defaults():
    assert default_config("qlearn/RobotArm-v0") == DQNConfig(env="qlearn/RobotArm-v0")


def test_cli_run_folder_records_the_recipe_and_the_flag(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "qlearn",
            "train",
            "dqn",
            "--env",
            "MountainCar-v0",
            "--steps",
            "300",
            "--learning-starts",
            "100",
            "--eval-episodes",
            "1",
            "--out",
            "run",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env={
            "PYTHONPATH": str(ROOT),
            "MPLBACKEND": "Agg",
            "OPENBLAS_NUM_THREADS": "1",
            "PATH": "/usr/bin:/bin",
        },
    )
    assert result.returncode == 0, result.stderr
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    for name, value in RECIPES["MountainCar-v0"].items():
        if name not in ("steps", "learning_starts"):
            assert saved[name] == value, (name, saved[name], value)
    assert (saved["steps"], saved["learning_starts"]) == (300, 100)


def test_missing_box2d_is_one_line_naming_the_install_command():
    code = (
        "import sys; sys.modules['Box2D'] = None\n"  # as if it were not installed
        "from qlearn.envs import make\n"
        "try:\n    make('LunarLander-v3')\n"
        "except ValueError as e:\n    print(e)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert result.stdout.strip() == (
        'LunarLander-v3 needs Box2D, an optional extra: pip install -e ".[box2d]"'
    ), (result.stdout, result.stderr)


@pytest.mark.skipif(not HAS_BOX2D, reason=NO_BOX2D)
def test_lunar_lander_trains_with_its_recipe():
    env = make("LunarLander-v3")
    assert env.observation_space.shape == (8,) and env.action_space.n == 4
    config = dataclasses.replace(default_config("LunarLander-v3"), steps=400, learning_starts=100)
    result = train(env, config, seed=0)
    assert result.env_steps == 400 and np.isfinite(result.losses).all()
    assert len(result.losses) > 0
    returns = greedy_evaluate(result.agent, make("LunarLander-v3"), 2, seed=10_000)
    assert returns.shape == (2,) and np.isfinite(returns).all()


def test_lunar_lander_recipe_is_rl_zoos_apart_from_its_stated_changes():
    # RL-Zoo's LunarLander-v2 DQN (hyperparams/dqn.yml): lr 6.3e-4, batch 128, buffer 50k,
    # gamma 0.99, target_update_interval 250, train_freq 4 with gradient_steps -1 (as many
    # as env steps: 4), exploration 1 -> 0.1 over 12% of 1e5 steps. The note's changes:
    # 128-128 instead of 256-256, the lr decaying to a tenth by the end.
    config = default_config("LunarLander-v3")
    lr, epsilon = parse(config.lr), parse(config.epsilon)
    mine = (
        config.steps,
        lr(0),
        lr(config.steps),
        config.batch_size,
        config.buffer_size,
        config.gamma,
        config.target_update_every,
        config.train_every,
        config.gradient_steps,
        epsilon(0),
        epsilon(12_000),
        epsilon(config.steps),
    )
    rl_zoo = (100_000, 6.3e-4, 6.3e-5, 128, 50_000, 0.99, 250, 4, 4, 1.0, 0.1, 0.1)
    assert mine == pytest.approx(rl_zoo), (mine, rl_zoo)
    assert config.hidden == [128, 128], config.hidden


# -- the Rainbow preset (issue 27) ---------------------------------------------------------
# Hessel et al. 2018, Table 1, written out by hand (not read from recipes.RAINBOW): the six
# components on, n = 3, 51 atoms, sigma0 = 0.5, PER alpha 0.5 and beta 0.4 -> 1, epsilon 0.
HESSEL_TABLE_1 = dict(
    double=True,
    dueling=True,
    prioritized=True,
    noisy=True,
    distributional="c51",
    n_step=3,
    atoms=51,
    sigma0=0.5,
    per_alpha=0.5,
    per_beta0=0.4,
    epsilon="0",
    rainbow=True,
)


def rainbow_flags(*words):
    """The config ``python -m qlearn train dqn WORDS`` resolves to, through the real parser."""
    from qlearn.cli import commands, flags

    args = commands.build_parser().parse_args(["train", "dqn", *words])
    return experiment.resolve_config("dqn", None, flags.given(args, DQNConfig))


@pytest.mark.parametrize(
    "env_id, support",
    [("CartPole-v1", (0, 100)), ("Acrobot-v1", (-100, 0)), ("LunarLander-v3", (-200, 200))],
)
def test_rainbow_flag_sets_hessel_et_al_settings_over_the_recipe_and_nothing_else(env_id, support):
    # The discounted return of +1 (CartPole) or -1 (Acrobot) a step at gamma 0.99 lies in
    # [0, 100] or [-100, 0]: the C51 support; LunarLander's: its C51 recipe's (HEAD_RECIPES).
    config = rainbow_flags("--rainbow", "--env", env_id)
    want = dataclasses.asdict(default_config(env_id)) | HESSEL_TABLE_1
    want |= dict(v_min=support[0], v_max=support[1])
    mine = dataclasses.asdict(config)
    assert mine == want, {k: (mine[k], want[k]) for k in want if mine[k] != want[k]}
    assert default_config(env_id, rainbow=True) == config  # the Python spelling


def test_a_flag_given_with_rainbow_wins_and_a_contradicting_epsilon_is_refused():
    assert rainbow_flags("--rainbow", "--no-double").double is False
    assert rainbow_flags("--rainbow", "--n-step", "5").n_step == 5
    assert rainbow_flags("--rainbow", "--distributional", "qr").distributional == "qr"
    no_noisy = rainbow_flags("--rainbow", "--no-noisy", "--env", "Acrobot-v1")
    assert (no_noisy.noisy, no_noisy.epsilon) == (False, RECIPES["Acrobot-v1"]["epsilon"])
    assert rainbow_flags("--rainbow", "--env", "Acrobot-v1").prioritized is True
    file_then_flag = experiment.resolve_config("dqn", {"rainbow": True, "n_step": 7}, {})
    assert (file_then_flag.n_step, file_then_flag.dueling) == (7, True)
    with pytest.raises(ValueError, match=r"^epsilon='0.1' with noisy=True: noisy networks"):
        rainbow_flags("--rainbow", "--epsilon", "0.1")


def test_rainbow_true_on_the_config_alone_is_refused_naming_where_the_preset_is():
    with pytest.raises(ValueError, match=r"rainbow=True with none of .* --rainbow$"):
        DQNConfig(rainbow=True)


def test_qr_dqn_recipes_take_rl_zoos_quantiles_over_the_dqn_recipe_or_say_why_not():
    # rl-baselines3-zoo, hyperparams/qrdqn.yml: n_quantiles 10 for CartPole-v1, 25 for
    # Acrobot-v1, written out here; the rest is each env's DQN recipe. MountainCar-v0 (RL-Zoo:
    # 25) takes 10 and LunarLander-v3 (RL-Zoo: 170) 25, for CPU (recipes.py says so,
    # benchmarks/README.md has what they scored).
    from qlearn.envs.recipes import QR_DQN

    quantiles = {"CartPole-v1": 10, "Acrobot-v1": 25, "MountainCar-v0": 10, "LunarLander-v3": 25}
    assert {env: r["quantiles"] for env, r in QR_DQN.items()} == quantiles
    for env_id, settings in QR_DQN.items():
        config = rainbow_flags(
            "--env", env_id, "--distributional", "qr", "--quantiles", str(quantiles[env_id])
        )
        assert config == dataclasses.replace(default_config(env_id), **settings)


# Written out by hand: the quantiles above and the C51 support of the discounted returns
# of +1 (CartPole) or -1 (Acrobot) a step at gamma 0.99, -1 a step at 0.98 (MountainCar),
# and LunarLander's at 0.99, a crash's -100 to a landing's +100 with shaping on either side
# (benchmarks/lunar_returns.py: every G_t of a random and a landing policy, -315 to 172).
HEAD_RECIPES = {
    # on CartPole, the 50k steps at a constant lr they were measured at (DQNConfig's)
    ("qr", "CartPole-v1"): dict(quantiles=10, steps=50_000, eval_every=12_500, lr="2.3e-3"),
    ("qr", "Acrobot-v1"): dict(quantiles=25),
    ("qr", "MountainCar-v0"): dict(quantiles=10),
    ("qr", "LunarLander-v3"): dict(quantiles=25),
    ("c51", "CartPole-v1"): dict(
        atoms=51, v_min=0.0, v_max=100.0, steps=50_000, eval_every=12_500, lr="2.3e-3"
    ),
    ("c51", "Acrobot-v1"): dict(atoms=51, v_min=-100.0, v_max=0.0),
    ("c51", "MountainCar-v0"): dict(atoms=51, v_min=-50.0, v_max=0.0),
    ("c51", "LunarLander-v3"): dict(atoms=51, v_min=-200.0, v_max=200.0),
}


@pytest.mark.parametrize("head, env_id", sorted(HEAD_RECIPES))
def test_distributional_flag_alone_picks_the_heads_recipe_over_the_envs(head, env_id):
    config = rainbow_flags("--env", env_id, "--distributional", head)
    want = dataclasses.replace(
        default_config(env_id), distributional=head, **HEAD_RECIPES[head, env_id]
    )
    assert config == want, (config, want)
    assert default_config(env_id, distributional=head) == want  # the Python spelling


def test_a_flag_given_with_a_heads_recipe_wins_and_an_env_without_one_keeps_the_defaults():
    assert (
        rainbow_flags(
            "--env", "Acrobot-v1", "--distributional", "qr", "--quantiles", "7"
        ).quantiles
        == 7
    )
    arm = "qlearn/RobotArm-v0"  # no DQN recipe, no head recipe: DQNConfig's defaults
    bare = dataclasses.replace(default_config(arm), distributional="c51")
    assert rainbow_flags("--env", arm, "--distributional", "c51") == bare
    assert default_config(arm, distributional="c51") == bare
    qr_rainbow = rainbow_flags("--rainbow", "--distributional", "qr", "--env", "Acrobot-v1")
    assert (qr_rainbow.distributional, qr_rainbow.quantiles, qr_rainbow.noisy) == ("qr", 25, True)
    assert default_config("Acrobot-v1", rainbow=True, distributional="qr") == qr_rainbow
    with pytest.raises(ValueError, match="distributional='c52'"):
        default_config("Acrobot-v1", distributional="c52")


# -- issue 33, fifth mutation pass: what test_recipes.py did not reach ---------------------


def test_rainbow_on_an_env_without_a_support_keeps_the_configs_and_is_not_the_default():
    from qlearn.envs.recipes import RAINBOW, dqn_settings, rainbow

    assert rainbow("Pendulum-v1") == RAINBOW and "v_min" not in RAINBOW
    settings = dqn_settings("Pendulum-v1", rainbow=True)
    assert settings["rainbow"] is True and settings["distributional"] == "c51"
    assert (DQNConfig(**settings).v_min, DQNConfig(**settings).v_max) == (0.0, 100.0)
    # no --rainbow: the env's recipe alone, nothing of Rainbow's
    assert dqn_settings("Pendulum-v1") == {} and "rainbow" not in dqn_settings("Acrobot-v1")


def test_a_head_that_is_not_a_name_has_no_recipe_and_is_left_to_the_configs_check():
    from qlearn.envs.recipes import presets

    assert presets("CartPole-v1", {"distributional": ["c51"]}) == {}  # a list from a file
    with pytest.raises(ValueError, match=r"^distributional=\['c51'\]"):
        DQNConfig(distributional=["c51"])
