"""qlearn.tuning's one function: Optuna is the [tune] extra, so its absence is one line
naming the extra, and its presence gives the module itself."""

import sys

import pytest

from qlearn.tuning import need_optuna


def test_without_optuna_the_one_line_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "optuna", None)  # what `import optuna` sees when absent
    with pytest.raises(ValueError) as refused:
        need_optuna()
    assert (
        str(refused.value) == 'tune needs Optuna: pip install -e ".[tune]" (or pip install optuna)'
    )
    assert refused.value.__cause__ is None and refused.value.__suppress_context__


def test_with_optuna_installed_it_is_optuna_itself():
    optuna = pytest.importorskip("optuna")
    assert need_optuna() is optuna
