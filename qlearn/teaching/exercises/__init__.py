"""The behaviour each "write it yourself" exercise must have, as plain check functions.

A check takes the learner's objects by name (``td_target=...``, ``Adam=...``), uses them
only through their documented interface (the call signature, ``params``/``grads``,
``step(grads)``, ...) and raises ``AssertionError`` with mine-vs-reference when they are
wrong. A hint names the mistake that was made: each check runs on inputs where the common
wrong answers compute distinct values, and :func:`expect_close` says which one a wrong
answer equals (``mistakes``); when none does, it says where the answer differs (``rows``)
rather than guessing a cause. They ship inside the package, so ``python -m qlearn check``
works from any folder and without the repository's tests; ``tests/test_teaching.py`` runs
every check on the library's own code, on a template and on planted mistakes.
"""

import numpy as np


def _close(a, b, rtol, atol):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=rtol, atol=atol, equal_nan=True))


def which_mistake(mine, mistakes, rtol=1e-6, atol=1e-9):
    """The hint of the first ``(hint, what that mistake computes)`` that ``mine`` equals,
    or None."""
    for hint, value in mistakes:
        try:
            if _close(mine, value, rtol, atol):
                return hint
        except (TypeError, ValueError):  # a value that is no array of numbers
            continue
    return None


def where_it_differs(mine, reference, rows, rtol=1e-6, atol=1e-9):
    """``"row 1 (terminated) differs; row 0 (not terminated) agrees"``: ``rows`` labels the
    first axis."""
    mine_a, ref_a = np.asarray(mine, np.float64), np.asarray(reference, np.float64)
    ok = np.isclose(mine_a, ref_a, rtol=rtol, atol=atol).reshape(len(rows), -1).all(1)
    bad = [label for label, good in zip(rows, ok) if not good]
    good = [label for label, good in zip(rows, ok) if good]
    return f"{', '.join(bad)} differ{'s' if len(bad) == 1 else ''}" + (
        f"; {', '.join(good)} agree{'s' if len(good) == 1 else ''}" if good else ""
    )


def expect_close(mine, reference, what, hint="", rtol=1e-6, atol=1e-9, mistakes=(), rows=None):
    """Raise ``AssertionError("what: mine ... vs reference ...; hint")`` unless close.

    ``mistakes``: ``[(hint, the value that mistake computes), ...]``; a wrong answer equal
    to one gets that hint instead of ``hint``. ``rows``: labels of the first axis; an
    answer that matches no mistake is told which rows differ, before ``hint``."""
    mine_a, ref_a = np.asarray(mine, dtype=np.float64), np.asarray(reference, np.float64)
    if _close(mine_a, ref_a, rtol, atol):
        return
    named = which_mistake(mine_a, mistakes, rtol, atol)
    if mine_a.shape != ref_a.shape:
        raise AssertionError(
            f"{what}: mine has shape {mine_a.shape}, the reference {ref_a.shape}"
            + (f"; {named}" if named else "")
        )
    if named is None and rows is not None and mine_a.ndim and len(rows) == len(mine_a):
        hint = where_it_differs(mine_a, ref_a, rows, rtol, atol) + (f": {hint}" if hint else "")
    if mine_a.ndim > 1 and mine_a.size > 8:  # the first row that differs, not a dump
        i = int(np.flatnonzero(~np.isclose(mine_a, ref_a, rtol, atol).all(axis=-1).ravel())[0])
        lead = mine_a.shape[:-1]  # a row of a 3-D answer is named by its index, (1, 2)
        if len(lead) == 1:
            where = f"row {i} of {lead[0]}"
        else:
            where = f"row {tuple(int(k) for k in np.unravel_index(i, lead))} of {lead}"
        what, mine_a, ref_a = (
            f"{what}, {where}",
            mine_a.reshape(-1, mine_a.shape[-1])[i],
            ref_a.reshape(-1, ref_a.shape[-1])[i],
        )
    elif mine_a.ndim == 1 and mine_a.size > 12:  # from the first entry that differs
        i = int(np.flatnonzero(~np.isclose(mine_a, ref_a, rtol, atol))[0])
        what = f"{what}, entries {i}-{min(i + 6, mine_a.size) - 1} of {mine_a.size}"
        mine_a, ref_a = mine_a[i : i + 6], ref_a[i : i + 6]
    raise AssertionError(
        f"{what}: mine {np.round(mine_a, 6).tolist()} vs reference "
        f"{np.round(ref_a, 6).tolist()}" + (f"; {named or hint}" if named or hint else "")
    )
