"""qlearn/teaching/exercises/: what each check feeds a learner's code and what it tells a
wrong answer, word for word. A learner's version is written here by hand (a brute-force
tree, a recording NStep), never the library's; each hint is the one the module documents
for that mistake, and each reference helper is held to values worked by hand."""

import numpy as np
import pytest

from qlearn.teaching.exercises import memory


def told(check, *answers):
    """The AssertionError's message ``check(*answers)`` raises."""
    with pytest.raises(AssertionError) as failed:
        check(*answers)
    return str(failed.value)


# --- memory.py: the sum tree -----------------------------------------------------------


def learners_sum_tree(rule=">=", subtract=True, repair=True, add=False, calls=None):
    """A learner's SumTree on a power-of-2 array, with one of the walk's mistakes:
    ``rule`` (when to go right), ``subtract`` (u minus the left sum), ``repair`` (the sums
    above a leaf), ``add`` (+= into a leaf). ``calls`` records what the check asks."""

    class SumTree:
        def __init__(self, capacity):
            self.n = 1
            while self.n < capacity:
                self.n *= 2
            self.sums = np.zeros(2 * self.n)
            if calls is not None:
                calls.append(("SumTree", capacity))

        def update(self, idx, values):
            if calls is not None:
                calls.append(("update", np.asarray(idx).tolist(), np.asarray(values).tolist()))
            for i, v in zip(idx, values):
                node = self.n + int(i)
                self.sums[node] = self.sums[node] + v if add else v
                while repair and node > 1:
                    node //= 2
                    self.sums[node] = self.sums[2 * node] + self.sums[2 * node + 1]

        @property
        def total(self):
            return self.sums[1]

        def find(self, u):
            if calls is not None:
                calls.append(("find", np.asarray(u).tolist()))
            found = []
            for x in u:
                node = 1
                while node < self.n:
                    left = self.sums[2 * node]
                    right = {">=": x >= left, ">": x > left, "<": x < left}[rule]
                    if right and subtract:
                        x -= left
                    node = 2 * node + int(right)
                found.append(node - self.n)
            return np.array(found)

    return SumTree


def test_the_sum_tree_check_passes_a_brute_force_tree_asking_what_it_documents():
    calls = []
    memory.sum_tree_matches_brute_force_prefix_search(learners_sum_tree(calls=calls))
    # capacities 5 and 8; each updated with its leaves, then again reversed; find is asked
    # at 0, at each cumulative sum but the last, half below each, and just under the total
    five, eight = [1.0, 2.0, 0.0, 3.0, 4.0], [1.0, 2.0, 0.0, 3.0, 4.0, 2.0, 1.0, 5.0]

    def asked(values):
        c = np.cumsum(values)[:-1]
        return [0.0, *c, *(c - 0.5), sum(values) - 1e-9]

    expected = [("SumTree", 5)]
    for values in (five, five[::-1]):
        expected += [("update", list(range(5)), values), ("find", asked(values))]
    expected.append(("SumTree", 8))
    for values in (eight, eight[::-1]):
        expected += [("update", list(range(8)), values), ("find", asked(values))]
    assert calls == expected
    assert calls[2] == ("find", [0.0, 1, 3, 3, 6, 0.5, 2.5, 2.5, 5.5, 10 - 1e-9])


def test_a_sum_tree_that_never_repairs_its_sums_is_told_the_root_is_the_total():
    assert told(
        memory.sum_tree_matches_brute_force_prefix_search, learners_sum_tree(repair=False)
    ) == (
        "total of leaves [1.0, 2.0, 0.0, 3.0, 4.0]: mine 0.0 vs reference 10.0; total is the "
        "root's sum: update must repair every sum above each leaf, up to the root"
    )


def test_a_sum_tree_that_adds_into_its_leaves_fails_on_the_second_update():
    # the first update of an empty tree adds to zeros, so only the reversed one shows it
    assert told(
        memory.sum_tree_matches_brute_force_prefix_search, learners_sum_tree(add=True)
    ) == (
        "total of leaves [4.0, 3.0, 0.0, 2.0, 1.0]: mine 20.0 vs reference 10.0; update sets "
        "each leaf to its value (=): yours adds to it (+=)"
    )


def test_a_sum_tree_that_is_wrong_some_other_way_is_told_the_total_is_the_roots_sum():
    class Halved(learners_sum_tree()):
        total = property(lambda self: self.sums[1] / 2)

    assert told(memory.sum_tree_matches_brute_force_prefix_search, Halved) == (
        "total of leaves [1.0, 2.0, 0.0, 3.0, 4.0]: mine 5.0 vs reference 10.0; total is the "
        "root's sum: update repairs every sum above each leaf"
    )


def test_a_walk_that_goes_right_only_past_the_boundary_is_told_the_first_bad_find():
    # leaves 1, 2, 0, 3, 4: u = 1 walks left at every node (1 > 1 is false) to leaf 0; the
    # next bad u, 3, would be leaf 1 against 3
    assert told(
        memory.sum_tree_matches_brute_force_prefix_search, learners_sum_tree(rule=">")
    ) == (
        "leaves [1.0, 2.0, 0.0, 3.0, 4.0]: find(1.0) is mine 0 vs reference 1 (cumulative "
        "sums [1.0, 3.0, 3.0, 6.0, 10.0]; a u on a boundary belongs to the leaf on its right: "
        "go right when u >= left)"
    )


@pytest.mark.parametrize(
    "mistake, hint",
    [
        ({"subtract": False}, "going right, subtract the left subtree's sum from u"),
        ({"rule": "<"}, "go right when u >= left, left when u < left: yours goes the other way"),
    ],
)
def test_each_wrong_walk_is_told_its_own_mistake(mistake, hint):
    message = told(memory.sum_tree_matches_brute_force_prefix_search, learners_sum_tree(**mistake))
    assert message.startswith("leaves [1.0, 2.0, 0.0, 3.0, 4.0]: find(")
    assert message.endswith(f"(cumulative sums [1.0, 3.0, 3.0, 6.0, 10.0]; {hint})")


def test_a_find_that_matches_no_known_mistake_is_told_what_find_means():
    class First(learners_sum_tree()):
        def find(self, u):
            return np.zeros(len(u), np.int64)

    assert told(memory.sum_tree_matches_brute_force_prefix_search, First) == (
        "leaves [1.0, 2.0, 0.0, 3.0, 4.0]: find(1.0) is mine 0 vs reference 1 (cumulative "
        "sums [1.0, 3.0, 3.0, 6.0, 10.0]; find(u) is the leaf whose cumulative range holds u)"
    )


def test_the_walk_helper_reproduces_each_mistake_worked_by_hand():
    # leaves 1, 2, 0, 3, 4 in a tree of 8: left sums 6 (root), 3 and 4, then the leaves
    values, u = np.array([1.0, 2.0, 0.0, 3.0, 4.0]), np.array([1.0, 6.0, 7.0])
    assert memory._walk(values, u, None).tolist() == [1, 4, 4]
    assert memory._walk(values, u, "u > left").tolist() == [0, 3, 4]
    assert memory._walk(values, u, "no_subtract").tolist() == [1, 7, 7]
    assert memory._walk(values, u, "u < left").tolist() == [7, 0, 0]
    # eight leaves fill the tree: the wrong way from the root ends at the last leaf
    eight = np.array([1.0, 2.0, 0.0, 3.0, 4.0, 2.0, 1.0, 5.0])
    assert memory._walk(eight, np.array([1.0]), "u < left").tolist() == [7]
    # one leaf is a tree without a walk: every mistake finds leaf 0
    for mistake in (None, "u > left", "no_subtract", "u < left"):
        assert memory._walk(np.array([2.0]), np.array([0.0, 1.5]), mistake).tolist() == [0, 0]


# --- memory.py: n-step returns -----------------------------------------------------------


def learners_nstep(mistake=None, calls=None):
    """A learner's NStep in plain Python, with one ``mistake`` (or none)."""

    class NStep:
        def __init__(self, n, gamma):
            self.n, self.gamma, self.pending = n, gamma, []
            if calls is not None:
                calls.append(("NStep", n, gamma))

        def push(self, obs, action, reward, next_obs, terminated, done):
            if calls is not None:
                calls.append((obs, action, reward, next_obs, terminated, done))
            self.pending.append((obs, action, reward, next_obs))
            flush = {"no flush": False, "flush at termination only": terminated}.get(mistake, done)
            out, g = [], self.gamma
            while self.pending and (len(self.pending) == self.n or flush):
                m, rewards = len(self.pending), [r for _, _, r, _ in self.pending]
                ret = sum(g**k * r for k, r in enumerate(rewards))
                if mistake == "undiscounted" or (mistake == "undiscounted at the end" and done):
                    ret = sum(rewards)
                elif mistake == "first discounted":
                    ret = sum(g ** (k + 1) * r for k, r in enumerate(rewards))
                elif mistake == "plus one":
                    ret += 1
                discount = {"gamma^n": g**self.n, "gamma^(m-1)": g ** (m - 1)}.get(mistake, g**m)
                first, action_0, _, first_next = self.pending.pop(0)
                last = first_next if mistake == "next of the first step" else next_obs
                out.append((first, action_0, ret, last, terminated, discount))
            return out

    return NStep


def test_the_n_step_check_pushes_a_terminated_then_a_truncated_episode_with_gamma_09():
    calls = []
    memory.n_step_returns_hand_worked(learners_nstep(calls=calls))
    steps = [
        ("s0", 0, 1.0, "s1"),
        ("s1", 1, 2.0, "s2"),
        ("s2", 2, 3.0, "s3"),
        ("s3", 3, 4.0, "s4"),
    ]
    expected = []
    for terminated in (True, False):
        expected.append(("NStep", 3, 0.9))
        expected += [(*s, terminated and t == 3, t == 3) for t, s in enumerate(steps)]
    assert calls == expected


N_STEP_TOLD = {
    "no flush": "4 steps then terminated: 2 transitions, reference 4",
    "flush at termination only": "4 steps then truncated: 2 transitions, reference 4 (done is "
    "terminated or truncated: flush every pending step at either)",
    # 1 + 0.9 * 2 + 0.81 * 3 = 5.23; 2 + 0.9 * 3 + 0.81 * 4 = 7.94
    "undiscounted": "the transition from s0 (episode terminated after s3): its return: mine "
    "6.0 vs reference 5.23; discount each reward: sum_{k<m} gamma^k r_{t+k}",
    "undiscounted at the end": "the transition from s1 (episode terminated after s3): its "
    "return: mine 9.0 vs reference 7.94; discount each reward: sum_{k<m} gamma^k r_{t+k}",
    "first discounted": "the transition from s0 (episode terminated after s3): its return: "
    "mine 4.707 vs reference 5.23; the first reward is not discounted: gamma^k from k = 0",
    "plus one": "the transition from s0 (episode terminated after s3): its return: mine 6.23 "
    "vs reference 5.23; sum_{k<m} gamma^k r_{t+k}",
    "gamma^n": "the transition from s2 (episode terminated after s3): its discount: mine "
    "0.729 vs reference 0.81; gamma^m with m the steps it really spans (fewer than n at the "
    "end): yours is gamma^n",
    "gamma^(m-1)": "the transition from s0 (episode terminated after s3): its discount: mine "
    "0.81 vs reference 0.729; gamma^m with m the steps it really spans (fewer than n at the "
    "end): yours is gamma^(m-1)",
}


@pytest.mark.parametrize("mistake", sorted(N_STEP_TOLD))
def test_each_n_step_mistake_is_told_its_hint_word_for_word(mistake):
    told_ = told(memory.n_step_returns_hand_worked, learners_nstep(mistake))
    assert told_ == N_STEP_TOLD[mistake]


def test_an_n_step_transition_to_the_wrong_state_is_shown_whole_against_the_reference():
    message = told(memory.n_step_returns_hand_worked, learners_nstep("next of the first step"))
    assert message.startswith(
        "the transition from s0 (episode terminated after s3): mine ('s0', 0, "
    )
    assert "'s1', False, " in message and "vs reference ('s0', 0, " in message
    assert "'s3', False, " in message.split("vs reference")[1]


# --- memory.py: the Huber reference --------------------------------------------------------


def test_the_huber_reference_and_each_of_its_mistakes_worked_by_hand():
    # d = pred - target = 0.5, -3, 0, 2 with delta 1, weights 1 (row 0) and 2 (row 1);
    # per element: 0.125, 1 * (3 - 0.5) = 2.5, 0, 1 * (2 - 0.5) = 1.5; N = 4
    pred, target = np.array([[0.5, -3.0], [1.0, 2.0]]), np.array([[0.0, 0.0], [1.0, 0.0]])
    w = np.array([1.0, 2.0])
    worked = {  # mistake: (loss, gradient)
        None: (5.625 / 4, [[0.125, -0.25], [0.0, 0.5]]),
        "swapped": (7.5 / 4, [[0.25, -0.75], [0.0, 1.0]]),  # 0, 4.5, -0.5, 2; slopes 1, -3, 0, 2
        "squared": (8.625 / 4, [[0.125, -0.25], [0.0, 0.5]]),  # 0.125, 4.5, 0, 2
        "unclipped": (5.625 / 4, [[0.125, -0.75], [0.0, 1.0]]),
        "absolute": (7.5 / 4, [[0.125, -0.25], [0.0, 0.5]]),  # 0.5, 3, 0, 2
        "sum": (5.625, [[0.5, -1.0], [0.0, 2.0]]),
        "unweighted": (4.125 / 4, [[0.125, -0.25], [0.0, 0.25]]),
        "sign": (5.625 / 4, [[-0.125, 0.25], [0.0, -0.5]]),
    }
    assert set(worked) - {None} == set(memory.HUBER_MISTAKES)
    for mistake, (loss, grad) in worked.items():
        mine_loss, mine_grad = memory.huber_reference(pred, target, 1.0, w, mistake)
        assert mine_loss == pytest.approx(loss), mistake
        assert mine_grad.shape == (2, 2) and np.allclose(mine_grad, grad), mistake
    loss, _ = memory.huber_reference(pred, target, 1.0, None)
    assert loss == pytest.approx(4.125 / 4)


def learners_huber_loss(calls):
    """A textbook Huber loss (mean of w_i l_i, gradient w_i clip(d_i) / N in pred's dtype)
    that records what it is called with."""

    def huber_loss(pred, target, delta=1.0, weights=None):
        calls.append((np.asarray(pred).tolist(), np.asarray(target).tolist(), delta, weights))
        d = pred - target
        w = np.ones(len(d)) if weights is None else weights
        per = np.where(np.abs(d) <= delta, 0.5 * d * d, delta * (np.abs(d) - delta / 2))
        return float(np.mean(w * per)), (w * np.clip(d, -delta, delta) / d.size).astype(pred.dtype)

    return huber_loss


def test_the_huber_check_asks_three_deltas_and_weights_then_float32():
    calls = []
    memory.huber_loss_matches_its_formula(learners_huber_loss(calls))
    pred = [0.5, -3.0, 1.0, 2.5, -0.2]
    assert [c[:3] for c in calls] == [
        (pred, [0.0] * 5, 1.0),
        (pred, [0.0] * 5, 2.0),
        (pred, [0.0] * 5, 1.0),
        (np.float32(pred).tolist(), [0.0] * 5, 1.0),
    ]
    assert calls[0][3] is None and calls[1][3] is None and calls[3][3] is None
    assert calls[2][3].tolist() == [1.0, 0.5, 2.0, 0.0, 1.0]
