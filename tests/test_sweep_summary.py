"""qlearn/cli/sweep_summary.py: a sweep's table (median, quartiles, IQR over seeds) against
quartiles worked by hand, read from hand-made run folders."""

import csv
from types import SimpleNamespace

import numpy as np
import pytest

from qlearn.cli import flags, run_folder, sweep, sweep_summary
from qlearn.dqn import DQNConfig
from qlearn.drawing import plots
from qlearn.harness.config import to_dict

TINY = {"steps": 300, "learning_starts": 100, "eval_episodes": 2, "hidden": [8]}


def write_run(cell, metrics):
    """A hand-made finished run folder: config.json and metrics.json."""
    cell.out.mkdir(parents=True, exist_ok=True)
    run_folder.write_json(cell.out / "config.json", {"agent": "dqn", **to_dict(cell.config)})
    run_folder.write_json(cell.out / "metrics.json", metrics)


def test_summary_statistics_against_hand_worked_quartiles(tmp_path):
    # 5 scores 1, 2, 3, 4, 10: quartiles at positions 1, 2, 3 of the sorted list (linear
    # interpolation, positions (n - 1) * q): q25 = 2, median = 3, q75 = 4, IQR = 2.
    # 4 scores 0, 10, 20, 40: positions 0.75, 1.5, 2.25: q25 = 7.5, median 15, q75 = 25.
    grid = flags.parse_grid(DQNConfig, ["n_step=1,2"])
    cells = sweep.plan("dqn", dict(TINY), grid, [0, 1, 2, 3, 4], tmp_path)
    scores = {1: [4, 1, 10, 3, 2], 2: [0, 40, 10, 20, None]}
    for cell in cells:
        score = scores[cell.config.n_step][cell.seed]
        if score is not None:
            write_run(cell, {"eval_mean_return": score, "wall_seconds": cell.seed + 1.0})
    errors = {
        i: "bad setting" for i, c in enumerate(cells) if c.config.n_step == 2 and c.seed == 4
    }
    table = sweep_summary.summarize(cells, errors)
    want = [
        ("n_step=1", 5, 3.0, 2.0, 4.0, 2.0, 1.0, 10.0, 3.0),
        ("n_step=2", 4, 15.0, 7.5, 25.0, 17.5, 0.0, 40.0, 2.5),
    ]
    for row, (setting, n, med, q25, q75, iqr, lo, hi, wall) in zip(table, want, strict=True):
        mine = tuple(
            row[k]
            for k in (
                "setting",
                "finished",
                "median",
                "q25",
                "q75",
                "iqr",
                "min",
                "max",
                "wall_median",
            )
        )
        assert mine == (setting, n, med, q25, q75, iqr, lo, hi, wall), (mine, "reference:", want)
    # the IQM cuts 5 // 4 = 1 and 4 // 4 = 1 score at each end: (2 + 3 + 4) / 3 and (10 + 20) / 2
    assert [row["iqm"] for row in table] == [3.0, 15.0], table
    for row in table:
        assert row["min"] <= row["iqm_low"] <= row["iqm"] <= row["iqm_high"] <= row["max"], row
    assert table[1]["failed"] == ["seed 4: bad setting"]
    text = sweep_summary.write_summary(tmp_path, table)
    assert "| max | training s (median) |" in text  # what sweep's progress lines are not
    low, high = table[1]["iqm_low"], table[1]["iqm_high"]
    assert (
        f"| n_step=2 | 4/5 | 15.00 [{low:.2f}, {high:.2f}] | 15.00 | 17.50 (7.50..25.00) | "
        "0.00 | 40.00 | 2.5 |"
    ) in text
    assert "n_step=2 seed 4: bad setting" in (tmp_path / "summary.md").read_text()
    with open(tmp_path / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["median"]) for r in rows] == [3.0, 15.0], rows


def test_the_curves_are_the_median_over_seeds_with_a_band_from_lowest_to_highest(tmp_path):
    from types import SimpleNamespace

    # Two seeds, three 10-step episodes each; with window=1 the curve is the returns
    # themselves, at env steps 10, 20, 30: seed A 1, 2, 3 and seed B 3, 4, 5.
    cells = []
    for seed, returns in ((0, [1.0, 2.0, 3.0]), (1, [3.0, 4.0, 5.0])):
        out = tmp_path / f"seed{seed}"
        out.mkdir()
        run_folder.write_returns_csv(out / "returns.csv", returns, [10, 10, 10])
        cells.append(SimpleNamespace(setting="lr=1e-3", out=out))
    cells.append(SimpleNamespace(setting="lr=1e-3", out=tmp_path / "never-ran"))  # no file
    ax = sweep_summary.plot_sweep(cells, window=1, points=4).axes[0]  # x = 0, 10, 20, 30
    (line,) = ax.get_lines()
    np.testing.assert_allclose(line.get_xdata(), [10, 20, 30])
    np.testing.assert_allclose(line.get_ydata(), [2, 3, 4])  # the median of A and B
    (band,) = ax.collections
    ys = band.get_paths()[0].vertices[:, 1]
    assert (ys.min(), ys.max()) == (1.0, 5.0)  # seed A's lowest, seed B's highest
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["lr=1e-3: median of 2 seeds", "lowest to highest seed"], labels
    assert ax.get_xlabel() == "env steps" and ax.get_ylabel() == "return (1-episode mean)"
    one = sweep_summary.plot_sweep(cells[:1], window=1).axes[0]
    assert one.get_lines()[0].get_label() == "lr=1e-3: 1 seed"  # not "median of 1 seeds"


def test_a_one_env_sweeps_curves_show_what_good_is_there(tmp_path):
    # RobotArm from (0, 0) to (5, 5): the optimum is -32.39 (tests/test_plots.py works it
    # out by hand); a sweep over two envs draws no line (whose would it be?).
    from qlearn.tabular import TabularConfig

    def cells(setting, grid):
        return sweep.plan("tabular", setting, flags.parse_grid(TabularConfig, grid), [0], tmp_path)

    def reference(cells):
        return plots.common_reference([(c.config.env, c.config.env_kwargs) for c in cells])

    one = cells({"env": "qlearn/RobotArm-v0", "episodes": 5}, ["alpha=0.1,0.5"])
    ((y, label),) = reference(one)
    assert y == pytest.approx(-32.387, abs=1e-3) and "optimal policy" in label
    ax = sweep_summary.plot_sweep(one, reference=[(y, label)]).axes[0]
    assert [(line.get_ydata()[0], line.get_label()) for line in ax.get_lines()] == [(y, label)]
    assert reference(cells({"env": "CartPole-v1"}, ["gamma=0.9"])) == [
        (500.0, "maximum (500 steps)"),
        (475.0, "solved (475)"),
    ]
    two = cells({"episodes": 5}, ["env=qlearn/RobotArm-v0,FrozenLake-v1"])
    assert reference(two) is None


def test_summary_columns_equal_numpys_median_percentiles_and_extremes_on_skewed_seeds(tmp_path):
    # skewed scores and wall times, so that a mean is never mistaken for a median
    grid = flags.parse_grid(DQNConfig, ["n_step=1,3"])
    cells = sweep.plan("dqn", dict(TINY), grid, list(range(7)), tmp_path)
    rng = np.random.default_rng(0)
    given = {}
    for cell in cells:
        score, wall = float(rng.exponential(50.0)), float(rng.exponential(10.0) ** 2)
        given.setdefault(cell.setting, []).append((score, wall))
        write_run(cell, {"eval_mean_return": score, "wall_seconds": wall})
    for row in sweep_summary.summarize(cells):
        scores, walls = np.array(given[row["setting"]]).T
        q25, q50, q75 = np.percentile(scores, [25, 50, 75])
        assert abs(np.mean(scores) - q50) > 1 and abs(np.mean(walls) - np.median(walls)) > 1
        assert row["median"] == q50 and row["q25"] == q25 and row["q75"] == q75, row
        assert row["iqr"] == q75 - q25
        assert (row["min"], row["max"]) == (scores.min(), scores.max())
        assert row["wall_median"] == np.median(walls), (row["wall_median"], walls)


def test_the_curve_of_three_seeds_is_their_median_not_their_mean(tmp_path):
    from types import SimpleNamespace

    cells = []
    for seed, level in enumerate((1.0, 2.0, 30.0)):  # median 2, mean 11
        out = tmp_path / f"seed{seed}"
        out.mkdir()
        run_folder.write_returns_csv(out / "returns.csv", [level] * 3, [10, 10, 10])
        cells.append(SimpleNamespace(setting="lr=1e-3", out=out))
    (line,) = sweep_summary.plot_sweep(cells, window=1, points=4).axes[0].get_lines()
    np.testing.assert_allclose(line.get_ydata(), [2.0, 2.0, 2.0])


def hand_made_sweep(tmp_path, walls=True):
    """Setting A: seeds scoring 1 and 2 (whole numbers, as metrics.json may hold them),
    trained 3 and 5 s; setting B: two seeds that failed; setting C: one seed scoring 7
    whose metrics.json has no wall_seconds."""
    cells = [
        SimpleNamespace(setting=s, seed=seed, out=tmp_path / s / f"seed{seed}")
        for s, seeds in (("A", 2), ("B", 2), ("C", 1))
        for seed in range(seeds)
    ]
    for cell, metrics in zip(
        cells,
        [
            {"eval_mean_return": 1, "wall_seconds": 3.0},
            {"eval_mean_return": 2, "wall_seconds": 5.0},
            None,
            None,
            {"eval_mean_return": 7},
        ],
        strict=True,
    ):
        cell.out.mkdir(parents=True)
        if metrics is not None:
            run_folder.write_json(cell.out / "metrics.json", metrics)
    return cells, {2: "boom", 3: "bang"}


def test_summary_csv_and_md_are_the_documented_columns_worked_by_hand(tmp_path):
    # A: IQM of two scores cuts none (2 // 4 = 0): their mean 1.5; a resample's IQM is
    # 1, 1.5 or 2, so the 95% interval is [1, 2]; quartiles 1.25, 1.5, 1.75 (positions
    # 0.25, 0.5, 0.75). B: nothing finished: NaN everywhere. C: one score is every statistic
    # but its training time, which its metrics.json does not give.
    cells, errors = hand_made_sweep(tmp_path)
    text = sweep_summary.write_summary(tmp_path, sweep_summary.summarize(cells, errors))
    assert (tmp_path / "summary.csv").read_bytes().decode() == (  # "\n", not csv's "\r\n"
        "setting,seeds,finished,iqm,iqm_low,iqm_high,median,q25,q75,iqr,min,max,wall_median,"
        "failed\n"
        "A,2,2,1.5,1.0,2.0,1.5,1.25,1.75,0.5,1.0,2.0,4.0,\n"
        "B,2,0,nan,nan,nan,nan,nan,nan,nan,nan,nan,nan,seed 0: boom; seed 1: bang\n"
        "C,1,1,7.0,7.0,7.0,7.0,7.0,7.0,0.0,7.0,7.0,nan,\n"
    )
    assert (
        text
        == (tmp_path / "summary.md").read_text()
        == (
            "| setting | seeds done | IQM [95% CI] | median | IQR (q25..q75) | min | max "
            "| training s (median) |\n"
            "| --- | --- | --- | --- | --- | --- | --- | --- |\n"
            "| A | 2/2 | 1.50 [1.00, 2.00] | 1.50 | 0.50 (1.25..1.75) | 1.00 | 2.00 | 4.0 |\n"
            "| B | 0/2 | nan [nan, nan] | nan | nan (nan..nan) | nan | nan | nan |\n"
            "| C | 1/1 | 7.00 [7.00, 7.00] | 7.00 | 0.00 (7.00..7.00) | 7.00 | 7.00 | nan |\n"
            "\n"
            "Failed:\n"
            "- B seed 0: boom\n"
            "- B seed 1: bang\n"
        )
    )
    # a sweep under way: no errors known yet, so nothing is said to have failed
    table = sweep_summary.summarize(cells)
    assert [row["failed"] for row in table] == [[], [], []]
    assert sweep_summary.write_summary(tmp_path, table).endswith("| 7.00 | 7.00 | nan |\n")


def test_the_interval_is_the_same_each_time_the_summary_is_redone(tmp_path):
    grid = flags.parse_grid(DQNConfig, ["n_step=1"])
    cells = sweep.plan("dqn", dict(TINY), grid, list(range(7)), tmp_path)
    for cell, score in zip(cells, np.random.default_rng(1).exponential(50.0, 7), strict=True):
        write_run(cell, {"eval_mean_return": float(score)})
    first, again = (sweep_summary.summarize(cells)[0] for _ in range(2))
    assert first["iqm_low"] < first["iqm_high"]  # a continuous spread: no two draws tie
    assert (first["iqm_low"], first["iqm_high"]) == (again["iqm_low"], again["iqm_high"])


def returns_cells(tmp_path, curves):
    """One cell per ``(setting, returns)``, each episode 1 env step long."""
    cells = []
    for i, (setting, returns) in enumerate(curves):
        out = tmp_path / f"run{i}"
        out.mkdir()
        run_folder.write_returns_csv(out / "returns.csv", returns, [1] * len(returns))
        cells.append(SimpleNamespace(setting=setting, out=out))
    return cells


def test_a_missing_or_damaged_returns_csv_leaves_out_that_curve_alone(tmp_path, capsys):
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "returns.csv").write_text("not,a,returns file\n")
    cells = [
        SimpleNamespace(setting="x", out=damaged),
        SimpleNamespace(setting="x", out=tmp_path / "never-ran"),
        *returns_cells(tmp_path, [("x", [1.0, 1.0]), ("x", [3.0, 3.0])]),
    ]
    (line,) = sweep_summary.plot_sweep(cells, window=1, points=3).axes[0].get_lines()
    np.testing.assert_allclose(line.get_ydata(), [2.0, 2.0])  # the median of the two left
    assert line.get_label() == "x: median of 2 seeds"
    err = capsys.readouterr().err
    assert err.startswith(f"note: {damaged / 'returns.csv'} is not a returns.csv")
    assert err.endswith("; its curve is left out of curves.png\n") and err.count("\n") == 1


def test_by_default_the_curve_is_a_20_episode_mean_at_200_evenly_spaced_steps(tmp_path):
    # 30 one-step episodes: x = 30 k / 199 for k = 0..199, drawn from the first episode's
    # end (x >= 1, k >= 7): 193 points. At x = 30 the 20-episode mean of 0..29 is 19.5.
    cells = returns_cells(tmp_path, [("x", list(map(float, range(30))))])
    ax = sweep_summary.plot_sweep(cells).axes[0]
    (line,) = ax.get_lines()
    assert len(line.get_xdata()) == 193 and line.get_xdata()[-1] == 30.0
    assert line.get_ydata()[-1] == 19.5 and ax.get_ylabel() == "return (20-episode mean)"


def test_each_settings_band_is_its_lines_colour_translucent_and_labelled_once(tmp_path):
    from matplotlib.colors import to_rgb
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    ax.plot([0, 1], [0, 0])  # a line already there: the sweep's first curve is the next colour
    curves = [("a", [1.0, 2.0]), ("a", [3.0, 4.0]), ("b", [0.0, 1.0]), ("b", [2.0, 5.0])]
    fig = sweep_summary.plot_sweep(returns_cells(tmp_path, curves), window=1, ax=ax)
    assert fig is ax.figure
    lines, bands = ax.get_lines()[1:], ax.collections
    assert len(lines) == len(bands) == 2
    for line, band in zip(lines, bands, strict=True):
        assert to_rgb(band.get_facecolor()[0]) == to_rgb(line.get_color())
        assert 0 < band.get_alpha() < 1  # the median shows through
    assert to_rgb(lines[0].get_color()) != to_rgb(lines[1].get_color())
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels.count("lowest to highest seed") == 1 and len(labels) == 3, labels
    grid = ax.xaxis.get_gridlines()[0]
    assert grid.get_visible() and grid.get_alpha() < 1  # a faint grid


def test_report_writes_the_tables_and_a_700_by_480_png_whatever_the_users_rc(
    tmp_path, monkeypatch
):
    import matplotlib
    from matplotlib.image import imread

    cells, errors = hand_made_sweep(tmp_path)
    for cell in cells:  # a one-env sweep: its optimum is drawn
        cell.config = SimpleNamespace(env="qlearn/RobotArm-v0", env_kwargs={})
        run_folder.write_returns_csv(cell.out / "returns.csv", [-40.0, -35.0, -33.0], [5] * 3)
    figures = []

    def kept(*args, **kwargs):
        figures.append(plot_sweep(*args, **kwargs))
        return figures[-1]

    plot_sweep = sweep_summary.plot_sweep
    monkeypatch.setattr(sweep_summary, "plot_sweep", kept)
    out = tmp_path / "sw"
    out.mkdir()
    with matplotlib.rc_context({"savefig.format": "svg", "savefig.dpi": 50}):
        text = sweep_summary.report(out, cells, errors, window=2, title="tabular on RobotArm")
    assert text == (out / "summary.md").read_text() and "- B seed 1: bang" in text
    assert "seed 0: boom; seed 1: bang" in (out / "summary.csv").read_text()
    assert imread(out / "curves.png").shape[:2] == (480, 700)  # 7 x 4.8 in at 100 dpi
    ax = figures[0].axes[0]
    assert ax.get_title() == "tabular on RobotArm" and ax.get_ylabel() == "return (2-episode mean)"
    assert len(ax.collections) == 3 and any("optimal" in ln.get_label() for ln in ax.get_lines())
    sweep_summary.report(out, cells[:2])
    assert figures[1].axes[0].get_title() == ""  # no title unless one is given
    assert figures[1].axes[0].get_ylabel() == "return (20-episode mean)"


def test_the_legend_below_the_curves_stays_inside_the_picture(tmp_path):
    curves = [(f"a setting with a long name {i}", [1.0, 2.0]) for i in range(4)]
    fig = sweep_summary.plot_sweep(returns_cells(tmp_path, curves), window=1)
    fig.draw_without_rendering()  # lays it out (constrained layout)
    box, legend = fig.bbox, fig.axes[0].get_legend().get_window_extent()
    assert box.x0 <= legend.x0 and legend.x1 <= box.x1 and box.y0 <= legend.y0, (box, legend)
