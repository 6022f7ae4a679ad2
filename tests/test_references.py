"""qlearn/envs/references.py: reading the stored reference curves, interpolating a seed's
curve between its evaluations and placing a score among the seeds, against values worked
by hand; damaged files refused in one line; the stored data small and whole."""

import pytest

import qlearn
from qlearn.envs import references
from qlearn.envs.references import FOLDER, available, reference

HAND = (
    "# made by hand\nseed,step,mean,std,episodes\n"
    "0,100,0,0,5\n0,200,10,0,5\n1,100,4,0,5\n1,300,8,0,5\n"
)


@pytest.fixture
def hand(tmp_path):
    (tmp_path / "tabular-Hand-v0.csv").write_text(HAND)
    return reference("Hand-v0", "tabular", tmp_path)


def test_each_seeds_curve_is_interpolated_between_its_evaluations(hand):
    assert hand.made == "made by hand" and hand.seeds.tolist() == [0, 1]
    # seed 0: 0 at 100, 10 at 200 -> 5 at 150; seed 1: 4 at 100, 8 at 300 -> 5 at 150
    assert hand.at(150).tolist() == [5.0, 5.0]
    at250 = hand.at(250)  # seed 0 has no evaluation past 200; seed 1: 4 + 4 * 150 / 200
    assert at250[1] == 7.0 and at250[0] != at250[0]  # NaN


def test_the_percentile_counts_the_seeds_beaten_ties_half(hand):
    assert hand.percentile(150, 6.0) == 100.0  # beats both
    assert hand.percentile(150, 5.0) == 50.0  # ties both: half each
    assert hand.percentile(100, 2.0) == 50.0  # beats seed 0 (0), not seed 1 (4)
    assert hand.percentile(250, 0.0) == 0.0  # only seed 1 counts there
    assert hand.percentile(400, 1.0) != hand.percentile(400, 1.0)  # NaN: no seed there


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("# x\nseed,step\n0,1\n", "its header is"),
        ("# x\nseed,step,mean,std,episodes\n0,200,1,0,5\n0,100,1,0,5\n", "do not rise"),
        ("# x\nseed,step,mean,std,episodes\n0,100,nan,0,5\n0,200,1,0,5\n", "not finite"),
        ("", "damaged"),
    ],
)
def test_a_damaged_reference_is_one_line_naming_it(tmp_path, text, fragment):
    (tmp_path / "tabular-Bad-v0.csv").write_text(text)
    with pytest.raises(ValueError, match=fragment):
        reference("Bad-v0", "tabular", tmp_path)


def test_an_env_without_a_reference_has_none():
    assert qlearn.reference("NoSuchEnv-v0") is None


def test_the_stored_references_are_whole_small_and_made_by_the_script():
    assert available(), "no reference stored"
    total = 0
    for agent, env in available():
        ref = reference(env, agent)
        assert "benchmarks/references.py at commit" in ref.made, ref.made
        assert len(ref.seeds) >= 10, (env, ref.seeds)  # DQN CartPole's: 20
        total += references.path_of(env, agent).stat().st_size
    assert total < 1_000_000, f"{total} bytes in {FOLDER}"


def test_without_an_agent_the_one_stored_is_read_and_two_must_be_named(tmp_path):
    (tmp_path / "dqn-Hand-v0.csv").write_text(HAND)
    assert reference("Hand-v0", folder=tmp_path).agent == "dqn"
    (tmp_path / "tabular-Hand-v0.csv").write_text(HAND)
    with pytest.raises(ValueError, match="a reference for each of dqn, tabular: name one"):
        reference("Hand-v0", folder=tmp_path)


def test_the_dqn_cartpole_reference_is_the_recipes_evaluation_clock():
    # the default recipe evaluates every eval_every env steps up to its budget
    from qlearn.dqn import default_config

    config, ref = default_config("CartPole-v1"), reference("CartPole-v1", "dqn")
    expected = list(range(config.eval_every, config.steps + 1, config.eval_every))
    assert all(s.tolist() == expected for s in ref.steps), (ref.steps[0], expected)
    assert len(ref.seeds) >= 10 and ref.seeds.min() >= 100  # seeds it was not chosen on


# -- the book's Results page (qlearn/drawing/results.py, lessons/results.py) ----------------


def test_the_final_row_is_each_seeds_last_evaluation_over_the_seeds(hand):
    from qlearn.drawing.results import final_row, finals, seconds_per_run

    assert finals(hand).tolist() == [10.0, 8.0]  # seed 0 ends at 10, seed 1 at 8
    row = final_row(hand)
    # IQM of two scores trims none (n // 4 = 0): their mean; a resample's IQM stays within
    assert (row["iqm"], row["median"], row["min"], row["max"]) == (9.0, 9.0, 8.0, 10.0)
    assert 8.0 <= row["ci_low"] <= row["ci_high"] <= 10.0 and row["range"] == "0-1"
    assert seconds_per_run(hand) == (None, None)  # "made by hand" says no time
    hand.made = "x in 20 s (8 CPU s; load average 3.0 at the end)"
    assert seconds_per_run(hand) == (10.0, 4.0)  # per seed, of 2 seeds
    hand.made = "x at commit 701efce on 2026-12-21 in 63 s"  # wall time alone
    assert seconds_per_run(hand) == (31.5, None)


def test_the_band_is_the_median_and_quartiles_over_seeds_on_a_common_grid(hand):
    steps, median, q25, q75 = hand.band(points=3)
    # from the latest first evaluation (100) to the earliest last one (200)
    assert steps.tolist() == [100.0, 150.0, 200.0]
    # at 100 the seeds are 0 and 4 (quartiles of two values: 1, 2, 3); at 150 both are 5;
    # at 200 seed 0 is 10 and seed 1 is 4 + 4 * 100 / 200 = 6
    assert median.tolist() == [2.0, 5.0, 8.0]
    assert q25.tolist() == [1.0, 5.0, 7.0] and q75.tolist() == [3.0, 5.0, 9.0]


def test_the_results_page_draws_a_panel_and_prints_a_row_for_every_reference(
    tmp_path, monkeypatch, capsys
):
    import runpy
    from pathlib import Path

    monkeypatch.setenv("QLEARN_FIGURES", str(tmp_path))
    page = Path(__file__).resolve().parent.parent / "lessons" / "results.py"
    scope = runpy.run_path(str(page), run_name="__main__")
    out = capsys.readouterr().out
    assert (tmp_path / "results_bands.png").is_file()
    for agent, env in available():
        assert f"\n{agent} {env}  " in out, f"no table row for {agent} {env}:\n{out}"
        assert (agent, env) in scope["ANCHORS"], f"no anchor for {agent} {env}"
    visible = [ax for ax in scope["fig"].axes if ax.get_visible()]
    assert len(visible) == len(available())
    assert all(any(line.get_linestyle() == "--" for line in ax.lines) for ax in visible)


def test_each_panel_draws_the_band_between_the_quartiles_and_the_median_inside_it(hand):
    from qlearn.drawing.results import draw_bands

    ax = draw_bands([hand], {("tabular", "Hand-v0"): (7.5, "anchor 7.5")}).axes[0]
    # worked above: q25 runs from 1 (at step 100) and q75 up to 9 (at 200), the median 2 to 8
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    assert (band.min(), band.max()) == pytest.approx((1.0, 9.0))
    lines = {line.get_label(): line.get_ydata() for line in ax.lines}
    assert (min(lines["median of 2 seeds"]), max(lines["median of 2 seeds"])) == (2.0, 8.0)
    assert list(lines["anchor 7.5"]) == [7.5, 7.5]


def test_a_seeds_final_score_is_its_last_evaluation_not_its_best(tmp_path):
    from qlearn.drawing.results import finals, table

    (tmp_path / "tabular-Fall-v0.csv").write_text(  # seed 0 peaks at 9, then falls to 2
        "# by hand\nseed,step,mean,std,episodes\n"
        "0,100,9,0,5\n0,200,2,0,5\n1,100,1,0,5\n1,200,3,0,5\n"
    )
    fall = reference("Fall-v0", "tabular", tmp_path)
    assert finals(fall).tolist() == [2.0, 3.0]
    row = table([fall], {}).splitlines()[1].split()
    assert row[:2] == ["tabular", "Fall-v0"] and row[-1] == "-"  # no anchor: a dash


def test_the_seconds_column_is_cpu_per_seed_else_wall_per_seed_else_a_dash(hand):
    from qlearn.drawing.results import table

    def cell(made):
        hand.made = made
        return table([hand], {}).splitlines()[1].split()[-3:-1]

    # 2 seeds: 20 s of wall and 8 of CPU are 10 and 4 a run; CPU wins where both are told
    assert cell("x in 20 s (8 CPU s; load average 3.0 at the end)") == ["4.0", "CPU"]
    assert cell("x at commit 701efce on 2026-12-21 in 64 s") == ["32", "wall"]
    hand.made = "made by hand"  # no time at all: a dash, not a made-up 0
    row = table([hand], {}).splitlines()[1].split()
    assert row[-2:] == ["-", "-"]  # the seconds, then the missing anchor


# -- issue 33, fifth mutation pass: what test_references.py did not reach ------------------

THREE = (  # three evaluations a seed: the last one is not the second
    "# X-ray of a made-up run\nseed,step,mean,std,episodes\n"
    "0,100,0,0,5\n0,200,10,0,5\n0,300,20,0,5\n1,100,4,0,5\n1,200,6,0,5\n1,400,8,0,5\n"
)


@pytest.fixture
def three(tmp_path):
    (tmp_path / "tabular-Three-v0.csv").write_text(THREE)
    return reference("Three-v0", "tabular", tmp_path)


def test_a_seeds_curve_holds_up_to_and_at_its_last_evaluation(hand, three):
    assert hand.at(200).tolist() == [10.0, 6.0]  # seed 1: 4 + 4 * 100 / 200
    assert three.at(250).tolist() == [15.0, 6.5]  # seed 1: 6 + 2 * 50 / 200
    assert three.at(300).tolist() == [20.0, 7.0] and three.at(400)[1] == 8.0
    assert three.made == "X-ray of a made-up run"  # only '#' and spaces are stripped


def test_the_band_ends_at_the_earliest_last_evaluation_on_100_points_by_default(three):
    steps, median, *_ = three.band()
    assert len(steps) == 100 and (steps[0], steps[-1]) == (100.0, 300.0)
    assert median[-1] == (20.0 + 7.0) / 2  # at 300: seed 0 at 20, seed 1 at 7


def test_a_damaged_reference_names_its_header_and_steps_must_rise_strictly(tmp_path):
    path = tmp_path / "tabular-Bad-v0.csv"
    path.write_text("# x\nseed,step\n0,1\n")
    with pytest.raises(ValueError) as e:
        reference("Bad-v0", "tabular", tmp_path)
    assert str(e.value) == (
        f"reference {path} is damaged (its header is ['seed', 'step'], not "
        "['seed', 'step', 'mean', 'std', 'episodes']); restore it from git"
    )
    path.write_text("# x\nseed,step,mean,std,episodes\n0,100,1,0,5\n0,100,2,0,5\n")
    with pytest.raises(ValueError, match="a seed's steps do not rise"):  # a repeated step
        reference("Bad-v0", "tabular", tmp_path)
    path.write_text("# x\nseed,step,mean,std,episodes\n0,1,1,0,5\n0,2,2,0,5\n")
    assert reference("Bad-v0", "tabular", tmp_path).steps[0].tolist() == [1.0, 2.0]


def test_two_stored_agents_are_named_in_the_refusal_with_the_first_as_the_example(tmp_path):
    for agent in ("linear", "dqn"):
        (tmp_path / f"{agent}-Hand-v0.csv").write_text(HAND)
    with pytest.raises(ValueError) as e:
        reference("Hand-v0", folder=tmp_path)
    assert (
        str(e.value) == "Hand-v0 has a reference for each of dqn, linear: name one (agent='dqn')"
    )


def test_available_reads_each_files_name_as_its_agent_and_env_id():
    found = available()
    for pair in [
        ("dqn+c51", "Acrobot-v1"),
        ("dqn", "CartPole-v1"),
        ("tabular", "qlearn/RobotArm-v0"),
    ]:
        assert pair in found, (pair, found)
    assert ("tabular", "FrozenLake8x8-v1") in found  # no 'qlearn_': left as it is
    assert all(references.path_of(env, agent).is_file() for agent, env in found)


def test_recipe_of_names_the_agent_or_its_head_and_none_for_rainbow():
    from qlearn.dqn import DQNConfig
    from qlearn.tabular import TabularConfig

    assert references.recipe_of("dqn", DQNConfig()) == "dqn"
    assert references.recipe_of("dqn", DQNConfig(distributional="c51")) == "dqn+c51"
    assert references.recipe_of("dqn", DQNConfig(rainbow=True, double=True)) is None
    assert references.recipe_of("tabular", TabularConfig()) == "tabular"  # no such fields


# -- issue 33, sixth mutation pass: the Results page's table and panels (drawing/results.py)

EIGHT = (  # 8 seeds, three evaluations each; the last ones 1, 1.5, 2, 3, 4, 7, 8, 9
    "# made by hand in 80 s (16.5 CPU s; load average 2.0 at the end)\n"
    "seed,step,mean,std,episodes\n"
    + "".join(
        f"{seed},{step},{mean},0,5\n"
        for seed, last in enumerate([3, 1, 4, 1.5, 7, 9, 2, 8])
        for step, mean in ((1000, 0), (2000, 10 + seed), (3000, last))
    )
)


@pytest.fixture
def eight(tmp_path):
    (tmp_path / "dqn-Eight-v0.csv").write_text(EIGHT)
    return reference("Eight-v0", "dqn", tmp_path)


def test_the_final_row_reads_each_seeds_last_of_three_evaluations_and_names_the_recipe(eight):
    from qlearn.drawing.results import final_row, finals
    from qlearn.statistics import summary

    assert finals(eight).tolist() == [3, 1, 4, 1.5, 7, 9, 2, 8]  # not the second, 10 + seed
    row = final_row(eight)
    # sorted 1, 1.5, 2, 3, 4, 7, 8, 9: the IQM drops two at each end, (2+3+4+7)/4 = 4;
    # the median is (3 + 4) / 2
    assert (row["iqm"], row["median"], row["min"], row["max"]) == (4.0, 3.5, 1.0, 9.0)
    assert (row["env"], row["agent"], row["seeds"], row["range"]) == ("Eight-v0", "dqn", 8, "0-7")
    assert (row["wall"], row["cpu"]) == (10.0, 2.0625)  # 80 s and 16.5 CPU s over 8 seeds
    # the page is the same at every build: the interval of the bootstrap seeded 0, which
    # resamples the seeds' scores in the file's order
    ci = summary([3, 1, 4, 1.5, 7, 9, 2, 8], seed=0)
    assert (row["ci_low"], row["ci_high"]) == (ci["ci_low"], ci["ci_high"])
    other = summary([3, 1, 4, 1.5, 7, 9, 2, 8], seed=1)
    assert (other["ci_low"], other["ci_high"]) != (ci["ci_low"], ci["ci_high"])  # it tells


def aligned(rows):
    """The table's layout, by its definition: every column as wide as its widest cell, two
    spaces between columns, nothing after the last character of a line."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


def test_the_table_is_its_header_then_a_row_a_recipe_with_its_anchor_or_a_dash(eight, hand):
    from qlearn.drawing.results import table
    from qlearn.statistics import summary

    ci = summary([3, 1, 4, 1.5, 7, 9, 2, 8], seed=0)
    interval = f"4 [{ci['ci_low']:.4g}, {ci['ci_high']:.4g}]"
    anchors = {("dqn", "Eight-v0"): (5.0, "RL-Zoo 5.0"), ("dqn", "Hand-v0"): (1.0, "wrong")}
    head = ("recipe", "seeds", "IQM [95% CI]", "median", "min", "max", "s/run", "anchor")
    rows = [
        head,
        ("dqn Eight-v0", "0-7", interval, "3.5", "1", "9", "2.1 CPU", "RL-Zoo 5.0"),
        # hand: seeds 0 and 1 end at 10 and 8; no time in its file, no anchor of its own
        ("tabular Hand-v0", "0-1", f"9 [{final_ci(hand)}]", "9", "8", "10", "-", "-"),
    ]
    assert table([eight, hand], anchors) == aligned(rows)


def final_ci(ref):
    from qlearn.statistics import summary

    s = summary([10.0, 8.0], seed=0)  # hand's finals
    return f"{s['ci_low']:.4g}, {s['ci_high']:.4g}"


def test_the_panels_are_three_a_row_each_the_same_size_the_spare_ones_hidden(eight, hand):
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    from qlearn.drawing.results import draw_bands

    for refs, columns, grid in (
        ([eight, hand, eight, hand], None, (2, 3)),  # by default three a row
        ([eight, hand, eight], 2, (2, 2)),
        ([hand], 1, (1, 1)),  # a single panel is still a grid of one
    ):
        fig = draw_bands(refs, {}) if columns is None else draw_bands(refs, {}, columns)
        assert len(fig.axes) == grid[0] * grid[1], (columns, len(fig.axes))
        assert [ax.get_visible() for ax in fig.axes] == [True] * len(refs) + [False] * (
            len(fig.axes) - len(refs)
        )
        width, height = fig.get_size_inches()
        sizes = (width / grid[1], height / grid[0])  # one panel's share of the figure
        if columns is None:
            first = sizes
        assert sizes == pytest.approx(first), (columns, sizes, first)
        assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)  # no overlaps


def test_each_panel_draws_every_seed_faint_and_grey_under_the_median_and_a_dashed_anchor(eight):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import to_rgba

    from qlearn.drawing.results import draw_bands

    ax = draw_bands([eight], {("dqn", "Eight-v0"): (5.0, "RL-Zoo 5.0")}).axes[0]
    seeds, (median, anchor) = ax.lines[:8], ax.lines[8:]
    for line, s, m in zip(seeds, eight.steps, eight.means):
        assert line.get_xdata().tolist() == s.tolist() and line.get_ydata().tolist() == m.tolist()
        r, g, b, _ = to_rgba(line.get_color())
        assert r == g == b and line.get_alpha() < 1, (line.get_color(), line.get_alpha())
        assert line.get_linewidth() < median.get_linewidth()
    steps, middle, q25, q75 = eight.band()
    assert median.get_xdata().tolist() == steps.tolist()
    assert median.get_ydata().tolist() == middle.tolist()
    (band,) = ax.collections
    assert to_rgba(band.get_facecolor()[0], 1) == to_rgba(median.get_color())  # its colour
    assert band.get_alpha() < 1  # translucent: the seeds show through
    assert list(anchor.get_ydata()) == [5.0, 5.0] and anchor.get_linestyle() == "--"
    assert to_rgba(anchor.get_color()) != to_rgba(median.get_color())
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "25th-75th percentile",
        "median of 8 seeds",
        "RL-Zoo 5.0",
    ]
    assert ax.get_title() == "dqn Eight-v0"
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("env steps", "greedy evaluation return")
    assert ax.xaxis.get_major_formatter()(2500.0, 0) == "2.5k"  # thousands of env steps
    FigureCanvasAgg(ax.figure).draw()  # the legend in the corner the rising curves leave free
    legend, box = ax.get_legend().get_window_extent(), ax.get_window_extent()
    assert legend.x0 > (box.x0 + box.x1) / 2 and legend.y1 < (box.y0 + box.y1) / 2
