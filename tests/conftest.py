"""The suite's one hook: the test files that take longest are collected first.

On both cores (`.ci/run`: ``-n 2 --dist loadfile --no-loadscope-reorder``) pytest-xdist
hands whole files to its two workers in collection order, each taking the next when it is
nearly done. A long file handed out last keeps one worker busy while the other has nothing
left, so the longest go first (longest-processing-time-first scheduling). xdist's own
reordering is by the number of tests a file holds, which is not how long it takes: the
tuning studies (13 tests, about 2.5 minutes) came 48th of 114 files. Without xdist the
order changes nothing: no test depends on another's having run.
"""

# The longest files of a CI run (`--durations`; README, "Tests"), longest first.
LONGEST_FIRST = (
    "test_book.py",
    "test_tune.py",
    "test_run_endings.py",
    "test_cli_robustness.py",
    "test_dqn.py",
    "test_explorer_browser.py",
    "test_lessons.py",
    "test_experiment.py",
    "test_references.py",
    "test_study.py",
)


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    # a stable sort: the files not named keep their order, after these
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
