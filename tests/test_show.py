"""How a lesson shows what it drew (qlearn.teaching's show, describe, show_animation,
show_page): where the file goes, what a script's reader is told, when a window opens, and
the words a reader who cannot see the figure gets. test_teaching.py has the notebook side."""

import io
import re
import sys
import types
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from qlearn import teaching


@pytest.fixture
def in_a_script(monkeypatch, tmp_path):
    monkeypatch.setattr(teaching, "_in_jupyter_kernel", lambda: False)
    monkeypatch.setenv("QLEARN_FIGURES", str(tmp_path))
    return tmp_path


@pytest.mark.parametrize(
    "value, fast", [(None, False), ("1", True), ("0", False), ("true", False), ("", False)]
)
def test_fast_mode_is_qlearn_fast_set_to_1_and_nothing_else(monkeypatch, value, fast):
    if value is None:
        monkeypatch.delenv("QLEARN_FAST", raising=False)
    else:
        monkeypatch.setenv("QLEARN_FAST", value)
    assert teaching.fast_mode() is fast


def test_figures_go_to_runs_figures_by_default_made_with_its_parents(monkeypatch, tmp_path):
    monkeypatch.delenv("QLEARN_FIGURES", raising=False)
    monkeypatch.chdir(tmp_path)
    assert teaching.figure_dir() == Path("runs/figures")
    assert (tmp_path / "runs" / "figures").is_dir()


def test_qlearn_figures_names_the_folder_and_every_missing_parent_is_made(monkeypatch, tmp_path):
    monkeypatch.setenv("QLEARN_FIGURES", str(tmp_path / "a" / "b"))
    assert teaching.figure_dir() == tmp_path / "a" / "b" and (tmp_path / "a" / "b").is_dir()


def test_a_figure_is_saved_at_100_dpi_cropped_to_its_drawing_with_a_tenth_inch_pad(
    in_a_script, capsys
):
    # 4 x 2 inches of image at the file's 100 dpi, plus matplotlib's 0.1-inch pad on each
    # side of the tight box: 420 x 220 pixels. The figure's own 50 dpi must not be used.
    fig = plt.figure(figsize=(4, 2), dpi=50)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(np.zeros((2, 4)))
    ax.set_axis_off()
    other = plt.figure()  # the current figure now: show closes fig, not whichever is current
    teaching.show(fig, "f.png", alt="a black box")
    assert plt.fignum_exists(other.number)
    plt.close(other)
    assert Image.open(in_a_script / "f.png").size == (420, 220)
    assert capsys.readouterr().out == f"figure saved to {in_a_script / 'f.png'}\n"
    assert not plt.fignum_exists(fig.number)  # closed: a script draws no window here


@pytest.mark.parametrize("backend", ["Agg", "pdf", "SVG", "ps", "cairo", "template"])
def test_a_file_only_backend_opens_no_window_and_closes_the_figure(
    in_a_script, monkeypatch, backend
):
    shown = []
    monkeypatch.setattr(matplotlib, "get_backend", lambda: backend)
    monkeypatch.setattr(plt, "show", lambda *a, **k: shown.append(a))
    fig = plt.figure()
    teaching.show(fig, "f.png", alt="x")
    assert shown == [] and not plt.fignum_exists(fig.number)


def test_a_window_backend_shows_the_figure(in_a_script, monkeypatch):
    shown = []
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "TkAgg")
    monkeypatch.setattr(plt, "show", lambda *a, **k: shown.append(a))
    fig = plt.figure()
    teaching.show(fig, "f.png", alt="x")
    assert shown == [()] and plt.fignum_exists(fig.number)  # the window's to close
    plt.close(fig)


def test_in_a_notebook_the_figure_is_closed_once_shown(tmp_path, monkeypatch):
    display = pytest.importorskip("IPython.display")
    calls = []
    monkeypatch.setenv("QLEARN_FIGURES", str(tmp_path))
    monkeypatch.setattr(teaching, "_in_jupyter_kernel", lambda: True)
    monkeypatch.setattr(display, "display", lambda obj, **kwargs: calls.append(kwargs))
    fig = plt.figure()
    other = plt.figure()
    teaching.show(fig, "f.png", alt="x")
    assert not plt.fignum_exists(fig.number) and plt.fignum_exists(other.number)
    plt.close(other)
    assert calls == [{"raw": True}]  # a mime bundle, shown as is: not the dict's repr


def described(build, **subplots):
    fig, ax = plt.subplots(**subplots)
    build(fig, ax)
    try:
        return teaching.describe(fig)
    finally:
        plt.close(fig)


def test_describe_names_the_figures_title_first():
    assert described(lambda f, ax: f.suptitle("Q*")) == '"Q*". A plot.'


def test_describe_leaves_a_colorbar_out_of_the_panels():
    def heat(fig, ax):
        fig.colorbar(ax.imshow([[0, 1]]))

    assert described(heat) == "A heat map."


@pytest.mark.parametrize(
    "draw, kind",
    [
        (lambda ax: ax.pcolormesh([[0, 1], [1, 0]]), "A heat map"),
        (lambda ax: (ax.plot([0, 1]), ax.fill_between([0, 1], 0, 1)), "A plot"),
        (lambda ax: ax.plot([0, 1]), "A plot"),
        (lambda ax: None, "A plot"),
    ],
    ids=["mesh", "line-with-band", "line", "empty"],
)
def test_describe_calls_an_image_or_a_mesh_without_lines_a_heat_map(draw, kind):
    assert described(lambda f, ax: draw(ax)) == kind + "."


def test_describe_words_each_axis_log_scale_and_legend_of_one_panel():
    def curve(fig, ax):
        ax.plot([1, 2], label="Q-learning")
        ax.plot([1, 3], label="SARSA")
        ax.set(xlabel="episode", ylabel="return", yscale="log")
        ax.legend()

    assert described(curve) == (
        "A plot: return (log scale) against episode; lines: Q-learning, SARSA."
    )


def test_describe_with_one_axis_label_says_what_it_is_over():
    assert described(lambda f, ax: ax.set(ylabel="return")) == "A plot: return."
    assert described(lambda f, ax: ax.set(xlabel="step")) == "A plot: over step."
    assert described(lambda f, ax: ax.set(title="V")) == 'A plot, "V".'


def test_describe_numbers_the_panels_only_when_there_are_several():
    two = described(lambda f, axes: axes[1].set(title="right"), ncols=2)
    assert two == 'Panel 1 of 2, a plot. Panel 2 of 2, a plot, "right".'


def test_a_figure_with_nothing_in_it_is_a_figure():
    fig = plt.figure()
    assert teaching.describe(fig) == "A figure."
    plt.close(fig)


def test_a_script_is_told_where_the_animation_and_the_page_went(in_a_script, capsys):
    teaching.show_animation(in_a_script / "a.gif")
    teaching.show_page("<p>γ ← 0.99</p>", "p.html")
    assert capsys.readouterr().out == (
        f"animation saved to {in_a_script / 'a.gif'}\n"
        f"page saved to {in_a_script / 'p.html'}: open it in a browser (it needs no network)\n"
    )
    assert (in_a_script / "p.html").read_bytes() == "<p>γ ← 0.99</p>".encode()


def test_the_page_file_is_utf8_whatever_the_locale(in_a_script, monkeypatch):
    # as on a Latin-1 locale: what open() would pick when no encoding is given
    monkeypatch.setattr(io, "text_encoding", lambda encoding, *a: encoding or "latin-1")
    teaching.show_page("<p>γ ← 0.99</p>", "p.html")
    assert (in_a_script / "p.html").read_bytes() == "<p>γ ← 0.99</p>".encode()


def test_in_a_notebook_the_page_is_960_pixels_high_unless_told(tmp_path, monkeypatch):
    display = pytest.importorskip("IPython.display")
    shown = []
    monkeypatch.setenv("QLEARN_FIGURES", str(tmp_path))
    monkeypatch.setattr(teaching, "_in_jupyter_kernel", lambda: True)
    monkeypatch.setattr(display, "display", shown.append)
    teaching.show_page("<p></p>", "p.html")
    teaching.show_page("<p></p>", "q.html", height=300)
    heights = [re.search(r"height: (\d+)px", obj.data).group(1) for obj in shown]
    assert heights == ["960", "300"]


def fake_ipython(monkeypatch, shell):
    module = types.ModuleType("IPython")
    module.get_ipython = lambda: shell
    monkeypatch.setitem(sys.modules, "IPython", module)


def test_pytest_itself_is_no_jupyter_kernel():
    assert teaching._in_jupyter_kernel() is False  # pytest is no kernel


@pytest.mark.parametrize(
    "shell, kernel",
    [
        (None, False),  # IPython imported, no shell running
        (types.SimpleNamespace(), False),  # a terminal IPython: no kernel
        (types.SimpleNamespace(kernel=object()), True),
    ],
    ids=["no-shell", "terminal", "kernel"],
)
def test_only_a_shell_with_a_kernel_is_a_notebook(monkeypatch, shell, kernel):
    fake_ipython(monkeypatch, shell)
    assert teaching._in_jupyter_kernel() is kernel


def test_without_ipython_imported_there_is_no_kernel(monkeypatch):
    monkeypatch.delitem(sys.modules, "IPython", raising=False)
    assert teaching._in_jupyter_kernel() is False
