"""Recipes: the settings that were measured to work, per env and algorithm.

``python -m qlearn train AGENT --env ID`` starts from ``TABULAR[ID]`` or ``DQN[ID]`` (see
``default_config`` in :mod:`qlearn.tabular` and :mod:`qlearn.dqn`), and any flag overrides
them; an env without a recipe gets the config's defaults. Each recipe says where it came
from and what it scored; the tables behind the figures are in benchmarks/README.md. They
are plain dicts of config fields, so a recipe reads like the ``--config`` file it could be.
"""

# `python -m qlearn train tabular --env ID` starts from these. Measured with
# benchmarks/tabular_cartpole.py and benchmarks/tabular_toytext.py (seeds 0-9, greedy
# evaluation on seeds + 10000 against value iteration's policy on the same episodes).
# epsilon = 1 is a uniformly random behaviour policy: Q-learning is off-policy, so it still
# learns Q*, and random play covers every state the greedy policy could meet; a falling
# alpha lets Q settle on Q* instead of jittering around it (Robbins-Monro). eval_every: 20
# greedy evaluations during a run (qlearn/cli/evaluations.py), as the defaults' 500 / 25;
# CartPole's 5, its greedy episodes being 500 steps each (benchmarks/eval_cost.py).
TABULAR = {
    # Only the pole matters: x and x_dot get 1 bin (ignored); theta gets 6 bins over the
    # +-12 degree failure range and theta_dot 3 bins over +-50 degrees/s. epsilon falls to
    # 0.01 so the training mean itself can reach 475; gamma = 1: an episode's worth is how
    # long the pole stays up. Seeds 0-9: a greedy 500.
    "CartPole-v1": dict(
        episodes=400,
        eval_every=80,  # 5 evaluations: 20 of 10 greedy 500-step episodes cost 30% of training
        alpha="log(0.1, 25)",
        epsilon="log(0.01, 25)",
        gamma=1.0,
        bins=[1, 1, 6, 3],
        low=[-2.4, -0.5, -0.2095, -0.8727],
        high=[2.4, 0.5, 0.2095, 0.8727],
    ),
    # Slippery 4x4, ~230k env steps: median 0.737 against the optimum's 0.730 (1,000
    # episodes). gamma 0.99 has the same greedy policy as gamma 1.
    "FrozenLake-v1": dict(
        episodes=30_000,
        eval_every=1500,
        alpha="linear(0.1, 0.001, 30000)",
        epsilon="1.0",
        gamma=0.99,
        eval_episodes=1000,
    ),
    # Slippery 8x8, ~640k env steps: median 0.911 against 0.913. gamma 0.999, because 0.99
    # already prefers a worse policy (0.863 vs 0.886 within the 200-step limit).
    "FrozenLake8x8-v1": dict(
        episodes=20_000,
        eval_every=1000,
        alpha="linear(0.2, 0.005, 20000)",
        epsilon="1.0",
        gamma=0.999,
        eval_episodes=1000,
    ),
    # Sutton & Barto's Example 6.6 settings: the optimal 13-step path (-13) on every seed.
    "CliffWalking-v1": dict(episodes=500, alpha="0.5", epsilon="0.1", gamma=1.0, eval_episodes=1),
    # ~85k env steps: median 7.873 against 7.907. Taxi-v4 is deterministic unless is_rainy,
    # so alpha = 1 copies each target exactly.
    "Taxi-v4": dict(
        episodes=4000, eval_every=200, alpha="1.0", epsilon="0.2", gamma=0.99, eval_episodes=1000
    ),
    # 100,000 hands, evaluated on 100,000: median -0.048 (optimum -0.041 on the same hands,
    # -0.043 exactly). Gymnasium's tutorial keeps alpha at 0.01 and lets epsilon fall.
    "Blackjack-v1": dict(
        episodes=100_000,
        eval_every=5000,
        alpha="linear(0.05, 0.002, 100000)",
        epsilon="1.0",
        gamma=1.0,
        eval_episodes=100_000,
    ),
}


# `python -m qlearn train dqn --env ID` starts from these. Each starts from RL-Zoo's tuned
# DQN settings for the env (rl-baselines3-zoo, hyperparams/dqn.yml); the score is the greedy
# mean return over 100 episodes from reset seed 10000 + seed, median and worst of seeds 0-4
# (benchmarks/dqn_suite.py). What else was tried, and why these won: benchmarks/README.md,
# "The recipes: how each was chosen". eval_every: about 4 to 10 greedy evaluations of 10
# episodes during a run (5% of CartPole's run at 50k, benchmarks/eval_cost.py; fewer, longer
# evaluations choose the best weights better, benchmarks/eval_oracle.py).
DQN = {
    # DQNConfig's defaults (RL-Zoo's 50k steps: 54 of 60 seeds at 475), three times as long
    # with the lr falling to a tenth (benchmarks/README.md, "150k steps: the recipe ...").
    "CartPole-v1": dict(steps=150_000, eval_every=25_000, lr="linear(2.3e-3, 2.3e-4, 150000)"),
    # RL-Zoo's settings on a 128-128 network (not 256-256), one-step targets. Median
    # -78.25, worst -81.45 (RL-Zoo: -76.6); seeds 5-9: median -77.6, worst -81.2.
    "Acrobot-v1": dict(
        steps=100_000,
        eval_every=10_000,
        lr="6.3e-4",
        batch_size=128,
        buffer_size=50_000,
        train_every=4,
        gradient_steps=4,
        target_update_every=250,
        epsilon="linear(1.0, 0.1, 12000)",
        loss="huber",
        n_step=1,
        hidden=[128, 128],
    ),
    # RL-Zoo's settings with 3-step returns, the lr decaying to a tenth and a 128-128
    # network. Median -101.6, worst -104.1 (RL-Zoo: -100.8); seeds 5-9: median -99.7,
    # worst -105.5.
    "MountainCar-v0": dict(
        steps=120_000,
        eval_every=12_000,
        lr="linear(4e-3, 4e-4, 120000)",
        batch_size=128,
        buffer_size=10_000,
        gamma=0.98,
        learning_starts=1000,
        train_every=16,
        gradient_steps=8,
        target_update_every=600,
        epsilon="linear(1.0, 0.07, 24000)",
        loss="huber",
        n_step=3,
        hidden=[128, 128],
    ),
    # RL-Zoo's LunarLander-v2 settings, run on v3, on a 128-128 network (not 256-256),
    # one-step targets, the lr decaying to a tenth. Median 244.5, worst 1.6 (RL-Zoo: 154);
    # seeds 5-9: median 204.0, worst 144.7 (200 is "solved"). On unseen seeds 100-109 an
    # IQM of 146.0 [75.0, 189.2] (2 of 10 at 200; best weights 179.4, 3 of 10): it does not
    # hold what seeds 0-9 showed; not re-tuned (benchmarks/README.md, "Reference curves").
    "LunarLander-v3": dict(
        steps=100_000,
        eval_every=10_000,
        lr="linear(6.3e-4, 6.3e-5, 100000)",
        batch_size=128,
        buffer_size=50_000,
        train_every=4,
        gradient_steps=4,
        target_update_every=250,
        epsilon="linear(1.0, 0.1, 12000)",
        loss="huber",
        n_step=1,
        hidden=[128, 128],
    ),
}

CARTPOLE_50K = dict(steps=50_000, eval_every=12_500, lr="2.3e-3")  # DQNConfig's: the heads'

# QR-DQN (Dabney et al. 2018): `python -m qlearn train dqn --env ID --distributional qr`
# is the env's DQN recipe with these over it (:func:`presets`; a flag such as --quantiles
# still wins). N is RL-Zoo's (rl-baselines3-zoo, hyperparams/qrdqn.yml: 10 for CartPole,
# 25 for Acrobot), and so is the rest of the recipe apart from the network (64-64 and
# 128-128, not 256-256), Acrobot's 1,000 steps before learning (RL-Zoo: 0) and, on
# CartPole, the DQN recipe's 20-step returns (RL-Zoo: 1) and target sync every 256 env
# steps (RL-Zoo: 10; with 128 updates every 256 steps either leaves each burst one frozen
# copy of the net before it). Their scores: HEAD_SCORES (benchmarks/README.md, "QR-DQN and
# C51 recipes"). Acrobot is short of RL-Zoo's -69.1; tried on seeds 0-1 against it (-81.8,
# -78.7): 10 quantiles, the lr decaying to a tenth, no gradient clipping (RL-Zoo's) each
# within 4, kappa 10 (-82.0, -132.2) worse; none near -70, so nothing changed.
# MountainCar, 120k steps: RL-Zoo's QR-DQN settings are its DQN ones, so this is the DQN
# recipe (3-step returns, lr decaying to a tenth, 128-128: RL-Zoo 1-step, constant lr,
# 256-256) with 10 quantiles (RL-Zoo: 25, whose (B, N, N) loss made a 12k-step probe cost
# 3.7x the DQN recipe's CPU). LunarLander, 100k steps, 25 quantiles (RL-Zoo: 170, whose
# loss costs ~30x 25's an update), run once on seeds 100-104 (RL-Zoo: 70.2 on v2).
QR_DQN = {
    "CartPole-v1": dict(distributional="qr", quantiles=10, **CARTPOLE_50K),
    "Acrobot-v1": dict(distributional="qr", quantiles=25),
    "MountainCar-v0": dict(distributional="qr", quantiles=10),
    "LunarLander-v3": dict(distributional="qr", quantiles=25),
}

# C51 (Bellemare et al. 2017): `--env ID --distributional c51` is the env's DQN recipe
# with a categorical head of 51 atoms on the support of the returns the env can give
# (RAINBOW_SUPPORT below: [0, 100] for +1 a step at gamma 0.99, [-100, 0] for -1 a step).
# CartPole, 50k steps: a median of 500.0 (worst 485.3) on seeds 0-4, 500.0 (worst 498.2)
# on seeds 100-104 (CleanRL's c51.py: 498.5 at 500k). MountainCar, 120k steps, the DQN
# recipe's (3-step, gamma 0.98: [-50, 0]), not tuned: a median of -100.2 (worst -103.2)
# on seeds 100-104, -103.0 (worst -138.5) on seeds 0-4 (CleanRL's c51.py: -167.7 at 500k).
# LunarLander, 100k: [-200, 200] holds every G_t of a landing policy (-164 to 172; random
# play's worst, to -315, sit on v_min: benchmarks/lunar_returns.py), which [-100, 100] would
# clip; run once: a median of 196.7 (worst 164.7) on seeds 100-104 (CleanRL: no score).
C51 = {
    "CartPole-v1": dict(distributional="c51", atoms=51, v_min=0.0, v_max=100.0, **CARTPOLE_50K),
    "Acrobot-v1": dict(distributional="c51", atoms=51, v_min=-100.0, v_max=0.0),
    "MountainCar-v0": dict(distributional="c51", atoms=51, v_min=-50.0, v_max=0.0),
    "LunarLander-v3": dict(distributional="c51", atoms=51, v_min=-200.0, v_max=200.0),
}


# `python -m qlearn train dqn --rainbow` (or `qlearn.dqn.default_config(env, rainbow=True)`)
# puts these over the env's DQN recipe, and flags or a --config file given with it win over
# them (`--rainbow --no-noisy` is Rainbow without noisy nets, back on the recipe's epsilon;
# `--rainbow --epsilon 0.1` is refused, as with --noisy). Hessel et al. 2018, Table 1,
# scaled to classic control:
RAINBOW = dict(
    double=True,  # the paper's six components: all on
    dueling=True,
    prioritized=True,
    noisy=True,  # epsilon-greedy off (the paper's epsilon is 0 too)
    distributional="c51",
    n_step=3,  # the paper's n = 3 (the CartPole recipe's 20 would be another algorithm)
    atoms=51,  # the paper's 51 atoms
    sigma0=0.5,  # the paper's sigma0 = 0.5 (Fortunato et al.'s factorised noise)
    per_alpha=0.5,  # the paper's alpha = 0.5 (Schaul et al.'s 0.6 is the config default)
    per_beta0=0.4,  # the paper's beta 0.4 -> 1 over training
)
# Not taken from the paper: its Adam lr 6.25e-5 (eps 1.5e-4), 80k frames before learning,
# a target sync every 32k frames and one update every 4 agent steps are for Atari's
# 50M-frame budgets; each env keeps its DQN recipe's lr, batch, cadence, target syncs and
# network. Its support [-10, 10] is for Atari's clipped rewards; here [v_min, v_max] spans
# the discounted returns the env can give, 1 / (1 - gamma) = 100 steps of reward at
# gamma 0.99 (MountainCar: 50 at 0.98); LunarLander's is its C51 recipe's (CleanRL's c51.py
# default [-100, 100] would clip the states near a landing, worth up to 171). Measured on
# CartPole only, at 20,000 steps, seeds 0-1: a greedy 111 and 109, against the plain
# recipe's 467 and 500; without noisy nets 490 and 500 (benchmarks/README.md, "Rainbow's
# ablation"): the preset is Hessel et al.'s, not yet a recipe tuned for classic control.
RAINBOW_SUPPORT = {
    "CartPole-v1": dict(v_min=0.0, v_max=100.0),  # +1 a step
    "Acrobot-v1": dict(v_min=-100.0, v_max=0.0),  # -1 a step
    "MountainCar-v0": dict(v_min=-50.0, v_max=0.0),  # -1 a step, gamma 0.98
    "LunarLander-v3": dict(v_min=-200.0, v_max=200.0),  # C51's (its comment says why)
}


def rainbow(env_id):
    """The settings ``--rainbow`` puts over ``env_id``'s DQN recipe: :data:`RAINBOW` and the
    env's C51 support (an env without one keeps DQNConfig's [0, 100]).

    >>> rainbow("Acrobot-v1")["v_min"], rainbow("Acrobot-v1")["n_step"]
    (-100.0, 3)
    """
    return RAINBOW | RAINBOW_SUPPORT.get(env_id, {})


def presets(env_id, values):
    """The settings that a config file's and the flags' ``values`` put over ``env_id``'s DQN
    recipe (and under themselves): Rainbow's with ``rainbow=True``, then the recipe of the
    ``distributional`` head asked for (:data:`C51`, :data:`QR_DQN`) if the env has one.

    >>> presets("Acrobot-v1", {"distributional": "qr"})
    {'distributional': 'qr', 'quantiles': 25}
    >>> presets("Pendulum-v1", {"distributional": "qr"})  # no recipe: the config's defaults
    {}
    """
    settings = rainbow(env_id) if values.get("rainbow") is True else {}
    head = values.get("distributional")
    heads = {"c51": C51, "qr": QR_DQN}.get(head if isinstance(head, str) else None, {})
    return settings | heads.get(env_id, {})


def dqn_settings(env_id, rainbow=False, distributional=None):
    """The config fields :func:`qlearn.dqn.default_config` gives ``env_id``, as the command
    line does for ``--env ID [--rainbow] [--distributional HEAD]``: the env's DQN recipe,
    :func:`presets` over it, the head asked for, and epsilon 0 where noisy nets explore.

    >>> dqn_settings("CartPole-v1", distributional="qr")  # the head's recipe wins
    {'steps': 50000, 'eval_every': 12500, 'lr': '2.3e-3', 'distributional': 'qr', 'quantiles': 10}
    >>> dqn_settings("CartPole-v1", rainbow=True)["epsilon"]
    '0'
    """
    asked = dict(rainbow=True) if rainbow else {}
    if distributional is not None:
        asked["distributional"] = distributional
    settings = DQN.get(env_id, {}) | presets(env_id, asked) | asked
    return settings | (dict(epsilon="0") if settings.get("noisy") is True else {})


# -- linear SARSA on tile features (issue 25; qlearn/linear.py) ------------------------------
# MountainCar-v0 is LinearConfig's own default, Sutton & Barto's Figure 10.2 setting (8
# tilings of 8 x 8, alpha 0.5/8, epsilon 0, w = 0: optimism explores); measured in
# benchmarks/mountain_car_figures.py. CartPole-v1: its velocities have no bounds, so the
# tiles span x_dot and theta_dot in [-3, 3]; x gets 1 tile (ignored, as in the tabular
# recipe). Rewards are +1, so q = 0 would be pessimistic and the first action tried would
# win forever: q_init = 100 (= 1 / (1 - gamma)) is optimistic and explores at epsilon 0.
# Seeds 0 and 1 evaluated 500 greedy (20 episodes from seed 10000 + seed) after 300
# episodes; with q_init 0 seed 1 stayed at ~10 steps. On unseen seeds 100-109 its last
# weights fall to an IQM of 376 (5 of 10 at 475) and its best evaluation's (best.npz) hold
# 477 (7 of 10): it learns, then forgets; keep the best weights (benchmarks/README.md).
LINEAR = {
    "CartPole-v1": dict(
        env="CartPole-v1",
        tiles=[1, 4, 6, 6],
        low=[-2.4, -3.0, -0.21, -3.0],
        high=[2.4, 3.0, 0.21, 3.0],
        alpha=0.3,
        gamma=0.99,
        epsilon="0.0",
        q_init=100.0,
        episodes=300,
    ),
}


# What each recipe scored at its own budget: the greedy mean return over its eval_episodes
# from reset seed + 10000, over the seeds named, and where measured the last weights' IQM
# and 95% interval on 10 seeds no recipe was chosen on (benchmarks/README.md: "DQN suite",
# "Reference curves"). `train` prints it beside a run's own score.
UNSEEN = "; on unseen seeds 100-109 an IQM of {} (95% CI)"
SCORES = {
    "tabular": {
        "CartPole-v1": "500.0 on every one of seeds 0-9 and of unseen seeds 100-109",
        "FrozenLake-v1": "a median of 0.737 (worst 0.729) over seeds 0-9"
        + UNSEEN.format("0.739 [0.731, 0.747]"),
        "FrozenLake8x8-v1": "a median of 0.911 (worst 0.845) over seeds 0-9"
        + UNSEEN.format("0.884 [0.803, 0.889]"),
        "CliffWalking-v1": "-13 on every one of seeds 0-9 and of unseen seeds 100-109",
        "Taxi-v4": "a median of 7.873 (worst 7.823) over seeds 0-9"
        + UNSEEN.format("7.900 [7.825, 7.970]"),
        "Blackjack-v1": "a median of -0.048 (worst -0.051) over seeds 0-9"
        + UNSEEN.format("-0.046 [-0.051, -0.044]"),
        "qlearn/RobotArm-v0": "-32.387 on every one of seeds 0-9 and of unseen seeds 100-109",
    },
    "dqn": {
        "CartPole-v1": (
            "a median of 500.0 over seeds 100-119 (worst 408.5; best.npz's 496.0); on unseen "
            "seeds 700-719 an IQM of 500.0 [500.0, 500.0] (95% CI; 20 of 20 at 475 or more, "
            "best.npz's too)"
        ),
        "Acrobot-v1": "a median of -78.3 (worst -81.5) over seeds 0-4"
        + UNSEEN.format("-78.8 [-83.5, -76.6]"),
        "MountainCar-v0": "a median of -101.6 (worst -104.1) over seeds 0-4"
        + UNSEEN.format("-100.2 [-102.6, -99.2]"),
        "LunarLander-v3": "a median of 244.5 (worst 1.6) over seeds 0-4"
        + UNSEEN.format("146.0 [75.0, 189.2]"),
    },
    "linear": {  # benchmarks/README.md: "Linear SARSA on tile features", "Reference curves"
        "MountainCar-v0": "a median of -117.9 (worst -121.1) over seeds 0-4"
        + UNSEEN.format("-119.0 [-125.7, -111.8]"),
        "CartPole-v1": "500 on seeds 0 and 1; on unseen seeds 100-109 an IQM of 376.4 "
        "[217.4, 495.5] (95% CI; 5 of 10 at 475), its best weights 477.3 (evaluate --best)",
    },
}

# What each head's recipe (:data:`QR_DQN`, :data:`C51`) scored at its own budget, as
# SCORES (benchmarks/README.md, "QR-DQN and C51 recipes"): a run with --distributional is
# read against its head's recipe, and one on an env where that head has none, or a
# --rainbow run (no Rainbow recipe is measured yet), against none.
HEAD_SCORES = {
    "qr": {
        "CartPole-v1": "a median of 499.9 (worst 497.0) over seeds 100-104",
        "Acrobot-v1": "a median of -83.6 (worst -106.6) over seeds 100-104; an IQM of -80.7 "
        "[-86.2, -78.8] (95% CI) over 100-109",
        "MountainCar-v0": "a median of -100.4 (worst -105.2) over seeds 100-104; an IQM of "
        "-100.1 [-101.5, -99.1] (95% CI) over 100-109",
        "LunarLander-v3": "a median of 235.3 (worst 14.2) over seeds 100-104; an IQM of "
        "187.2 [116.7, 229.2] (95% CI) over 100-109",
    },
    "c51": {
        "CartPole-v1": "a median of 500.0 (worst 498.2) over seeds 100-104",
        "MountainCar-v0": "a median of -100.2 (worst -103.2) over seeds 100-104; an IQM of "
        "-100.3 [-104.4, -99.2] (95% CI; worst -121.4) over 100-109",
        "Acrobot-v1": "an IQM of -69.6 [-73.1, -68.6] (95% CI; worst -78.2) over seeds "
        "100-109, chosen on none",
        "LunarLander-v3": "a median of 196.7 (worst 164.7) over seeds 100-104; an IQM of "
        "215.6 [175.9, 242.5] (95% CI) over 100-109",
    },
}
