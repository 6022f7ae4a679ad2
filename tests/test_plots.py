"""qlearn/drawing/plots.py: what a learner reads off each figure (lines, labels, title, legend
placement, reference values), read back from the figure object."""

import os

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from qlearn.drawing.plots import (
    check_output_path,
    curve_title,
    moving_mean,
    plot_learning_curve,
    plot_runs,
    reference_lines,
    seed_band,
    variants,
)
from qlearn.envs import RobotArmEnv


def horizontal_lines(ax):
    """{label: y} of the reference lines (axhline: two points at the same y)."""
    return {
        ln.get_label(): ln.get_ydata()[0]
        for ln in ax.lines
        if len(ln.get_ydata()) == 2 and ln.get_ydata()[0] == ln.get_ydata()[1]
    }


def legend_is_below_the_axes(fig):
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    legend, box = ax.get_legend().get_window_extent(), ax.get_window_extent()
    width, height = fig.bbox.width, fig.bbox.height
    return (
        legend.y1 <= box.y0
        and legend.x0 >= 0
        and legend.x1 <= width
        and legend.y0 >= 0
        and height > 0
    )


def test_the_positional_call_still_works_and_its_title_is_kept():
    fig = plot_learning_curve([1.0, 2.0, 3.0, 4.0], title="tabular on CartPole-v1", window=2)
    ax = fig.axes[0]
    assert ax.get_title() == "tabular on CartPole-v1"
    raw, mean = ax.lines[0], ax.lines[1]
    np.testing.assert_allclose(raw.get_ydata(), [1, 2, 3, 4])
    np.testing.assert_allclose(mean.get_ydata(), [1, 1.5, 2.5, 3.5])  # worked by hand
    assert [raw.get_label(), mean.get_label()] == [
        "return of each training episode",
        "mean of the last 2 episodes",
    ]


def test_cartpole_curve_shows_its_maximum_and_solved_line_and_names_the_run():
    fig = plot_learning_curve(
        np.arange(50.0), env="CartPole-v1", agent="dqn", variants=["double", "dueling"], seed=3
    )
    ax = fig.axes[0]
    assert horizontal_lines(ax) == {"maximum (500 steps)": 500.0, "solved (475)": 475.0}
    assert ax.get_title() == "dqn (double, dueling) on CartPole-v1, seed 3"
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts == [
        "return of each training episode",
        "mean of the last 100 episodes",
        "maximum (500 steps)",
        "solved (475)",
    ]
    assert legend_is_below_the_axes(fig)


def test_the_greedy_score_after_training_is_marked_after_the_last_episode():
    # A short DQN run's exploring episodes can average 30 while its greedy policy scores
    # 438: the figure must show both, or it contradicts what train printed.
    ax = plot_learning_curve([10.0, 20.0, 30.0], env="CartPole-v1", greedy=(438.2, 5)).axes[0]
    (star,) = [line for line in ax.lines if line.get_marker() == "*"]
    assert (list(star.get_xdata()), list(star.get_ydata())) == ([4], [438.2])
    assert star.get_label() == "greedy after training: 438.20 (5 episodes, no exploration)"
    assert not [
        line for line in plot_learning_curve([1.0]).axes[0].lines if line.get_marker() == "*"
    ]


@pytest.mark.parametrize(
    "env_id, y", [("Acrobot-v1", -100.0), ("MountainCar-v0", -110.0), ("LunarLander-v3", 200.0)]
)
def test_known_solved_thresholds(env_id, y):
    assert [line[0] for line in reference_lines(env_id)] == [y]
    assert list(horizontal_lines(plot_learning_curve([0.0], env=env_id).axes[0]).values()) == [y]


def test_other_envs_fall_back_to_their_gymnasium_threshold():
    assert reference_lines("FrozenLake-v1") == [(0.7, "solved (0.7)")]  # its spec's 0.70
    assert reference_lines("Pendulum-v1") == []  # none known
    # a run's measured optimum (CliffWalking's is -13: 13 steps along the cliff's edge)
    assert reference_lines("CliffWalking-v1", optimum=-13.0) == [
        (-13.0, "optimal policy (-13.00, value iteration)")
    ]
    assert reference_lines("FrozenLake-v1", optimum=0.768) == [
        (0.768, "optimal policy (0.77, value iteration)"),
        (0.7, "solved (0.7)"),
    ]


def test_a_title_names_the_variants_and_a_tabular_target_other_than_q_learning():
    assert variants({"agent": "tabular", "algorithm": "sarsa"}) == ["sarsa"]
    assert variants({"agent": "tabular", "algorithm": "q_learning"}) == []
    assert variants({"agent": "dqn", "double": True, "dueling": False}) == ["double"]
    assert curve_title("CliffWalking-v1", "tabular", ["sarsa"], 0) == (
        "tabular (sarsa) on CliffWalking-v1, seed 0"
    )


def test_robot_arm_reference_is_the_optimal_return_worked_by_hand():
    # From (0, 0) to (5, 5), up and right in turn: each step's reward is -distance left.
    cells = [(1, 0), (1, 1), (2, 1), (2, 2), (3, 2), (3, 3), (4, 3), (4, 4), (5, 4), (5, 5)]
    by_hand = -sum(np.hypot(5 - x, 5 - y) for x, y in cells)  # -32.387
    ((y, label),) = reference_lines("qlearn/RobotArm-v0", RobotArmEnv())
    assert y == pytest.approx(by_hand), (y, by_hand)
    ax = plot_learning_curve([-60.0, -40.0], reference=[(y, label)]).axes[0]
    assert horizontal_lines(ax) == {label: pytest.approx(by_hand)}
    assert "value iteration" in label


def test_a_number_as_reference_is_one_labelled_line():
    ax = plot_learning_curve([1.0, 2.0], reference=-32.39).axes[0]
    assert horizontal_lines(ax) == {"reference (-32.39)": -32.39}


def test_runs_plot_has_a_title_labels_and_a_legend_below():
    rng = np.random.default_rng(0)
    curves = {
        "lr=0.001 (2 seeds: 0, 1)": [rng.normal(size=30), rng.normal(size=25)],
        "lr=0.002 (seed 0)": [rng.normal(size=30)],
    }
    fig = plot_runs(
        curves,
        window=5,
        title="Learning curves: dqn on CartPole-v1",
        reference=[(500.0, "maximum (500 steps)")],
    )
    ax = fig.axes[0]
    assert ax.get_title() == "Learning curves: dqn on CartPole-v1"
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts == [
        "lr=0.001 (2 seeds: 0, 1)",
        "band: 95% bootstrap CI of the IQM over seeds",
        "lr=0.002 (seed 0)",
        "maximum (500 steps)",
    ]
    np.testing.assert_allclose(
        ax.lines[1].get_ydata(), moving_mean(curves["lr=0.002 (seed 0)"][0], 5)
    )
    assert len(ax.lines[0].get_ydata()) == 25  # seeds cut to the shortest
    assert legend_is_below_the_axes(fig)


@pytest.mark.parametrize(
    "path, fragment",
    [("/etc/passwd/x.png", "/etc/passwd is a file"), ("curves.jpg", "must end in .png")],
)
def test_unwritable_outputs_are_refused_before_any_work(path, fragment):
    with pytest.raises(ValueError, match=fragment):
        check_output_path(path, ".png", "--out")


@pytest.mark.skipif(
    not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root may write in a read-only folder"
)
def test_a_read_only_folder_is_refused(tmp_path):
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(ValueError, match="cannot write in"):
            check_output_path(folder / "c.png", ".png", "--out")
    finally:
        folder.chmod(0o700)


def test_a_curve_of_successes_and_failures_is_a_success_rate_on_a_zero_to_one_axis():
    returns = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0]  # FrozenLake: the goal reached or not
    ax = plot_learning_curve(returns, window=4, env="FrozenLake-v1").axes[0]
    rate = [0, 0, 1 / 3, 1 / 4, 2 / 4, 3 / 4, 3 / 4, 3 / 4]  # worked by hand, last 4 at most
    np.testing.assert_allclose(ax.lines[0].get_ydata(), rate)
    assert ax.lines[0].get_label() == "success rate of the last 4 training episodes (exploring)"
    assert len([ln for ln in ax.lines if len(ln.get_ydata()) == len(returns)]) == 1  # no bars
    assert ax.get_ylabel() == "success rate (return 1: goal reached)"
    assert ax.get_ylim() == pytest.approx((-0.03, 1.03))
    # any other return keeps the faint per-episode returns under the mean
    ax = plot_learning_curve([0.0, 2.0, 1.0], window=2).axes[0]
    assert len(ax.lines) == 2 and ax.get_ylabel() == "return (undiscounted)"


def test_a_comparison_axis_spans_the_plateaus_and_the_optimum_not_the_first_episodes():
    # the cliff of lesson 17: both start near -2000; SARSA settles at -28, Q-learning at -50
    sarsa = np.r_[np.full(10, -2000.0), np.full(190, -28.0)]
    q_learning = np.r_[np.full(10, -1800.0), np.full(190, -50.0)]
    optimum = [(-13.0, "optimal policy (-13.00, value iteration)")]
    fig = plot_runs({"sarsa": [sarsa], "q_learning": [q_learning]}, window=10, reference=optimum)
    ax = fig.axes[0]
    low, high = ax.get_ylim()
    span = -13.0 - -50.0  # the plateaus and the optimum, with 10% of that on each side
    assert (low, high) == pytest.approx((-50.0 - 0.1 * span, -13.0 + 0.1 * span))
    assert horizontal_lines(ax) == {optimum[0][1]: -13.0}
    assert ax.get_xlabel() == "episode (the first episodes lie below the axis)"


def test_the_seed_band_is_the_iqm_of_eight_seeds_inside_its_bootstrap_interval():
    # 8 seeds at constant levels 1..7 and 100: the IQM cuts 2 at each end: (3+4+5+6) / 4
    levels = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0])
    curves = np.repeat(levels[:, None], 50, axis=1)  # (seeds, episodes)
    middle, at, low, high = seed_band(curves, points=10)
    np.testing.assert_allclose(middle, 4.5)
    assert len(at) == 10 and at[0] == 0 and at[-1] == 49
    assert (low <= 4.5).all() and (high >= 4.5).all() and (high < 100).all(), (low, high)


def test_evaluations_during_training_are_the_line_drawn_over_the_training_curve():
    fig = plot_learning_curve(
        [1.0, 2.0, 3.0, 4.0], window=2, evaluations=([2, 4], [5.0, 9.0], [1, 0])
    )
    ax = fig.axes[0]
    (line,) = [x for x in ax.lines if x.get_label().startswith("greedy evaluation during")]
    assert line.get_xdata().tolist() == [2, 4] and line.get_ydata().tolist() == [5.0, 9.0]
    faint = [x for x in ax.lines if x.get_label() == "mean of the last 2 episodes"][0]
    assert faint.get_alpha() == 0.5  # behind it, fainter than without evaluations


def test_a_run_cut_before_its_first_evaluation_is_drawn_as_one_without_evaluations():
    empty = np.zeros(0)
    ax = plot_learning_curve([1.0, 2.0, 3.0, 4.0], window=2, evaluations=(empty,) * 3).axes[0]
    assert not [x for x in ax.lines if x.get_label().startswith("greedy evaluation during")]
    mean = [x for x in ax.lines if x.get_label() == "mean of the last 2 episodes"][0]
    assert mean.get_alpha() == 1.0  # nothing drawn over it


# -- issue 33, sixth mutation pass: what test_plots.py did not read back -------------------


def test_the_moving_mean_is_of_the_last_100_by_default_and_sums_float32_in_float64():
    x = np.arange(150.0)
    by_hand = [np.mean(x[max(0, i - 99) : i + 1]) for i in range(150)]  # 100 values at most
    np.testing.assert_allclose(moving_mean(x), by_hand)
    big = np.array([1e8, 1, 1, 1], dtype=np.float32)  # float32's cumsum would lose the ones
    np.testing.assert_allclose(moving_mean(big, 2), [1e8, (1e8 + 1) / 2, 1, 1], rtol=0, atol=0)


def test_the_model_optimum_is_the_mean_of_100_episodes_from_seed_0_and_none_without_model():
    from qlearn.drawing.plots import model_optimum
    from qlearn.dynamic_programming import optimal_policy
    from qlearn.envs import make
    from qlearn.rollout import evaluate

    lake = make("FrozenLake-v1")  # slippery: the mean depends on the episodes and the seed
    by_hand = float(np.mean(evaluate(optimal_policy(lake), lake, 100, seed=0)))
    assert model_optimum(lake) == by_hand
    other = float(np.mean(evaluate(optimal_policy(lake), lake, 101, seed=1)))
    assert other != by_hand  # the test can tell
    assert model_optimum(make("CartPole-v1")) is None  # no model: no line


def test_a_curve_of_one_success_is_a_success_rate_and_no_curve_is_not():
    from qlearn.drawing.plots import is_success_or_failure

    assert is_success_or_failure([1.0]) and is_success_or_failure([0.0])
    assert not is_success_or_failure([]) and not is_success_or_failure([0.0, 0.5])


def test_the_plateau_is_the_last_half_of_an_odd_curve_and_a_flat_one_gets_a_margin_of_1():
    from qlearn.drawing.plots import plateau_limits

    # 5 values: the last half starts at index int(5 * 0.5) = 2, whose -50 sets the low
    # (-60 is in the first half); the highest anywhere is -40: a margin of 0.1 * 10
    assert plateau_limits([np.array([-100.0, -60, -50, -40, -40])]) == (-51.0, -39.0)
    assert plateau_limits([np.array([3.0, 3.0])]) == (2.0, 4.0)  # no spread: +-1
    # rounded to 6 decimals: 1/3 - 1 and 1/3 + 1
    assert plateau_limits([np.array([1 / 3, 1 / 3])]) == (-0.666667, 1.333333)


def test_a_title_is_made_of_the_parts_given_and_learning_curve_without_any():
    assert curve_title() == "Learning curve"
    assert curve_title(agent="dqn") == "dqn"
    assert curve_title(env="CartPole-v1") == "on CartPole-v1"
    assert curve_title("CartPole-v1", "dqn", seed=0) == "dqn on CartPole-v1, seed 0"
    assert curve_title("CartPole-v1", "dqn", [], None) == "dqn on CartPole-v1"


def test_up_to_four_reference_lines_are_black_and_never_solid():
    refs = [(4.0, "a"), (3.0, "b"), (2.0, "c"), (1.0, "d")]
    ax = plot_learning_curve([0.0, 5.0], reference=refs).axes[0]
    lines = [ln for ln in ax.lines if ln.get_label() in "abcd"]
    assert [ln.get_label() for ln in lines] == ["a", "b", "c", "d"]
    assert all(ln.get_color() in ("black", "k") for ln in lines)
    styles = [ln.get_linestyle() for ln in lines]
    assert "-" not in styles and len(set(styles[:3])) == 3, styles  # three told apart


def _legend_columns(fig):
    """How many columns the legend has, from where its texts stand once drawn."""
    FigureCanvasAgg(fig).draw()
    texts = fig.axes[0].get_legend().get_texts()
    return len({round(t.get_window_extent().x0) for t in texts})


@pytest.mark.parametrize("length, columns", [(41, 1), (40, 2), (26, 2), (25, 3)])
def test_the_legend_has_fewer_columns_the_longer_its_longest_label(length, columns):
    from matplotlib.figure import Figure

    from qlearn.drawing.plots import legend_below

    ax = Figure().subplots()
    for i, label in enumerate(["m" * length, "x", "y", "z"]):  # the longest, three short
        ax.plot([0, 1], [i, i], label=label)
    legend_below(ax)
    assert _legend_columns(ax.figure) == columns


def test_the_legend_is_centred_under_the_axes_without_a_frame_and_no_wider_than_its_labels():
    fig = plot_learning_curve([0.0, 5.0])  # two short labels: two columns, not three
    assert _legend_columns(fig) == 2
    ax = fig.axes[0]
    legend, box = ax.get_legend().get_window_extent(), ax.get_window_extent()
    assert abs((legend.x0 + legend.x1) / 2 - (box.x0 + box.x1) / 2) < 1.0
    assert not ax.get_legend().get_frame_on()


def test_a_learning_curve_is_drawn_on_the_axes_given_against_episodes_from_1():
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    fig = plot_learning_curve([5.0, -1.0, 2.0], ax=ax, window=2)
    assert fig is ax.figure and len(ax.lines) == 2
    raw, mean = ax.lines
    assert raw.get_xdata().tolist() == [1, 2, 3] and mean.get_xdata().tolist() == [1, 2, 3]
    assert raw.get_ydata().tolist() == [5.0, -1.0, 2.0]
    assert raw.get_alpha() < 1 and raw.get_color() == mean.get_color()  # faint, same colour
    assert ax.get_xlabel() == "episode"
    binary = plot_learning_curve([0.0, 1.0]).axes[0].lines[0]
    assert binary.get_xdata().tolist() == [1, 2]


def test_evaluations_are_black_dots_in_a_translucent_band_of_one_std():
    from matplotlib.colors import to_rgba

    ax = plot_learning_curve([1.0, 2.0], evaluations=([1, 2], [5.0, 9.0], [1.0, 2.0])).axes[0]
    (line,) = [x for x in ax.lines if x.get_label().startswith("greedy evaluation during")]
    assert line.get_marker() == "o" and to_rgba(line.get_color()) == to_rgba("k")
    (band,) = ax.collections
    assert band.get_label() == "+- its std" and band.get_alpha() < 1
    assert to_rgba(band.get_facecolor()[0], 1) == to_rgba("k")
    y = band.get_paths()[0].vertices
    assert {(1.0, 4.0), (1.0, 6.0), (2.0, 7.0), (2.0, 11.0)} <= {
        (float(a), float(b)) for a, b in y
    }
    assert "+- its std" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_the_greedy_star_stands_alone_in_a_colour_of_its_own_and_counts_its_episodes():
    from matplotlib.colors import to_rgba

    def star(n):
        ax = plot_learning_curve([1.0, 2.0], env="CartPole-v1", greedy=(3.0, n)).axes[0]
        (s,) = [line for line in ax.lines if line.get_marker() == "*"]
        return ax, s

    ax, s = star(1)
    assert s.get_label() == "greedy after training: 3.00 (1 episode, no exploration)"
    assert star(2)[1].get_label() == "greedy after training: 3.00 (2 episodes, no exploration)"
    assert s.get_linestyle() == "None"  # a mark, no line through it in the legend
    others = {to_rgba(line.get_color()) for line in ax.lines if line is not s}
    assert to_rgba(s.get_color()) not in others


def test_the_seed_band_spreads_200_points_and_takes_the_seed_it_is_given():
    from qlearn.statistics import bootstrap_ci, iqm

    curves = np.random.default_rng(0).normal(size=(20, 1000))  # 20 seeds
    middle, at, low, high = seed_band(curves)
    assert len(at) == 200 and at[0] == 0 and at[-1] == 999
    i = int(at[7])
    assert (low[7], high[7]) == bootstrap_ci(curves[:, i], iqm, seed=0)
    _, _, low1, high1 = seed_band(curves, points=10, seed=1)
    i = int(np.linspace(0, 999, 10).astype(int)[3])
    assert (low1[3], high1[3]) == bootstrap_ci(curves[:, i], iqm, seed=1)
    assert (low1[3], high1[3]) != bootstrap_ci(curves[:, i], iqm, seed=0)


def test_several_seeds_are_their_iqm_in_a_band_of_their_colour_labelled_once():
    from matplotlib.colors import to_rgba

    rng = np.random.default_rng(1)
    a = [rng.normal(size=12) for _ in range(2)]
    b = [rng.normal(size=12) + 5 for _ in range(3)]
    one = [rng.normal(size=12) - 5]  # one seed between them: a line without a band
    ax = plot_runs({"a": a, "one": one, "b": b}, window=3).axes[0]
    assert [line.get_label() for line in ax.lines] == ["a", "one", "b"]
    lines = [ax.lines[0], ax.lines[2]]
    # 2 and 3 seeds: the IQM trims none (n // 4 = 0), so it is the mean of the moving means
    for line, runs in zip(lines, (a, b)):
        assert line.get_xdata().tolist() == list(range(1, 13))  # episodes from 1
        by_hand = np.mean([moving_mean(r, 3) for r in runs], axis=0)
        np.testing.assert_allclose(line.get_ydata(), by_hand, rtol=1e-12)
    bands = ax.collections
    assert len(bands) == 2
    for line, band, runs in zip(lines, bands, (a, b)):
        assert to_rgba(band.get_facecolor()[0], 1) == to_rgba(line.get_color())
        assert band.get_alpha() < 1
        means = np.stack([moving_mean(r, 3) for r in runs])
        _, at, low, high = seed_band(means)
        xy = band.get_paths()[0].vertices
        inside = xy[(xy[:, 0] >= 1) & (xy[:, 0] <= 12)]
        assert set(inside[:, 0]) <= set(at + 1.0)  # drawn at the band's episodes
        assert inside[:, 1].min() == pytest.approx(low.min())
        assert inside[:, 1].max() == pytest.approx(high.max())
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts.count("band: 95% bootstrap CI of the IQM over seeds") == 1, texts
    assert ax.get_ylabel() == "return (IQM over seeds of the mean of the last 3 episodes)"
    assert ax.get_title() == "Learning curves" and ax.get_xlabel() == "episode"


def test_one_seed_a_curve_is_its_moving_mean_of_100_with_no_band_on_the_axes_given():
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    run = np.arange(150.0)
    fig = plot_runs({"one": [run]}, ax=ax, reference=200.0)  # a number as reference
    assert fig is ax.figure
    (line,) = [x for x in ax.lines if x.get_label() == "one"]
    np.testing.assert_allclose(line.get_ydata(), moving_mean(run, 100))
    assert line.get_xdata()[0] == 1
    assert not ax.collections  # no band, and none labelled
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["one", "reference (200)"]
    assert ax.get_ylabel() == "return (mean of the last 100 episodes)"
    # the axis takes in the reference: 200 above a tail of 25 .. 99.5 (moving means)
    assert ax.get_ylim()[1] > 200.0


def test_runs_of_successes_and_failures_are_rates_on_a_zero_to_one_axis():
    ax = plot_runs({"lake": [[0.0, 1.0, 1.0, 0.0], [1.0, 1.0, 0.0, 0.0]]}, window=2).axes[0]
    assert ax.get_ylim() == pytest.approx((-0.03, 1.03))
    assert ax.get_ylabel().startswith("success rate (IQM over seeds of the mean")


def test_a_curve_that_touches_the_bottom_of_the_axis_is_not_said_to_lie_below_it():
    # last half [-50, -13]: low -50 - 0.1 * 37 = -53.7, which the first value equals
    ax = plot_runs({"x": [np.array([-53.7, -50.0, -50.0, -13.0])]}, window=1).axes[0]
    assert ax.get_ylim()[0] == -53.7
    assert ax.get_xlabel() == "episode"


def test_a_folder_as_output_and_a_folder_that_refuses_a_file_are_named(tmp_path, monkeypatch):
    import errno

    from qlearn.drawing import plots

    folder = tmp_path / "curves.png"  # a folder with a file's name
    folder.mkdir()
    with pytest.raises(ValueError) as e:
        check_output_path(folder, ".png", "--out")
    assert str(e.value) == f"--out {folder} is a folder; name the .png file to write"
    deep = tmp_path / "a" / "b" / "c.png"  # parents to be made: the nearest one is tried
    assert check_output_path(deep, ".png", "--out") == deep
    tried = []

    def refuse(dir):
        tried.append(dir)
        raise OSError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(plots.tempfile, "TemporaryFile", refuse)
    with pytest.raises(ValueError) as e:
        check_output_path(deep, ".png", "--out")
    assert tried == [tmp_path]
    assert str(e.value) == f"--out {deep}: cannot write in {tmp_path} (Permission denied)"


def test_runs_of_one_env_made_alike_share_its_reference_lines_and_others_none():
    from qlearn.drawing.plots import common_reference

    lake = [(1.0, "optimal policy (1.00, value iteration)"), (0.7, "solved (0.7)")]
    same = ("FrozenLake-v1", {"is_slippery": False, "map_name": "4x4"})
    reordered = ("FrozenLake-v1", {"map_name": "4x4", "is_slippery": False})
    assert common_reference([same, reordered]) == lake  # made with the kwargs, in any order
    assert common_reference([("FrozenLake-v1", {"is_slippery": False})]) == lake  # one run
    cartpole = [(500.0, "maximum (500 steps)"), (475.0, "solved (475)")]
    assert common_reference([("CartPole-v1", None), ("CartPole-v1", {})]) == cartpole
    assert common_reference([same, ("FrozenLake-v1", {})]) is None  # slippery: another env
    assert common_reference([("CartPole-v1", {}), ("Acrobot-v1", {})]) is None
