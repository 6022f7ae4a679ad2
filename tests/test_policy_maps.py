"""qlearn/drawing/policy_maps.py: what a learner reads off a policy map (colours, legend, blanks),
read back from the figure object."""

import numpy as np

from qlearn.drawing.policy_maps import plot_policy_grid, plot_policy_heatmap


def test_binary_policy_map_has_a_two_colour_legend_not_a_colorbar():
    q = np.zeros((1, 1, 3, 2, 2))
    q[0, 0, 0, 0] = [1.0, 0.0]  # left
    q[0, 0, 1, 1] = [0.0, 2.0]  # right; the rest never updated
    fig = plot_policy_heatmap(q, xaxis=2, yaxis=3)
    assert len(fig.axes) == 1, "a colorbar would be a second axes"
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "left",
        "right",
        "never updated",
    ]
    shown = np.ma.filled(ax.images[0].get_array().astype(float), np.nan)  # (theta_dot, theta)
    assert shown[0, 0] == 0 and shown[1, 1] == 1, shown
    assert np.isnan(shown[0, 1]) and np.isnan(shown[1, 2]), shown  # left blank


def test_policy_grid_draws_the_greedy_arrow_in_each_cell_and_a_star_on_the_goal():
    q = np.zeros((3, 2, 4))
    q[..., 1] = 1.0  # "right" everywhere ...
    q[0, 1] = [0.0, 0.0, 2.0, 0.0]  # ... but "down" in cell (0, 1)
    fig = plot_policy_grid(q, arrows="^>v<", goals=[(2, 0)])
    labels = {(t.get_position()): t.get_text() for t in fig.axes[0].texts}
    assert labels[(0, 1)] == "v" and labels[(1, 0)] == ">" and labels[(2, 0)] == "\u2605"
    assert len(labels) == 6  # one mark per cell


# -- issue 33, sixth mutation pass: what test_policy_maps.py did not read back -------------


def test_policy_grid_defaults_to_the_robot_arms_arrows_over_max_q_with_y_upward():
    import matplotlib
    from matplotlib.figure import Figure
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    q = np.arange(3 * 2 * 4, dtype=float).reshape(3, 2, 4) % 7  # ties broken by the first
    fig = plot_policy_grid(q)
    ax, bar = fig.axes
    marks = {t.get_position(): t.get_text() for t in ax.texts}
    for x in range(3):
        for y in range(2):
            assert marks[(x, y)] == "^>v<"[int(np.argmax(q[x, y]))], (x, y)
    assert all(t.get_ha() == "center" and t.get_va() == "center" for t in ax.texts)
    image = ax.images[0]
    by_hand = [[max(q[x, y]) for x in range(3)] for y in range(2)]  # rows are y
    assert image.get_array().tolist() == by_hand and image.origin == "lower"
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x", "y")
    assert ax.get_title() == "Greedy policy and max_a Q"
    assert bar.get_ylabel() == "max_a Q(s, a)"  # the colorbar says what the colours are
    assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)
    with matplotlib.rc_context({"image.cmap": "gray"}):  # viridis, whatever the rc says
        mine = Figure().subplots()
        assert plot_policy_grid(q, ax=mine) is mine.figure
        assert mine.images[0].get_cmap().name == "viridis"


def _heatmap_q(n_x=3, n_y=2, actions=2, other=5):
    """A table (other, n_x, n_y, actions) whose middle bin of the first axis alone has
    preferences: action (x + 2 y) % actions at cell (x, y), and cell (0, 0) never updated."""
    q = np.zeros((other, n_x, n_y, actions))
    for x in range(n_x):
        for y in range(n_y):
            q[other // 2, x, y, (x + 2 * y) % actions] = 1.0 + x + y
    q[other // 2, 0, 0] = 0.0
    return q


def test_a_heatmap_reads_the_middle_bin_of_the_other_axes_whichever_axis_is_x():
    from matplotlib.figure import Figure

    q = _heatmap_q()
    for xaxis, yaxis in ((1, 2), (2, 1)):
        ax = Figure().subplots()
        assert plot_policy_heatmap(q, xaxis, yaxis, ax=ax) is ax.figure
        shown = np.ma.filled(ax.images[0].get_array().astype(float), np.nan)  # (rows: y)
        n_x, n_y = q.shape[xaxis], q.shape[yaxis]
        assert shown.shape == (n_y, n_x), (xaxis, shown.shape)
        for i in range(n_x):
            for j in range(n_y):
                x, y = (i, j) if xaxis == 1 else (j, i)
                expected = np.nan if (x, y) == (0, 0) else (x + 2 * y) % 2
                assert shown[j, i] == expected or np.isnan(shown[j, i]) and np.isnan(expected)
        assert list(ax.get_xticks()) == list(range(n_x))
        assert list(ax.get_yticks()) == list(range(n_y))
        assert ax.images[0].origin == "lower"


def test_the_heatmaps_legend_gives_each_action_the_colour_its_cells_are_drawn_in():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import to_rgba

    for names in (("left", "right"), ("-1", "0", "+1"), ("a", "b", "c", "d")):
        q = _heatmap_q(n_x=4, n_y=3, actions=len(names))
        fig = plot_policy_heatmap(q, 1, 2, labels=("p", "v"), action_names=names)
        ax = fig.axes[0]
        image, legend = ax.images[0], ax.get_legend()
        patches = legend.get_patches()
        assert [t.get_text() for t in legend.get_texts()] == [*names, "never updated"]
        for a, patch in enumerate(patches[:-1]):  # the colour action a is drawn in
            drawn = image.to_rgba(np.array([[float(a)]]))[0, 0]
            assert tuple(drawn) == to_rgba(patch.get_facecolor()), (names, a)
        assert len({to_rgba(p.get_facecolor()) for p in patches[:-1]}) == len(names)
        blank = image.to_rgba(np.ma.masked_invalid(np.array([[np.nan]])))[0, 0]
        assert tuple(blank) == to_rgba(patches[-1].get_facecolor()) == to_rgba("white")
        assert legend.get_title().get_text() == "greedy action" and not legend.get_frame_on()
        assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_title()) == ("p", "v", "Greedy action")
    FigureCanvasAgg(fig).draw()  # the legend beside the map, level with its top
    box, where = ax.get_window_extent(), legend.get_window_extent()
    assert box.x1 <= where.x0 <= box.x1 + 0.1 * box.width
    assert abs(where.y1 - box.y1) < 0.05 * box.height


def test_a_heatmap_names_its_axes_theta_and_theta_dot_by_default():
    ax = plot_policy_heatmap(_heatmap_q(), 1, 2).axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("theta bin", "theta_dot bin")


def test_a_map_where_few_actions_are_chosen_still_draws_each_in_its_legend_colour():
    from matplotlib.colors import to_rgba
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    for most, one in ((2, 1), (0, 1)):  # the first or the last colour appears nowhere
        q = np.zeros((1, 2, 2, 3))
        q[0, :, :, most] = 1.0  # every cell chooses action `most` ...
        q[0, 1, 1] = 0.0
        q[0, 1, 1, one] = 2.0  # ... but one, which chooses `one`
        fig = plot_policy_heatmap(q, 1, 2, action_names=("a", "b", "c"))
        ax = fig.axes[0]
        image, patches = ax.images[0], ax.get_legend().get_patches()
        for row, col, a in ((0, 0, most), (1, 1, one)):  # (y, x) of the image, the action
            drawn = image.to_rgba(image.get_array())[row, col]
            assert tuple(drawn) == to_rgba(patches[a].get_facecolor()), (most, row, col, a)
        assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)
