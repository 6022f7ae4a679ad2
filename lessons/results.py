# %% [markdown]
# # Results: what every recipe scores, seed by seed
#
# "Is my run normal?" needs something to hold a run against. For every env with a recipe
# (`qlearn/envs/recipes.py`, what `python -m qlearn train AGENT --env ID` starts from),
# `benchmarks/references.py` trained the recipe on 10 or more seeds with evaluation during
# training (`--eval-every`: greedy episodes on validation seeds, seed + 20000) and stored
# every seed's evaluations in the package, `qlearn/envs/references/`. This page only reads
# those files and draws them; nothing here trains (each file's first line says which
# commit made it, when, and how long it took).
#
# The seeds are seeds the recipes were **not** chosen on (100 and up; the recipes were
# chosen on seeds 0-19 or fewer), so the band is where a new seed of yours should fall.
#
# **Reading**: Agarwal et al. (2021), "Deep Reinforcement Learning at the Edge of the
# Statistical Precipice" (the IQM and its stratified bootstrap interval: Lesson 23);
# Raffin et al., RL Baselines3 Zoo (the published DQN scores drawn as anchors).

# %%
from qlearn.drawing.results import draw_bands, table
from qlearn.envs import recipes
from qlearn.envs.references import available, reference
from qlearn.teaching import show

# the figure to read each recipe against: the optimum where the env has a model (value
# iteration's policy; for the stochastic envs its median over the same 1,000 test
# episodes, benchmarks/README.md "Tabular toy-text"), CartPole's maximum, and the
# published RL-Zoo DQN score (rl-baselines3-zoo's benchmark table; LunarLander: its v2);
# for the heads RL-Zoo's QR-DQN and CleanRL's C51, which has no LunarLander score: there,
# gymnasium's "solved" 200
ANCHORS = {
    ("tabular", "qlearn/RobotArm-v0"): (-32.387, "optimum -32.387"),
    ("tabular", "CliffWalking-v1"): (-13.0, "optimum -13"),
    ("tabular", "Taxi-v4"): (7.907, "optimum 7.907"),
    ("tabular", "FrozenLake-v1"): (0.730, "optimum 0.730"),
    ("tabular", "FrozenLake8x8-v1"): (0.913, "optimum 0.913"),
    ("tabular", "Blackjack-v1"): (-0.043, "optimum -0.043"),
    ("tabular", "CartPole-v1"): (500.0, "maximum 500"),
    ("dqn", "CartPole-v1"): (500.0, "RL-Zoo 500"),
    ("dqn", "Acrobot-v1"): (-76.6, "RL-Zoo -76.6"),
    ("dqn", "MountainCar-v0"): (-100.8, "RL-Zoo -100.8"),
    ("dqn", "LunarLander-v3"): (154.4, "RL-Zoo 154.4 (v2)"),
    ("dqn+qr", "CartPole-v1"): (500.0, "RL-Zoo QR-DQN 500"),
    ("dqn+qr", "Acrobot-v1"): (-69.1, "RL-Zoo QR-DQN -69.1"),
    ("dqn+c51", "CartPole-v1"): (498.5, "CleanRL C51 498.5 (500k)"),
    ("dqn+c51", "Acrobot-v1"): (-88.8, "CleanRL C51 -88.8 (500k)"),
    ("dqn+qr", "MountainCar-v0"): (-106.0, "RL-Zoo QR-DQN -106.0"),
    ("dqn+c51", "MountainCar-v0"): (-167.7, "CleanRL C51 -167.7 (500k)"),
    ("dqn+qr", "LunarLander-v3"): (70.2, "RL-Zoo QR-DQN 70.2 (v2)"),
    ("dqn+c51", "LunarLander-v3"): (200.0, "solved 200 (CleanRL C51: none)"),
    ("linear", "MountainCar-v0"): (-110.0, "solved -110"),
    ("linear", "CartPole-v1"): (500.0, "maximum 500"),
}
# the recipes, in the order of the lessons: tables, DQN and its heads, linear features
RECIPES = {
    "tabular": recipes.TABULAR,
    "dqn": recipes.DQN,
    "dqn+qr": recipes.QR_DQN,
    "dqn+c51": recipes.C51,
    "linear": {"MountainCar-v0": {}} | recipes.LINEAR,  # LinearConfig's own env, then these
}
ORDER = list(RECIPES)
refs = [
    reference(env, agent) for agent, env in sorted(available(), key=lambda a: ORDER.index(a[0]))
]
for ref in refs:
    print(f"{ref.agent} {ref.env}: {ref.made}")
recipes_without = [
    f"{agent} {env}"
    for agent, recipe in RECIPES.items()
    for env in recipe
    if (agent, env) not in available()
]
print("recipes with no reference yet:", ", ".join(recipes_without) or "none")

# %% [markdown]
# ## The curves: the median seed and the middle half
# Each panel is one recipe: every seed's evaluations (grey), their median at each env step
# (blue) and the band between the 25th and 75th percentiles over seeds, with the anchor
# dashed. A tabular evaluation is 10 greedy episodes, a linear one 5 and a DQN one 10, so
# a single seed's curve is noisy (FrozenLake's success rate moves in steps of 0.1); the
# band is steadier. Tables and linear learners train for a number of episodes, so their seeds
# end at different env steps (a CartPole seed that balances longer takes more): the band
# spans the steps that every seed reached.

# %%
fig = draw_bands(refs, ANCHORS)
show(
    fig,
    "results_bands.png",
    alt=(
        "One panel per recipe: greedy evaluation return against env steps, every seed faint, "
        "the median over seeds and its interquartile band, and the recipe's anchor dashed."
    ),
)

# %% [markdown]
# ## The final scores
# Each seed's last evaluation, over the seeds: the interquartile mean with its 95%
# stratified bootstrap interval (Lesson 23), then the median, the worst and the best
# seed; **s/run** is one seed's training time (CPU seconds on one core where the file
# records them, else wall seconds on a machine other jobs shared). These last evaluations
# are few episodes each; the score of the final and of the best weights on 100 or more
# test episodes (seed + 10000), over the same seeds, is in `benchmarks/README.md`
# ("Reference curves").

# %%
print(table(refs, ANCHORS))

# %% [markdown]
# ## Your run against the reference
# `qlearn.reference(env_id, agent)` gives the curves as arrays, to draw your own curve on
# the band; `python -m qlearn doctor RUN` says, at each of your run's evaluations, which
# percentile of the reference seeds it beats:
#
#     ref = qlearn.reference("CartPole-v1", "dqn")
#     ref.at(25_000)                  # every reference seed's evaluation at env step 25,000
#     ref.percentile(25_000, 180.0)   # the share of them that a score of 180 beats
#
# A run below every reference seed from some step on is the doctor's first finding: an
# unlucky seed is rarely below all of them.
