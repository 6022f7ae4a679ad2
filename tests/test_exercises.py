"""qlearn/teaching/exercises/: what each check feeds a learner's code and what it tells a
wrong answer, word for word. A learner's answer is written here, by hand or as the
library's own with one mistake planted; each hint is the one the module gives that mistake,
and each reference helper (the walk, Huber, Adam) is held to values worked by hand. One
file for the package's eight modules: their checks share one message format."""

import numpy as np
import pytest

from qlearn.teaching.exercises import memory


def told(check, *answers, **options):
    """The AssertionError's message ``check(*answers, **options)`` raises."""
    with pytest.raises(AssertionError) as failed:
        check(*answers, **options)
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
                discount *= 2 if mistake == "discount twice" else 1
                first, action_0, _, first_next = self.pending.pop(0)
                last = first_next if mistake == "next of the first step" else next_obs
                ended = terminated and mistake != "never terminated"
                out.append((first, action_0, ret, last, ended, discount))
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
    "discount twice": "the transition from s0 (episode terminated after s3): its discount: "
    "mine 1.458 vs reference 0.729; gamma^m with m the steps it really spans (fewer than n "
    "at the end)",
    "never terminated": "the transition from s1 (episode terminated after s3): terminated "
    "mine False vs True",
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


def test_the_dqn_targets_check_gives_four_float32_rows_seeded_at_0_row_1_terminated():
    from qlearn.dqn_agent import DQNAgent

    seen, built = [], []

    class Recording(DQNAgent):
        def __init__(self, n_obs, n_actions, config, rng):
            built.append((n_obs, n_actions, config.gamma, config.hidden, config.double))
            super().__init__(n_obs, n_actions, config, rng)
            seed_1 = DQNAgent(n_obs, n_actions, config, np.random.default_rng(1))
            assert all(
                np.array_equal(p, q) for p, q in zip(self.online.params, seed_1.online.params)
            )

        def targets(self, batch):
            seen.append((self.config.double, batch))
            return super().targets(batch)

    memory.dqn_targets_from_the_target_network(Recording)
    rng = np.random.default_rng(0)
    obs, next_obs = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    m_steps = np.float32([0.729, 0.729, 0.9, 0.81]).tolist()  # gamma^m, m = 3, 3, 1, 2
    assert [(d, None if b.discount is None else b.discount.tolist()) for d, b in seen] == [
        (False, None),
        (False, m_steps),
        (True, None),
        (True, m_steps),
    ]
    for _, batch in seen:
        assert batch.obs.dtype == batch.next_obs.dtype == np.float32
        assert batch.reward.dtype == batch.terminated.dtype == np.float32
        assert np.array_equal(batch.obs, obs.astype(np.float32))
        assert np.array_equal(batch.next_obs, next_obs.astype(np.float32))
        assert batch.reward.tolist() == [1.0, -1.0, 0.5, 2.0]
        assert batch.terminated.tolist() == [0.0, 1.0, 0.0, 0.0]
        assert batch.action.tolist() == [0, 0, 0, 0] and batch.indices.tolist() == [0, 1, 2, 3]
        assert batch.action.dtype == np.int64
    # a net of 3 inputs, 8 hidden units and 2 actions, from seed 1, four times
    assert built == [(3, 2, 0.9, [8], False)] * 2 + [(3, 2, 0.9, [8], True)] * 2


# --- tables.py: value iteration, policy evaluation, epsilon-greedy, bins, Dyna-Q ------------

G = 0.9
CORRIDOR_Q = [[0.729, 0.81], [0.729, 0.9], [0.81, 1.0], [0.9, 1.0]]  # g^3 g^2, g^3 g, g^2 1, g 1
BOOTSTRAP = "a terminated s' has no future: multiply the bootstrap by (1 - terminated)"


def learners_value_iteration(corridor=None, gamble=None, arm=None):
    """The library's value iteration, with what it returns on the corridor, the coin flip
    or RobotArm replaced by ``corridor(q)``, ``gamble(q)``, ``arm(q)``."""
    from qlearn import value_iteration
    from qlearn.teaching.exercises import tables

    def answer(env, gamma):
        target = getattr(env, "target", None)
        target = None if target is None else tuple(np.asarray(target).tolist())
        answer.envs.append((type(env).__name__, target, gamma))
        q = np.asarray(value_iteration(env, gamma=gamma))
        if isinstance(env, tables.Corridor):
            return corridor(q) if corridor else q
        if isinstance(env, tables.Gamble):
            return gamble(q) if gamble else q
        return arm(q) if arm else q

    answer.envs = []
    return answer


def test_value_iteration_is_asked_the_corridor_the_coin_flip_and_robotarm_4x3():
    from qlearn.teaching.exercises import tables

    answer = learners_value_iteration()
    tables.value_iteration_hand_worked(answer)
    assert answer.envs == [
        ("Corridor", None, 0.9),
        ("Gamble", None, 0.9),
        ("RobotArmEnv", (3, 1), 0.8),
    ]


def test_value_iteration_stopped_after_one_sweep_is_told_so_against_the_corridors_q():
    from qlearn.teaching.exercises import tables

    one_sweep = learners_value_iteration(
        corridor=lambda q: np.array([[0, 0], [0, 0], [0, 1], [0, 1.0]])
    )
    assert told(tables.value_iteration_hand_worked, one_sweep) == (
        "Q* of the corridor (rows: states 0-3, columns: left, right): mine [[0.0, 0.0], "
        "[0.0, 0.0], [0.0, 1.0], [0.0, 1.0]] vs reference [[0.729, 0.81], [0.729, 0.9], "
        "[0.81, 1.0], [0.9, 1.0]]; sweep again and again, until the largest change in Q is "
        "below tol: yours stopped after one"
    )


@pytest.mark.parametrize(
    "where, wrong, ending",
    [
        ("corridor", lambda q: 10 * q, f"; {BOOTSTRAP} (state 3's row grew to 1 / (1 - gamma))"),
        (
            "corridor",
            lambda q: q + [[1, 1], [0, 0], [0, 0], [0, 0]],
            "; state 0 differs; state 1, state 2, state 3 agree: sweep again and again, until "
            "the largest change in Q is below tol",
        ),
        (
            "gamble",
            lambda q: np.array([[0.5 + G / (1 - G), 1 / (1 - G)]]),
            "; weight each outcome k by its probability: sum_k prob[s, a, k] * target_k "
            "(yours sums them unweighted)",
        ),
        ("gamble", lambda q: np.array([[5.0, 5.0]]), f"; {BOOTSTRAP} (heads ends the game)"),
        (
            "gamble",
            lambda q: np.array([[0.5, 0.9]]),
            "; weight each outcome k by its probability: sum_k prob[s, a, k] * target_k",
        ),
        (
            "arm",
            lambda q: 0.99 * q,
            "; iterate until the largest change is tiny",
        ),
    ],
)
def test_each_wrong_value_iteration_is_told_its_hint(where, wrong, ending):
    from qlearn.teaching.exercises import tables

    message = told(tables.value_iteration_hand_worked, learners_value_iteration(**{where: wrong}))
    start = {
        "corridor": "Q* of the corridor (rows: states 0-3, columns: left, right): mine ",
        "gamble": "Q* of the coin flip (cash in 0.5, or flip: heads 1 and end, tails play on): "
        "mine ",
        "arm": "RobotArm 4x3: Q vs r + gamma (1 - terminated) max Q(next), row ",
    }[where]
    assert message.startswith(start) and message.endswith(ending), message


def test_value_iteration_returning_v_or_a_flat_table_is_told_the_shape_of_q():
    from qlearn.teaching.exercises import tables

    v = learners_value_iteration(corridor=lambda q: q.max(1))
    assert told(tables.value_iteration_hand_worked, v) == (
        "Q* of the corridor (rows: states 0-3, columns: left, right): mine has shape (4,), the "
        "reference (4, 2); return Q (states, actions), not V = max_a Q"
    )
    flat = learners_value_iteration(arm=lambda q: q.reshape(12, 4))
    assert told(tables.value_iteration_hand_worked, flat) == (
        "value_iteration on RobotArm 4x3: mine has shape (12, 4), the reference (4, 3, 4): "
        "return Q shaped like the Q-table (tabular_model's first value)"
    )


def test_greedy_action_that_takes_the_first_of_tied_maxima_is_told_the_counts_by_hand():
    from qlearn.teaching.exercises import tables

    first = told(tables.greedy_action_breaks_ties_at_random, lambda q_s, rng: int(np.argmax(q_s)))
    assert first == (
        "greedy_action([0, 5, 5, 1]) 2000 times chose actions 0-3 [0, 2000, 0, 0] times; "
        "reference: only actions 1 and 2, about 1000 each (break ties with rng.choice, "
        "np.argmax always takes the first)"
    )
    assert told(tables.greedy_action_breaks_ties_at_random, lambda q_s, rng: 0) == (
        "greedy_action([1, 3, 2]): mine 0 vs reference 1"
    )


@pytest.mark.parametrize(
    "choose, hint",
    [
        (  # a tie breaks over every action
            lambda q_s, rng: (
                int(np.argmax(q_s))
                if (q_s == q_s.max()).sum() == 1
                else int(rng.integers(len(q_s)))
            ),
            "choose only among the tied maxima: rng.choice(np.flatnonzero(q_s == q_s.max()))",
        ),
        (  # action 1 three times in four: 1500 against 500
            lambda q_s, rng: (
                int(np.argmax(q_s))
                if (q_s == q_s.max()).sum() == 1
                else int(rng.choice([1, 1, 1, 2]))
            ),
            "break ties with rng.choice, np.argmax always takes the first",
        ),
    ],
)
def test_greedy_action_with_uneven_ties_is_refused_with_its_hint(choose, hint):
    from qlearn.teaching.exercises import tables

    message = told(tables.greedy_action_breaks_ties_at_random, choose)
    assert message.startswith("greedy_action([0, 5, 5, 1]) 2000 times chose actions 0-3 [")
    assert message.endswith(f"; reference: only actions 1 and 2, about 1000 each ({hint})")


def learners_epsilon_greedy(explore=lambda rng, eps: rng.random() < eps, among=None):
    """epsilon-greedy with ``explore(rng, epsilon)`` deciding and ``among(q_s)`` the actions
    explored (default: all)."""

    def epsilon_greedy(q_s, epsilon, rng):
        if explore(rng, epsilon):
            actions = np.arange(len(q_s)) if among is None else among(q_s)
            return int(rng.choice(actions))
        best = np.flatnonzero(q_s == q_s.max())
        return int(rng.choice(best))

    return epsilon_greedy


def test_epsilon_greedy_that_draws_from_np_random_is_told_to_use_rng():
    from qlearn.teaching.exercises import tables

    wild = learners_epsilon_greedy(explore=lambda rng, eps: np.random.random() < eps)
    assert told(tables.epsilon_greedy_explores_at_rate_epsilon, wild) == (
        "two runs from np.random.default_rng(7) chose different actions: draw every random "
        "choice (explore or not, which action, ties) from rng, never from np.random"
    )


def test_epsilon_greedy_that_explores_at_epsilon_0_is_told_its_comparison_is_turned():
    from qlearn.teaching.exercises import tables

    turned = learners_epsilon_greedy(explore=lambda rng, eps: rng.random() > eps)
    assert told(tables.epsilon_greedy_explores_at_rate_epsilon, turned) == (
        "epsilon=0 chose [0, 1, 2, 3]; reference: always 1 (explore when rng.random() < "
        "epsilon: yours explores with probability 1 - epsilon)"
    )
    greedy_on_0 = learners_epsilon_greedy(among=lambda q_s: [0])

    def zero_first(q_s, epsilon, rng):
        return 0 if epsilon == 0 else greedy_on_0(q_s, epsilon, rng)

    assert told(tables.epsilon_greedy_explores_at_rate_epsilon, zero_first) == (
        "epsilon=0 chose [0]; reference: always 1"
    )


@pytest.mark.parametrize(
    "answer, hint",
    [
        (
            learners_epsilon_greedy(among=lambda q_s: np.flatnonzero(q_s < q_s.max())),
            "explore uniformly over ALL actions, the greedy one included",
        ),
        (
            learners_epsilon_greedy(among=lambda q_s: np.arange(len(q_s) - 1)),
            "rng.integers(n) draws 0 to n - 1: yours never explores the last action",
        ),
        (  # right at epsilon 0, turned above it
            learners_epsilon_greedy(explore=lambda rng, eps: eps > 0 and rng.random() > eps),
            "explore when rng.random() < epsilon: yours explores with probability 1 - epsilon",
        ),
        (
            learners_epsilon_greedy(explore=lambda rng, eps: rng.random() < eps / 2),
            "explore with probability epsilon, uniformly over all actions; else act greedily",
        ),
    ],
)
def test_epsilon_greedy_at_the_wrong_rates_is_told_its_frequencies_and_hint(answer, hint):
    from qlearn.teaching.exercises import tables

    message = told(tables.epsilon_greedy_explores_at_rate_epsilon, answer)
    assert message.startswith("epsilon=0.3: action frequencies mine [")
    assert message.endswith(f"] vs reference [0.075, 0.7749999999999999, 0.075, 0.075] ({hint})")


def learners_bins(index):
    """The library's wrapper with its observation's index replaced by ``index(scaled, bins)``,
    ``scaled = (obs - low) / (high - low) * bins`` on the bounds it keeps."""
    from qlearn.envs.wrappers import DiscretizeObservation

    class Wrong(DiscretizeObservation):
        def observation(self, obs):
            Wrong.last = obs
            return index((obs - self.low) / (self.high - self.low) * self.bins, self.bins)

    return Wrong


def test_the_bins_check_tells_whose_edge_and_whose_rounding_is_wrong():
    from qlearn.teaching.exercises import tables

    def check(index):
        return told(tables.discretize_matches_floor_and_clip, learners_bins(index))

    start = "bins [3, 1, 6, 4] of obs "
    cases = [
        (lambda x, n: np.floor(x).astype(int), "np.clip(index, 0, bins - 1): values outside "
         "[low, high] go into the edge bins (clip)"),
        (lambda x, n: np.clip(np.floor(x), 0, n).astype(int), "clip into [0, bins - 1]: bins "
         "itself is one past the last bin"),
        (lambda x, n: np.clip(np.round(x), 0, n - 1).astype(int), "floor, not round"),
        (lambda x, n: np.round(x).astype(int), "floor, not round (and clip into [0, bins - 1])"),
        (lambda x, n: np.clip(np.floor(x / n * (n - 1)), 0, n - 1).astype(int), "scale by bins, "
         "not bins - 1: each bin is (high - low) / bins wide"),
    ]  # fmt: skip
    for index, hint in cases:
        message = check(index)
        assert message.startswith(start) and message.endswith(f"; {hint}"), message
    # the observation that failed, a random one, is shown to 3 decimals
    rounded = learners_bins(cases[2][0])
    message = told(tables.discretize_matches_floor_and_clip, rounded)
    assert message.startswith(f"{start}{np.round(rounded.last, 3).tolist()}: mine ")
    assert len(str(rounded.last[0]).split(".")[1]) > 3  # a random obs: more than 3 decimals
    # clipped into [1, bins - 1]: no known mistake, so the rows and the rule, not a hint
    # about bins (whose mistake clips into [0, bins])
    above_0 = check(lambda x, n: np.clip(np.floor(x), 1, n - 1).astype(int))
    assert above_0.endswith(
        ": index = floor((obs - low) / (high - low) * bins), clipped into [0, bins - 1]"
    )
    other = check(lambda x, n: np.clip(np.floor(x) + 1, 0, n - 1).astype(int))
    assert other.startswith(start) and "differ" in other, other
    assert other.endswith(
        ": index = floor((obs - low) / (high - low) * bins), clipped into [0, bins - 1]"
    )
    floats = check(lambda x, n: np.clip(np.floor(x), 0, n - 1))
    assert floats == "the bins are float64, not integers"


def test_policy_evaluation_is_asked_always_right_on_the_corridor_with_gamma_09():
    from qlearn.dynamic_programming import policy_evaluation
    from qlearn.teaching.exercises import tables

    calls = []

    def recording(env, policy, gamma):
        calls.append((type(env), np.asarray(policy).tolist(), gamma))
        return policy_evaluation(env, policy, gamma)

    tables.policy_evaluation_hand_worked(recording)
    assert calls == [(tables.Corridor, [1, 1, 1, 1], 0.9)]


V_RIGHT = [0.81, 0.9, 1.0, 1.0]
SOLVE = "V(s) = r + gamma V(next) under the policy: solve (I - gamma P_pi) V = r_pi"
Q_HINT = "Q(s, a) = r(s, a) + gamma V(next(s, a)): a first, then the policy"


@pytest.mark.parametrize(
    "v, q, told_",
    [
        (
            [1.0, 1.0, 1.0, 1.0],
            CORRIDOR_Q,
            "V of 'always right' (gamma 0.9): mine [1.0, 1.0, 1.0, 1.0] vs reference "
            f"[0.81, 0.9, 1.0, 1.0]; {SOLVE}: yours leaves gamma out",
        ),
        (
            [8.1, 9.0, 10.0, 10.0],
            CORRIDOR_Q,
            "V of 'always right' (gamma 0.9): mine [8.1, 9.0, 10.0, 10.0] vs reference "
            f"[0.81, 0.9, 1.0, 1.0]; {BOOTSTRAP} (in P_pi)",
        ),
        (
            [0.0, 0.0, 1.0, 1.0],
            CORRIDOR_Q,
            "V of 'always right' (gamma 0.9): mine [0.0, 0.0, 1.0, 1.0] vs reference "
            "[0.81, 0.9, 1.0, 1.0]; P_pi[s, s'] is the probability of s -> s' (rows: from): "
            "yours is transposed",
        ),
        (
            [0.81, 0.9, 1.0, 2.0],
            CORRIDOR_Q,
            "V of 'always right' (gamma 0.9): mine [0.81, 0.9, 1.0, 2.0] vs reference "
            f"[0.81, 0.9, 1.0, 1.0]; state 3 differs; state 0, state 1, state 2 agree: {SOLVE}",
        ),
        (
            V_RIGHT,
            [[0.729, 0.729], [0.81, 0.81], [0.9, 1.0], [0.9, 1.0]],
            "Q of 'always right' (rows: states 0-3; columns: left, right): mine [[0.729, 0.729], "
            "[0.81, 0.81], [0.9, 1.0], [0.9, 1.0]] vs reference [[0.729, 0.81], [0.729, 0.9], "
            f"[0.81, 1.0], [0.9, 1.0]]; {Q_HINT}: yours bootstraps from V(s), the state a "
            "starts from",
        ),
        (
            V_RIGHT,
            [[0.81, 0.81], [0.9, 0.9], [1.0, 1.0], [1.0, 1.0]],
            "Q of 'always right' (rows: states 0-3; columns: left, right): mine [[0.81, 0.81], "
            "[0.9, 0.9], [1.0, 1.0], [1.0, 1.0]] vs reference [[0.729, 0.81], [0.729, 0.9], "
            f"[0.81, 1.0], [0.9, 1.0]]; {Q_HINT}: yours gives every action V(s)",
        ),
        (
            V_RIGHT,
            [[0.729, 0.81], [0.729, 0.9], [0.81, 1.9], [0.9, 1.9]],
            "Q of 'always right' (rows: states 0-3; columns: left, right): mine [[0.729, 0.81], "
            "[0.729, 0.9], [0.81, 1.9], [0.9, 1.9]] vs reference [[0.729, 0.81], [0.729, 0.9], "
            f"[0.81, 1.0], [0.9, 1.0]]; {BOOTSTRAP} (in Q)",
        ),
        (
            V_RIGHT,
            [[0.729, 0.81], [0.729, 0.9], [0.81, 1.0], [0.9, 0.0]],
            "Q of 'always right' (rows: states 0-3; columns: left, right): mine [[0.729, 0.81], "
            "[0.729, 0.9], [0.81, 1.0], [0.9, 0.0]] vs reference [[0.729, 0.81], [0.729, 0.9], "
            "[0.81, 1.0], [0.9, 1.0]]; state 3 differs; state 0, state 1, state 2 agree: "
            + Q_HINT,
        ),
    ],
)
def test_each_wrong_policy_evaluation_is_told_its_hint_word_for_word(v, q, told_):
    from qlearn.teaching.exercises import tables

    answer = lambda env, policy, gamma: (np.array(v), np.array(q))  # noqa: E731
    assert told(tables.policy_evaluation_hand_worked, answer) == told_


def learners_dyna(mistake=None):
    """The library's DynaQ with its own plan for a model of one pair, (0, 0), and one
    ``mistake``: every target from the Q it started from, a bootstrap past a terminal,
    tau for sqrt(tau), or 0 updates reported."""
    from qlearn.planning import DynaQ

    class Dyna(DynaQ):
        def plan(self, q, alpha, gamma, rng):
            m, first = self.model, None
            for _ in range(self.planning_steps):
                r = m.reward[0, 0]
                if self.kappa is not None:
                    tau = self.t - m.last_tried[0, 0]
                    r += self.kappa * (tau if mistake == "tau" else np.sqrt(tau))
                done = m.terminated[0, 0] and mistake != "bootstrap"
                y = r + (0.0 if done else gamma * q[m.next_state[0, 0]].max())
                first = y if first is None or mistake != "from the start" else first
                q[0, 0] += alpha * (first - q[0, 0])
            return 0 if mistake == "count" else self.planning_steps

    return Dyna


@pytest.mark.parametrize(
    "check, mistake, told_",
    [
        (
            "dyna_planning_updates_in_turn",
            "from the start",
            # y = 1 each time: Q = 0.5, 0.75, 0.875
            "Q(0, 0) after 3 planned updates of a self-loop: mine 0.875 vs reference 1.15625; "
            "one update after another, each target from the Q the previous one left",
        ),
        (
            "dyna_planning_updates_in_turn",
            "count",
            "plan's return value: mine 0.0 vs reference 3.0; the number of updates made: "
            "planning_steps",
        ),
        (
            "dyna_planning_does_not_bootstrap_terminal",
            "bootstrap",
            # y = 1 + 0.9 * 5 = 5.5: Q = 2.75, then 4.125
            f"Q(0, 0) after 2 planned terminal updates: mine 4.125 vs reference 0.75; {BOOTSTRAP}",
        ),
        (
            "dyna_q_plus_plans_with_the_bonus",
            "tau",
            "Q(0, 0) after one Dyna-Q+ update, kappa 0.1, tau 9: mine 0.9 vs reference 0.3; "
            "the bonus is kappa * sqrt(tau), tau = self.t - the step (s, a) was last tried",
        ),
    ],
)
def test_each_dyna_planning_mistake_is_told_its_hand_worked_numbers(check, mistake, told_):
    from qlearn.teaching.exercises import tables

    getattr(tables, check)(learners_dyna())  # the same plan without the mistake passes
    assert told(getattr(tables, check), learners_dyna(mistake)) == told_


def learners_dqn_agent(mistake):
    """The library's DQNAgent whose targets make one ``mistake``."""
    from qlearn.dqn_agent import DQNAgent

    class Agent(DQNAgent):
        def targets(self, batch):
            gamma = 0.9 if batch.discount is None or mistake == "gamma" else batch.discount
            gamma = (
                0.9 * gamma if mistake == "times gamma" and batch.discount is not None else gamma
            )
            nets = {"online values": (self.online, self.online)}
            chooser, valuer = nets.get(
                mistake, (self.online if self.config.double else self.target, self.target)
            )
            if mistake == "target picks" or (mistake == "online picks" and not self.config.double):
                chooser = self.target if mistake == "target picks" else self.online
            a = chooser.predict(batch.next_obs).argmax(1)
            value = valuer.predict(batch.next_obs)[np.arange(len(a)), a]
            mask = 1.0 if mistake == "no mask" else 1 - batch.terminated
            return (
                batch.reward
                + gamma * mask * value
                + (batch.terminated if mistake == "row 1" else 0)
            )

    return Agent


DQN_HINT = (
    "value s' with the target network (its max; Double DQN: at the online argmax), no "
    "bootstrap where terminated, and batch.discount = gamma^m in place of gamma when it is given"
)


@pytest.mark.parametrize(
    "mistake, start, hint",
    [
        (
            "target picks",
            "targets (double=True, discount=None): mine [",
            "Double DQN: the online net (self.online) picks a', the target net values it: yours "
            "lets the target net pick",
        ),
        (
            "online picks",
            "targets (double=False, discount=None): mine [",
            "without config.double, take the target net's max: yours picks a' with the online net",
        ),
        (
            "online values",
            "targets (double=False, discount=None): mine [",
            "value s' with the target network (self.target), not the online one",
        ),
        ("no mask", "targets (double=False, discount=None): mine [", BOOTSTRAP),
        (
            "gamma",
            "targets (double=False, discount=[",
            "batch.discount = gamma^m replaces gamma when it is given (not None)",
        ),
        (
            "times gamma",
            "targets (double=False, discount=[",
            "batch.discount already is gamma^m: use it in place of gamma, not times gamma",
        ),
        (
            "row 1",
            "targets (double=False, discount=None): mine [",
            f"row 1 (terminated) differs; row 0, row 2, row 3 agree: {DQN_HINT}",
        ),
    ],
)
def test_each_wrong_dqn_target_is_told_its_hint(mistake, start, hint):
    message = told(memory.dqn_targets_from_the_target_network, learners_dqn_agent(mistake))
    assert message.startswith(start) and message.endswith(f"; {hint}"), message


def learners_huber(mistake=None):
    """A textbook Huber loss with one of the module's ``mistake``s (or none)."""

    def huber_loss(pred, target, delta=1.0, weights=None):
        d = pred - target
        w = np.ones(len(d)) if weights is None or mistake == "unweighted" else weights
        small = np.abs(d) <= delta if mistake != "swapped" else np.abs(d) > delta
        per = np.where(small, 0.5 * d * d, delta * (np.abs(d) - delta / 2))
        slope = np.clip(d, -delta, delta)
        if mistake == "swapped":
            slope = np.where(np.abs(d) > delta, d, delta * np.sign(d))
        per = {"squared": 0.5 * d * d, "absolute": np.abs(d)}.get(mistake, per)
        slope = d if mistake == "unclipped" else slope
        n = 1 if mistake == "sum" else d.size
        loss, grad = float(np.sum(w * per) / n), w * slope / n
        grad = -grad if mistake == "sign" else grad
        loss += 1.0 if mistake == "loss + 1" else 0.0
        grad = grad + (mistake == "grad + 1")
        return loss, grad.astype(np.float64 if mistake == "float64" else pred.dtype)

    return huber_loss


CASE = "pred [0.5, -3.0, 1.0, 2.5, -0.2], target 0, delta 1.0, weights None"


@pytest.mark.parametrize(
    "mistake, start",
    [
        ("swapped", f"loss of {CASE}: mine "),
        ("squared", f"loss of {CASE}: mine "),
        ("absolute", f"loss of {CASE}: mine "),
        ("sum", f"loss of {CASE}: mine "),
        ("unclipped", f"dpred of {CASE}: mine "),
        ("sign", f"dpred of {CASE}: mine "),
        ("unweighted", "loss of pred [0.5, -3.0, 1.0, 2.5, -0.2], target 0, delta 1.0, weights "),
    ],
)
def test_each_huber_mistake_is_told_the_modules_hint_for_it(mistake, start):
    message = told(memory.huber_loss_matches_its_formula, learners_huber(mistake))
    assert message.startswith(start), message
    assert message.endswith(f"; {memory.HUBER_MISTAKES[mistake]}"), message


def test_a_huber_loss_off_some_other_way_is_told_the_formula_and_its_elements():
    memory.huber_loss_matches_its_formula(learners_huber())
    loss = told(memory.huber_loss_matches_its_formula, learners_huber("loss + 1"))
    # 0.125 + 2.5 + 0.5 + 2.0 + 0.02 = 5.145, over 5
    assert loss == f"loss of {CASE}: mine 2.029 vs reference 1.029; mean of w_i l_i"
    grad = told(memory.huber_loss_matches_its_formula, learners_huber("grad + 1"))
    assert grad == (
        f"dpred of {CASE}: mine [1.1, 0.8, 1.2, 1.2, 0.96] vs reference [0.1, -0.2, 0.2, 0.2, "
        "-0.04]; element 0 (d = 0.5), element 1 (d = -3.0), element 2 (d = 1.0), element 3 "
        "(d = 2.5), element 4 (d = -0.2) differ: w_i clip(d_i, -delta, delta) / N"
    )
    assert told(memory.huber_loss_matches_its_formula, learners_huber("float64")) == (
        "dpred of a float32 pred is float64; reference float32: keep pred's dtype, or every "
        "layer's backward computes in float64"
    )


def test_the_sampling_check_fills_six_of_eight_slots_and_draws_300_batches_at_beta_04():
    from qlearn.prioritized import PrioritizedReplayBuffer

    calls = []

    class Recording(PrioritizedReplayBuffer):
        def __init__(self, capacity, obs_shape, *, rng, alpha=None, eps=None):
            calls.append(("new", capacity, obs_shape, alpha, eps, rng.random()))
            super().__init__(
                capacity, obs_shape, rng=np.random.default_rng(0), alpha=alpha, eps=eps
            )

        def add(self, *transition):
            calls.append(("add", *transition))
            return super().add(*transition)

        def update_priorities(self, idx, td_errors):
            calls.append(("priorities", np.asarray(idx).tolist(), np.asarray(td_errors).tolist()))
            return super().update_priorities(idx, td_errors)

        def sample(self, batch_size, *, beta):
            calls.append(("sample", batch_size, beta))
            return super().sample(batch_size, beta=beta)

    memory.sampling_matches_priorities_and_weights_match_formula(Recording)
    seed_0 = np.random.default_rng(0).random()
    assert calls[:7] == [("new", 8, (1,), 0.6, 1e-6, seed_0)] + [
        ("add", [i], 0, 0.0, [i + 1], False) for i in range(6)
    ]
    assert calls[7] == ("priorities", [0, 1, 2, 3, 4, 5], [0.1, 0.5, 1.0, 2.0, 0.2, 3.0])
    assert calls[8:] == [("sample", 32, 0.4)] * 300


# --- networks.py: Dense, ReLU, the dueling head, Adam ----------------------------------------

GRAD = "dL/d{} from backward vs centred finite differences of L = sum(forward(x) * dy)"


def learners_dense(backward):
    """The library's Dense with ``backward(layer, dy)`` in place of its own."""
    from qlearn.nn import Dense

    class Wrong(Dense):
        def backward(self, dy):
            return backward(self, dy)

    return Wrong


def right_dense_backward(layer, dy):
    layer.dW[...] = layer.x.T @ dy
    layer.db[...] = dy.sum(0)
    return dy @ layer.W.T


def test_a_textbook_dense_backward_passes_and_each_mistake_is_told_its_hint():
    from qlearn.teaching.exercises import networks

    def check(backward):
        return told(networks.dense_backward_matches_finite_differences, learners_dense(backward))

    networks.dense_backward_matches_finite_differences(learners_dense(right_dense_backward))

    def divided(layer, dy):
        dx = right_dense_backward(layer, dy)
        layer.dW /= len(dy)
        return dx

    def mean_b(layer, dy):
        dx = right_dense_backward(layer, dy)
        layer.db[...] = dy.mean(0)
        return dx

    def doubled(layer, dy):
        dx = right_dense_backward(layer, dy)
        layer.dW *= 2
        return dx

    for wrong, name, hint in [
        (divided, "W", "dW sums over the batch: do not divide by B"),
        (mean_b, "b", "db sums dy over the batch (sum, not mean)"),
        (doubled, "W", GRAD.format("W")),
    ]:
        message = check(wrong)
        assert message.startswith(f"grads for {name}: mine [") and message.endswith(f"; {hint}")
    passed_dy = check(lambda layer, dy: (right_dense_backward(layer, dy), dy)[1])
    assert passed_dy == (
        "dx: mine has shape (5, 2), the reference (5, 3); dx flows back through W: dy @ W.T, "
        "not dy itself"
    )
    assert check(lambda layer, dy: dy @ layer.W.T) == (
        "grads[0] (W) is unchanged by backward: backward must set dW too"
    )

    def rebinds(layer, dy):
        layer.dW = layer.x.T @ dy
        layer.db[...] = dy.sum(0)
        return dy @ layer.W.T

    assert check(rebinds) == (
        "grads[0] (W) did not change in backward: write into the existing array "
        "(self.dW[...] = ... or out=), since optimizers hold the list made at construction; "
        "a new array is never seen"
    )

    def adds(layer, dy):
        layer.dW += layer.x.T @ dy
        layer.db[...] = dy.sum(0)
        return dy @ layer.W.T

    message = check(adds)
    assert message.startswith("grads for W after a second backward(dy): mine [[")
    assert message.endswith("; backward sets the gradients, it must not add to them (=, not +=)")


RELU_X = [[-2.0, -0.5, 0.5, 3.0], [1.0, -1.0, 2.0, -3.0]]
RELU_DY = [[1.0, -2.0, 3.0, -4.0], [-5.0, 6.0, 7.0, 8.0]]


@pytest.mark.parametrize(
    "backward, hint",
    [
        (
            lambda y, dy: dy * (dy > 0),
            "mask by where the input was positive (self.y > 0), not by the sign of dy",
        ),
        (lambda y, dy: dy, "no gradient flows where x <= 0: dx = dy * (x > 0)"),
        (lambda y, dy: dy * (y <= 0), "the mask is where x > 0; yours passes dy where x <= 0"),
        (
            lambda y, dy: (y > 0) * 1.0,
            "multiply dy by the mask (y > 0): yours returns the mask alone",
        ),
        (lambda y, dy: dy * y, "the slope is 1 where x > 0: multiply dy by (y > 0), not by y"),
        (
            lambda y, dy: np.maximum(dy, 0) * (y > 0),
            "the mask needs the input's sign (self.y > 0), not dy's values",
        ),
        (
            lambda y, dy: dy * (y > 0) + [[0, 0, 0, 0], [1, 0, 0, 0]],
            "row 1 differs; row 0 agrees: dx = dy where the input was positive, 0 elsewhere",
        ),
    ],
)
def test_each_wrong_relu_backward_is_told_its_hint(backward, hint):
    from qlearn.nn import ReLU
    from qlearn.teaching.exercises import networks

    class Wrong(ReLU):
        def backward(self, dy):
            return backward(self.y, dy)

    message = told(networks.relu_backward_masks_negative_inputs, Wrong)
    assert message.startswith(f"dx for x = {RELU_X}, dy = {RELU_DY}: mine [[")
    assert message.endswith(f"; {hint}")


def test_a_relu_whose_forward_is_wrong_is_told_max_x_0():
    from qlearn.nn import ReLU
    from qlearn.teaching.exercises import networks

    class Abs(ReLU):
        def forward(self, x):
            self.y = np.abs(x)
            return self.y

    assert told(networks.relu_backward_masks_negative_inputs, Abs) == (
        "forward: mine [[2.0, 0.5, 0.5, 3.0], [1.0, 1.0, 2.0, 3.0]] vs reference "
        "[[0.0, 0.0, 0.5, 3.0], [1.0, 0.0, 2.0, 0.0]]; max(x, 0)"
    )


def learners_dueling(forward=None, dv=None, da=None, dh=None):
    """The library's DuelingHead with its forward's Q, or backward's dV, dA or dh, replaced
    by ``forward(v, a)``, ``dv(dq)``, ``da(dq)``, ``dh(from_v, from_a)``."""
    from qlearn.nn import DuelingHead

    class Wrong(DuelingHead):
        def forward(self, h):
            q = super().forward(h)
            return forward(self.v, self.a) if forward else q

        def backward(self, dq):
            mean_free = dq - dq.mean(1, keepdims=True)
            from_v = self.value.backward(dv(dq) if dv else dq.sum(1, keepdims=True))
            from_a = self.advantage.backward(da(dq) if da else mean_free)
            return dh(from_v, from_a) if dh else from_v + from_a

    return Wrong


PER_STATE = "Q(s, a) = V(s) + A(s, a) - mean over actions (axis 1, keepdims) of A(s, .)"
SUM_V = "V(s) feeds every action's Q(s, .), so dV sums dq over actions (axis 1, keepdims)"
MEAN_A = (
    "every A(s, a') enters each Q(s, a) through the mean: dA = dq minus dq's mean over "
    "actions (axis 1, keepdims)"
)
BOTH = "dh = the value stream's backward(dV) + the advantage stream's backward(dA)"


@pytest.mark.parametrize(
    "forward, hint",
    [
        (lambda v, a: v + a - a.mean(), f"{PER_STATE}: yours takes the mean over the whole batch"),
        (lambda v, a: v + a - a.mean(0), f"{PER_STATE}: yours takes it over the batch (axis 0)"),
        (lambda v, a: v + a, "subtract the mean over actions of A(s, .): yours is V + A"),
        (
            lambda v, a: v + a - a.max(1, keepdims=True),
            "subtract the mean over actions of A (Wang et al. eq. 9), not the max",
        ),
        (
            lambda v, a: a - a.mean(1, keepdims=True),
            "Q adds the value stream V(s): yours is A - mean A",
        ),
        (lambda v, a: 2 * v + a - a.mean(1, keepdims=True), PER_STATE),
    ],
)
def test_each_wrong_dueling_forward_is_told_its_hint(forward, hint):
    from qlearn.teaching.exercises import networks

    message = told(networks.dueling_head_mean_over_actions_per_state, learners_dueling(forward))
    assert message.startswith("Q of a batch of 5, row ") and message.endswith(f"; {hint}")


def test_a_dueling_q_that_depends_on_its_batch_is_told_so_on_one_state():
    from qlearn.teaching.exercises import networks

    def forward(v, a):  # right on the batch of 5, not on a batch of one
        return v + a - a.mean(1, keepdims=True) + (len(v) == 1)

    message = told(networks.dueling_head_mean_over_actions_per_state, learners_dueling(forward))
    assert message.startswith("Q of state 0 alone: mine [[")
    assert message.endswith("; a state's Q must not depend on the rest of its batch")


@pytest.mark.parametrize(
    "wrong, start, hint",
    [
        ({"dv": lambda dq: dq.mean(1, keepdims=True)}, "dV", f"{SUM_V}: yours is the mean"),
        ({"dv": lambda dq: dq.sum(0, keepdims=True)}, "dV", f"{SUM_V}: yours sums over the batch"),
        ({"dv": lambda dq: 2 * dq.sum(1, keepdims=True)}, "dV", SUM_V),
        ({"da": lambda dq: dq}, "dA", f"{MEAN_A}: yours passes dq itself"),
        (
            {"da": lambda dq: dq - dq.mean(0)},
            "dA",
            f"{MEAN_A}: yours takes the mean over the batch",
        ),
        (
            {"da": lambda dq: dq - dq.mean()},
            "dA",
            f"{MEAN_A}: yours subtracts the mean of the whole batch",
        ),
        (
            {"da": lambda dq: dq * (1 - 1 / 3)},
            "dA",
            f"{MEAN_A}: yours scales dq by (1 - 1/n_actions)",
        ),
        ({"da": lambda dq: 2 * (dq - dq.mean(1, keepdims=True))}, "dA", MEAN_A),
        ({"dh": lambda v, a: a}, "dx", f"{BOTH}: yours keeps only the advantage stream's"),
        ({"dh": lambda v, a: v}, "dx", f"{BOTH}: yours keeps only the value stream's"),
    ],
)
def test_each_wrong_dueling_backward_is_told_which_stream_and_its_hint(wrong, start, hint):
    from qlearn.teaching.exercises import networks

    message = told(networks.dueling_head_backward_per_stream, learners_dueling(**wrong))
    stream = {
        "dV": "dV, what backward passed to self.value.backward (the value stream): mine ",
        "dA": "dA, what backward passed to self.advantage.backward (the advantage stream), row "
        "0 of 5: mine ",
        "dx": "dx, row ",
    }[start]
    assert message.startswith(stream) and message.endswith(f"; {hint}"), message


def test_a_dueling_dv_of_the_wrong_shape_is_named_before_dense_breaks_on_it():
    from qlearn.teaching.exercises import networks

    message = told(
        networks.dueling_head_backward_per_stream, learners_dueling(dv=lambda dq: dq.sum(1))
    )
    assert message == (
        "dV, what backward passed to self.value.backward (the value stream): mine has shape "
        f"(5,), the reference (5, 1); {SUM_V}: yours keeps no axis (B,) where (B, 1) is needed"
    )


def test_the_adam_reference_and_each_of_its_mistakes_worked_by_hand():
    from qlearn.teaching.exercises import networks

    # one parameter 1.0, gradients 2 then 1, lr 0.1, beta1 = beta2 = 0.5, eps 1:
    # step 1: m = 1, v = 2, m_hat = 2, v_hat = 4, p = 1 - 0.1 * 2 / (2 + 1)
    # step 2: m = 1, v = 1.5, m_hat = 4/3, v_hat = 2, p -= 0.1 * (4/3) / (sqrt 2 + 1)
    p1 = 1 - 0.2 / 3
    worked = {
        None: [p1, p1 - 0.4 / 3 / (np.sqrt(2) + 1)],
        "v_of_g": [1 - 0.2 / (np.sqrt(2) + 1), None],  # v = 1, v_hat = 2
        "t_stuck": [p1, p1 - 0.2 / (np.sqrt(3) + 1)],  # m_hat = 2, v_hat = 3 at t = 1
        "no_bias": [1 - 0.1 / (np.sqrt(2) + 1), None],  # m = 1, v = 2 unscaled
        "m_reset": [p1, p1 - 0.1 * (0.5 / 0.75) / (np.sqrt(2) + 1)],  # m = 0.5 at step 2
        "eps_inside": [1 - 0.2 / np.sqrt(5), None],  # sqrt(4 + 1)
    }
    assert set(worked) - {None} | {"t_from_0"} == set(networks.ADAM_MISTAKES)
    for mistake, steps in worked.items():
        trace = networks.reference_adam(
            [np.array([1.0])], [[2.0], [1.0]], 0.1, 0.5, 0.5, 1.0, mistake
        )
        for mine, ref in zip(trace, steps):
            assert ref is None or mine[0][0] == pytest.approx(ref), mistake
    # t from 0 divides by 1 - beta^0 = 0 at the first step
    trace = networks.reference_adam([np.array([1.0])], [[2.0]], 0.1, 0.5, 0.5, 1.0, "t_from_0")
    assert not np.isfinite(trace[0][0][0])


def learners_adam(mistake=None):
    """A textbook Adam, one m and v per array, updating the caller's arrays in place, with
    one of the module's ``mistake``s, or ``"copies"`` (updates copies), ``"lr twice"`` or
    ``"lr twice from step 2"``."""

    class Adam:
        def __init__(self, params, lr=0.001, beta1=0.9, beta2=0.999, eps=1e-8):
            self.params, self.lr, self.b1, self.b2, self.eps = params, lr, beta1, beta2, eps
            self.m, self.v, self.t = [0 * p for p in params], [0 * p for p in params], 0
            if mistake == "copies":
                self.params = [p.copy() for p in params]

        def step(self, grads):
            self.t = 1 if mistake == "t_stuck" else self.t + 1
            t = self.t - (mistake == "t_from_0")
            for p, g, m, v in zip(self.params, grads, self.m, self.v):
                m *= 0 if mistake == "m_reset" else self.b1
                m += (1 - self.b1) * g
                v *= self.b2
                v += (1 - self.b2) * (g if mistake == "v_of_g" else g * g)
                m_hat, v_hat = m / (1 - self.b1**t), v / (1 - self.b2**t)
                if mistake == "no_bias":
                    m_hat, v_hat = m, v
                later = mistake == "lr twice from step 2" and self.t >= 2
                lr, eps = self.lr * (2 if mistake == "lr twice" or later else 1), self.eps
                root = np.sqrt(v_hat + eps) if mistake == "eps_inside" else np.sqrt(v_hat) + eps
                p -= lr * m_hat / root

    return Adam


def test_a_textbook_adam_passes_and_each_mistake_is_told_its_hint():
    from qlearn.teaching.exercises import networks

    networks.adam_matches_algorithm_1(learners_adam())
    for mistake, hint in networks.ADAM_MISTAKES.items():
        if mistake == "eps_inside":
            continue
        message = told(networks.adam_matches_algorithm_1, learners_adam(mistake))
        assert message.startswith("params[0] after step "), mistake
        assert "(lr 0.01, beta1 0.8, beta2 0.95): mine [[" in message
        assert message.endswith(f"; {hint}"), message
    assert told(networks.adam_matches_algorithm_1, learners_adam("copies")) == (
        "params[0] did not change after step(): update the caller's arrays in place (p -= ...), "
        "the network holds them"
    )
    # eps 1e-6 under the root moves no step of the five; gradients of 1e-9 with eps 1e-8
    # step lr / 11 each (sqrt(v_hat) = 1e-9), under the root 1e-4 times less: -0.0 rounded
    assert told(networks.adam_matches_algorithm_1, learners_adam("eps_inside")) == (
        "params after one step of gradients 1e-9 (eps 1e-8): mine [-0.0, -0.0, -0.0] vs "
        "reference [-0.000909, -0.000909, -0.000909]; eps is added to the root, not under "
        "it: lr m_hat / (sqrt(v_hat) + eps)"
    )
    twice = told(networks.adam_matches_algorithm_1, learners_adam("lr twice"))
    assert twice.startswith("params[0] after step 1 (lr 0.01, beta1 0.8, beta2 0.95): mine")
    assert twice.endswith(
        "; step 1 differs: compare each line of Algorithm 1 (m, v, m_hat, v_hat, the update)"
    )
    later = told(networks.adam_matches_algorithm_1, learners_adam("lr twice from step 2"))
    assert later.startswith("params[0] after step 2 (lr 0.01, beta1 0.8, beta2 0.95): mine")
    assert later.endswith("; steps 1-1 agreed: compare what changes from step to step (t, m, v)")


# --- rainbow.py: C51's projection, QR-DQN's loss, the noisy layer's backward -----------------


def first_failure(checks, answer):
    """The message of the first of ``checks`` that ``answer`` fails."""
    for check in checks:
        try:
            check(answer)
        except AssertionError as failed:
            return str(failed)
    raise AssertionError(f"{answer} passed every check")


def learners_projection(mistake=None):
    """C51's projection written with arrays, with one of PROJECTION_MISTAKES (or none),
    ``"row 0"``, which adds 0.1 to row 0's first atom, ``"clip at v_max only"`` (no clip at
    v_min) or ``"a millionth more"`` (each entry 0.999 of the checks' tolerance over)."""

    def categorical_projection(reward, next_probs, terminated, gamma, support):
        n_rows, n_atoms = next_probs.shape
        v_min, v_max = support[0], support[-1]
        g = np.ones(n_rows) if mistake == "no_gamma" else np.broadcast_to(gamma, (n_rows,))
        alive = np.ones(n_rows) if mistake == "bootstraps" else 1 - np.asarray(terminated, float)
        tz = reward[:, None] + (g * alive)[:, None] * support[None, :]
        kept = (tz >= v_min) & (tz <= v_max) if mistake == "dropped" else np.ones(tz.shape, bool)
        spacing = 1.0 if mistake == "no_dz" else (v_max - v_min) / (n_atoms - 1)
        floor = -np.inf if mistake == "clip at v_max only" else v_min
        b = (np.clip(tz, floor, v_max) - v_min) / spacing
        low = np.floor(b).astype(int)
        up = np.ceil(b).astype(int) if mistake == "ceil" else low + 1
        to_low, to_up = (b - low, up - b) if mistake == "swapped" else (up - b, b - low)
        m = np.zeros((n_rows, n_atoms))
        for i in range(n_rows):
            p = next_probs[i] * kept[i]
            np.add.at(m[i], low[i], p * to_low[i])
            np.add.at(m[i], np.minimum(up[i], n_atoms - 1), p * to_up[i])
        m[0, 0] += 0.1 if mistake == "row 0" else 0.0
        return m * (1 + 0.999e-6) + 0.999e-9 if mistake == "a millionth more" else m

    return categorical_projection


def test_each_projection_mistake_is_told_its_hint_by_the_first_check_it_fails():
    from qlearn.teaching.exercises import rainbow

    checks = rainbow.CHECKS["categorical_projection"]
    for check in checks:
        check(learners_projection())
    starts = (
        "the target probabilities m (4 rows, support -1..1), row ",
        "m for atoms that land on support points, row ",
        "m for rewards beyond the support [-1, 1], row ",
    )
    for mistake, hint in rainbow.PROJECTION_MISTAKES.items():
        message = first_failure(checks, learners_projection(mistake))
        assert message.startswith(starts) and message.endswith(f"; {hint}"), (mistake, message)
    assert first_failure(checks, learners_projection("row 0")).endswith(
        "]; row 0 (r 0.07, terminated False) differs; row 1 (r -0.21, terminated False), "
        "row 2 (r 0.13, terminated False), row 3 (r 0.3, terminated True) agree: compare "
        "your loop of Algorithm 1 row by row"
    )


def learners_quantile_loss(mistake=None):
    """QR-DQN's loss (eq. 9-10) with arrays, with one of QUANTILE_MISTAKES (or none), or
    ``"loss + 1"``, ``"dpred + 1"``, ``"kappa 0 as Huber"`` (no plain |u| at kappa 0)."""

    def quantile_huber_loss(pred, target, kappa=1.0, weights=None):
        n_rows, n = pred.shape
        i = np.arange(n)
        tau = (i / n if mistake == "i_over_n" else (2 * i + 1) / (2 * n))[None, :, None]
        u = target[:, None, :] - pred[:, :, None]  # (B, N, M)
        below = u < 0
        weight = np.abs(tau - (~below if mistake == "swapped" else below))
        k = 0.0 if mistake == "no_kappa" else np.inf if mistake == "no_clip" else kappa
        with np.errstate(invalid="ignore"):
            huber = np.where(np.abs(u) <= k, 0.5 * u * u, k * (np.abs(u) - k / 2))
        plain = k == 0 and mistake != "kappa 0 as Huber"  # Huber with kappa 0 is 0 everywhere
        huber, slope = (np.abs(u), np.sign(u)) if plain else (huber, np.clip(u, -k, k))
        w = np.ones(n_rows) if weights is None or mistake == "no_weights" else weights
        w = w[:, None, None]
        scale = 1 / n_rows / (1 if mistake == "sum_j" else u.shape[2])
        scale /= n if mistake == "mean_i" else 1
        loss = float((w * weight * huber).sum() * scale) + (mistake == "loss + 1")
        dpred = -(w * weight * slope).sum(2) * scale * (-1 if mistake == "sign" else 1)
        return loss, dpred + (mistake == "dpred + 1")

    return quantile_huber_loss


def test_each_quantile_loss_mistake_is_told_its_hint_by_the_first_check_it_fails():
    from qlearn.teaching.exercises import rainbow

    checks = rainbow.CHECKS["quantile_huber_loss"]
    for check in checks:
        check(learners_quantile_loss())
    for mistake, hint in rainbow.QUANTILE_MISTAKES.items():
        message = first_failure(checks, learners_quantile_loss(mistake))
        assert message.startswith(("loss of 3 samples, N = 4, M = 5, kappa ", "dpred of 3 ")), (
            mistake,
            message,
        )
        assert message.endswith(f"; {hint}"), (mistake, message)
    loss = first_failure(checks, learners_quantile_loss("loss + 1"))
    assert loss.startswith("loss of 3 samples, N = 4, M = 5, kappa 1.0: mine ")
    assert loss.endswith("; (1/B) sum_b w_b sum_i (1/M) sum_j rho_i(u_bij)")
    dpred = first_failure(checks, learners_quantile_loss("dpred + 1"))
    assert dpred.startswith("dpred of 3 samples, N = 4, M = 5, kappa 1.0, row 0 of 3: mine [")
    assert dpred.endswith("; differentiate the loss line by line in theta_bi")
    weighted = first_failure(checks[1:], learners_quantile_loss("no_weights"))
    assert weighted.startswith(
        "loss of 3 samples, N = 4, M = 5, kappa 2.0, weights [1.0, 0.25, 2.0]: mine "
    )


def learners_noisy(mistake):
    """The library's NoisyDense whose backward then makes one ``mistake``."""
    from qlearn.noisy import NoisyDense

    class Wrong(NoisyDense):
        def backward(self, dy):
            dx = super().backward(dy)
            dw, db = self.x.T @ dy, dy.sum(0)
            noisy_w = self.W_mu + self.W_sigma * self.eps_W
            if mistake == "W_mu / B":
                self.dW_mu /= len(dy)
            fixes = {
                "no eps_W": ("dW_sigma", dw),
                "W_sigma": ("dW_sigma", dw * self.W_sigma),
                "noisy W": ("dW_sigma", dw * noisy_w),
                "no eps_b": ("db_sigma", db),
                "b_sigma": ("db_sigma", db * self.b_sigma),
            }
            if mistake in fixes:
                name, value = fixes[mistake]
                getattr(self, name)[...] = value
            if mistake == "sigma anyway":
                self.dW_sigma[...], self.db_sigma[...] = dw * self.eps_W, db * self.eps_b
            if mistake == "b_sigma anyway":
                self.db_sigma[...] = db * self.eps_b
            return {
                "dx by W_mu": dy @ self.W_mu.T,
                "dx by W_sigma": dy @ self.W_sigma.T,
                "dx by noisy W": dy @ noisy_w.T,
            }.get(mistake, dx)

    return Wrong


EPS_W = "W = W_mu + W_sigma * eps_W, so dL/dW_sigma = dW * eps_W"
EPS_B = "b = b_mu + b_sigma * eps_b, so dL/db_sigma = db * eps_b"
MODE = "in mean-weights mode the forward used W_mu and b_mu alone: sigma gets no gradient"


@pytest.mark.parametrize(
    "mistake, name, hint",
    [
        ("W_mu / B", "W_mu", "dW_mu = x.T @ dy sums over the batch: do not divide by B"),
        ("no eps_W", "W_sigma", f"{EPS_W}: yours leaves out the noise eps_W"),
        ("W_sigma", "W_sigma", f"{EPS_W}: yours multiplies by W_sigma, not by the noise"),
        ("noisy W", "W_sigma", f"{EPS_W}: yours multiplies by the noisy W"),
        ("no eps_b", "b_sigma", f"{EPS_B}: yours leaves out the noise eps_b"),
        ("b_sigma", "b_sigma", f"{EPS_B}: yours multiplies by b_sigma, not by the noise"),
        ("dx by W_mu", "x", "dx = dy @ W.T with the noisy W the forward pass used, not W_mu"),
        ("dx by W_sigma", "x", "dx flows back through W: dy @ W.T, not dy @ W_sigma.T"),
    ],
)
def test_each_noisy_backward_mistake_is_told_its_hint(mistake, name, hint):
    from qlearn.teaching.exercises import rainbow

    message = told(rainbow.noisy_backward_matches_finite_differences, learners_noisy(mistake))
    start = {
        "x": "dx, row ",
        "W_mu": "grads for W_mu: mine [[",
        "W_sigma": "grads for W_sigma: mine [[",
    }
    start = start.get(name, f"grads for {name}: mine [")
    assert message.startswith(start) and message.endswith(f"; {hint}"), message


def test_a_noisy_backward_that_ignores_mean_weights_is_told_sigma_took_no_part():
    from qlearn.teaching.exercises import rainbow

    check = rainbow.noisy_backward_in_mean_weights_mode
    check(learners_noisy(None))
    message = told(check, learners_noisy("sigma anyway"))
    assert message.startswith("grads for W_sigma: mine [[") and message.endswith(f"; {MODE}")
    message = told(check, learners_noisy("dx by noisy W"))
    assert message.startswith("dx, row ") and message.endswith(f"; {MODE}, and dx = dy @ W_mu.T")


# --- rainbow.py, mutation pass h-rbx: what the checks feed, and the messages of the later cases


def test_the_projection_checks_feed_what_their_comments_say():
    from qlearn.bellman import categorical_projection
    from qlearn.teaching.exercises import rainbow

    fed = []

    def recording(reward, next_probs, terminated, gamma, support):
        fed.append([np.array(a, float) for a in (reward, next_probs, terminated, gamma, support)])
        return categorical_projection(reward, next_probs, terminated, gamma, support)

    for check in rainbow.CHECKS["categorical_projection"]:
        check(recording)
    z = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])  # dz = 0.5, not 1
    assert len(fed) == 1 + 2 + 1 and all(np.array_equal(f[4], z) for f in fed)

    def tz(reward, terminated, gamma):  # r + gamma (1 - terminated) z_j, one row a sample
        return (
            reward[:, None]
            + (np.broadcast_to(gamma, reward.shape) * (1 - terminated))[:, None] * z
        )

    reward, probs, terminated, gamma, _ = fed[0]  # random atoms from seed 0, all inside
    assert np.array_equal(probs, np.random.default_rng(0).dirichlet(np.ones(5), size=4))
    assert reward.tolist() == [0.07, -0.21, 0.13, 0.3] and terminated.tolist() == [0, 0, 0, 1]
    assert gamma.tolist() == [0.9, 0.7, 0.81, 0.9]
    assert np.all(np.abs(tz(reward, terminated, gamma)) < 1)
    for reward, probs, terminated, gamma, _ in fed[1:3]:  # atoms landing on support points
        assert np.array_equal(
            probs, [[0.1, 0.2, 0.3, 0.25, 0.15], [0.2] * 5, [0.4, 0, 0.1, 0.2, 0.3]]
        )
        assert reward.tolist() == [0.5, -0.5, 0.0] and terminated.tolist() == [0, 1, 0]
        assert gamma.tolist() == [1.0, 0.9, 0.5]
        b = (np.clip(tz(reward, terminated, gamma), -1, 1) + 1) / 0.5
        assert (b == np.round(b)).sum(1).tolist() == [5, 5, 3]  # row 2: z_j / 2, 3 of 5 whole
    reward, probs, terminated, gamma, _ = fed[3]  # beyond the support: above, below, some
    assert np.array_equal(probs, [[0.1, 0.2, 0.3, 0.25, 0.15]] * 3) and gamma.tolist() == 0.9
    assert reward.tolist() == [3.0, -2.5, 0.5] and terminated.tolist() == [0, 0, 0]
    returns = tz(reward, terminated, gamma)
    assert np.all(returns[0] > 1) and np.all(returns[1] < -1)
    assert (np.abs(returns[2]) > 1).tolist() == [False] * 4 + [True]


def test_a_projection_that_clips_only_at_v_max_is_told_the_row_below_the_support_differs():
    from qlearn.teaching.exercises import rainbow

    checks = rainbow.CHECKS["categorical_projection"]
    for check in checks[:2]:  # no Tz_j below v_min there
        check(learners_projection("clip at v_max only"))
    # r = -2.5, gamma 0.9: every Tz_j is under -1, so all the row's mass goes to z_0 = -1
    assert told(checks[2], learners_projection("clip at v_max only")) == (
        "m for rewards beyond the support [-1, 1], row 1 of 3: mine [0.08, 0.2, 0.345, 0.255, "
        "0.12] vs reference [1.0, 0.0, 0.0, 0.0, 0.0]; row 1 (r -2.5, terminated False) "
        "differs; row 0 (r 3.0, terminated False), row 2 (r 0.5, terminated False) agree: "
        "compare your loop of Algorithm 1 row by row"
    )


def test_a_projection_whose_rows_each_gain_a_millionth_of_mass_is_told_mass_is_preserved():
    from qlearn.teaching.exercises import rainbow

    # each entry 0.999 (1e-9 + 1e-6 m) over: inside the entries' tolerance, but each row's
    # total 1 + 0.999 (5e-9 + 1e-6) = 1 + 1.004e-6, beyond the total's 1e-9 + 1e-6
    checks = rainbow.CHECKS["categorical_projection"]
    checks[0](learners_projection("a millionth more"))
    assert told(checks[1], learners_projection("a millionth more")) == (
        "each row's total mass: mine [1.000001, 1.000001, 1.000001] vs reference "
        "[1.0, 1.0, 1.0]; mass is preserved"
    )


def test_the_dropped_mistake_keeps_atoms_landing_on_v_min_or_v_max_and_drops_those_beyond():
    from qlearn.teaching.exercises.rainbow import SUPPORT, reference_projection

    # gamma 1, r -0.5 and 0.5: Tz_j = z_j -+ 0.5, each on a support point, one beyond the
    # support in each row (the first, then the last), one exactly on v_min, then on v_max
    probs = np.array([[0.1, 0.2, 0.3, 0.25, 0.15]] * 2)
    args = np.array([-0.5, 0.5]), probs, np.zeros(2, bool), 1.0, SUPPORT
    assert np.allclose(
        reference_projection(*args, mistake="dropped"),
        [[0.2, 0.3, 0.25, 0.15, 0.0], [0.0, 0.1, 0.2, 0.3, 0.25]],
    )
    assert np.allclose(
        reference_projection(*args), [[0.3, 0.3, 0.25, 0.15, 0.0], [0.0, 0.1, 0.2, 0.3, 0.4]]
    )


def test_a_quantile_loss_that_takes_kappa_0_as_huber_is_told_the_plain_quantile_loss():
    from qlearn.teaching.exercises import rainbow

    checks = rainbow.CHECKS["quantile_huber_loss"]
    checks[0](learners_quantile_loss("kappa 0 as Huber"))
    # Huber with kappa 0 is 0 everywhere; kappa 0 is |tau_i - 1{u < 0}| |u| averaged over
    # samples and targets, summed over the quantiles tau_i = 1/8, 3/8, 5/8, 7/8
    u = rainbow.TARGET[:, None, :] - rainbow.PRED[:, :, None]
    tau = np.array([1, 3, 5, 7])[None, :, None] / 8
    assert round(float((np.abs(tau - (u < 0)) * np.abs(u)).sum(1).mean()), 6) == 1.629167
    assert told(checks[1], learners_quantile_loss("kappa 0 as Huber")) == (
        "loss of 3 samples, N = 4, M = 5, kappa 0.0: mine 0.0 vs reference 1.629167; "
        "(1/B) sum_b w_b sum_i (1/M) sum_j rho_i(u_bij)"
    )


def test_the_quantile_reference_gives_float_gradients_for_whole_number_quantiles():
    from qlearn.teaching.exercises.rainbow import reference_quantile_loss

    # tau = 1/4, 3/4; u = 1 - 0 = 1 weighs 1/4, u = 1 - 2 = -1 weighs 1 - 3/4; 0.5 u^2 each
    loss, dpred = reference_quantile_loss(np.array([[0, 2]]), np.array([[1]]), 1.0, None)
    assert loss == 0.25 and dpred.tolist() == [[-0.25, 0.25]]


def test_the_noisy_checks_build_float64_layers_of_sigma0_2_from_seeds_0_and_1():
    from qlearn.noisy import NoisyDense
    from qlearn.teaching.exercises import rainbow

    built = []

    class Recording(NoisyDense):
        def __init__(self, n_in, n_out, *, rng, sigma0=0.5, dtype=np.float32):
            built.append((n_in, n_out, sigma0, np.dtype(dtype).name, seed_of(rng)))
            super().__init__(n_in, n_out, rng=rng, sigma0=sigma0, dtype=dtype)

        def forward(self, x):
            built.append(np.shape(x))
            return super().forward(x)

    rainbow.noisy_backward_matches_finite_differences(Recording)
    assert built[:2] == [(3, 2, 2.0, "float64", 0), (5, 3)]
    built.clear()
    rainbow.noisy_backward_in_mean_weights_mode(Recording)
    assert built[:2] == [(3, 2, 2.0, "float64", 1), (5, 3)]


def test_a_noisy_backward_giving_b_sigma_a_gradient_in_mean_weights_mode_is_told_no_part():
    from qlearn.teaching.exercises import rainbow

    rainbow.noisy_backward_matches_finite_differences(learners_noisy("b_sigma anyway"))
    message = told(rainbow.noisy_backward_in_mean_weights_mode, learners_noisy("b_sigma anyway"))
    assert message.startswith("grads for b_sigma: mine [") and message.endswith(
        f"] vs reference [0.0, 0.0]; {MODE}"
    )


# --- targets.py: the Bellman targets and the tabular step ----------------------------------

MASK = "a terminated step still earns its reward: (1 - terminated) masks only the bootstrap"
ARGMAX = "np.argmax gives the best action's index; the target needs its value: max over actions"
MEAN = "that is the mean over actions (Expected SARSA with epsilon 1); take the max"


def learners_td_target(mistake=None):
    def td_target(reward, next_q, terminated, gamma):
        next_q, alive = np.asarray(next_q), 1 - np.asarray(terminated, float)
        value = {
            "argmax": lambda: next_q.argmax(-1),
            "mean": lambda: next_q.mean(-1),
            "max of all": lambda: next_q.max(),
            "max of axis 0": lambda: next_q.max(0),
        }.get(mistake, lambda: next_q.max(-1))()
        if mistake == "no mask":
            return reward + gamma * value
        if mistake == "mask all":
            return alive * (reward + gamma * value)
        if mistake == "no gamma":
            return reward + alive * value
        return reward + gamma * alive * value + (mistake == "plus one")

    return td_target


@pytest.mark.parametrize(
    "mistake, told_",
    [
        ("argmax", f"td_target(-1, [1, 3, 2], False, 0.9): mine -0.1 vs reference 1.7; {ARGMAX}"),
        ("mean", f"td_target(-1, [1, 3, 2], False, 0.9): mine 0.8 vs reference 1.7; {MEAN}"),
        (
            "no gamma",
            "td_target(-1, [1, 3, 2], False, 0.9): mine 2.0 vs reference 1.7; multiply the "
            "bootstrap by gamma",
        ),
        (
            "plus one",
            "td_target(-1, [1, 3, 2], False, 0.9): mine 2.7 vs reference 1.7; -1 + 0.9 * max(1, "
            "3, 2)",
        ),
        (
            "no mask",
            "td_target(3, [1e6, 2e6], terminated=True, 0.99): mine 1980003.0 vs reference 3.0; "
            f"{BOOTSTRAP}",
        ),
        (
            "mask all",
            f"td_target(3, [1e6, 2e6], terminated=True, 0.99): mine 0.0 vs reference 3.0; {MASK}",
        ),
        (
            "max of all",
            "a batch of two transitions: mine [3.0, 2.0] vs reference [1.75, 2.0]; one target per "
            "row: max over the last axis (axis=-1)",
        ),
        (
            "max of axis 0",
            "a batch of two transitions: mine [3.0, 0.75] vs reference [1.75, 2.0]; one target "
            "per row: max over the last axis (axis=-1)",
        ),
    ],
)
def test_each_wrong_td_target_is_told_its_hand_worked_numbers(mistake, told_):
    from qlearn.teaching.exercises import targets

    assert first_failure(targets.CHECKS["td_target"], learners_td_target(mistake)) == told_


def test_a_td_target_wrong_only_on_a_terminated_row_or_a_time_limit_is_told_the_row():
    from qlearn.teaching.exercises import targets

    def on_row_1(reward, next_q, terminated, gamma):
        y = learners_td_target()(reward, next_q, terminated, gamma)
        return y + np.asarray(terminated, float) * (np.ndim(reward) > 0)

    assert told(targets.td_target_does_not_bootstrap_terminal, on_row_1) == (
        "a batch whose second row is terminated: mine [11.0, -1.0] vs reference [11.0, -2.0]; "
        "row 1 (terminated) differs; row 0 (not terminated) agrees: row 0: 1 + 0.5 * 20; row "
        "1: just r"
    )

    def at_a_time_limit(reward, next_q, terminated, gamma):
        y = learners_td_target()(reward, next_q, terminated, gamma)
        return y + (np.ndim(reward) == 0 and next_q[0] == 2.0)

    assert told(targets.td_target_truncated_bootstraps, at_a_time_limit) == (
        "td_target(1, [2, 5], terminated=False, 0.9): mine 6.5 vs reference 5.5; 1 + 0.9 * 5"
    )


def test_the_truncated_check_tells_each_target_mistake_its_hint():
    from qlearn.teaching.exercises import targets

    start = "td_target(1, [2, 5], terminated=False, 0.9): mine "
    for mistake, hint in [
        ("argmax", ARGMAX),
        ("mean", MEAN),
        ("no gamma", "multiply the bootstrap by gamma"),
    ]:
        message = told(targets.td_target_truncated_bootstraps, learners_td_target(mistake))
        assert message.startswith(start) and message.endswith(f"; {hint}")
    terminal = "a batch whose second row is terminated: mine "
    for mistake, hint in [
        ("argmax", ARGMAX),
        ("mean", MEAN),
        ("no gamma", "multiply the bootstrap by gamma"),
    ]:
        message = told(targets.td_target_does_not_bootstrap_terminal, learners_td_target(mistake))
        assert message.startswith(terminal) and message.endswith(f"; {hint}"), message


# --- targets.py, mutation pass h-mut19: each scenario's what, rows and hint word for word ---


def wrong_on_call(answer, k, wrong):
    """``answer`` (a library function) with its ``k``-th call (from 0) returning
    ``wrong(*args, right=...)`` instead."""
    calls = []

    def learners(*args, **kwargs):
        calls.append(args)
        right = answer(*args, **kwargs)
        return wrong(*args, right=right, **kwargs) if len(calls) == k + 1 else right

    return learners


def plus(delta):
    return lambda *args, right, **kwargs: right + np.asarray(delta)


def mean_unmasked(reward, next_q, *rest, right):
    return reward + rest[-1] * np.asarray(next_q).mean(-1)


def td_target_message(k, wrong):
    from qlearn import bellman
    from qlearn.teaching.exercises import targets

    check = [targets.td_target_hand_worked, targets.td_target_does_not_bootstrap_terminal][k > 1]
    return told(check, wrong_on_call(bellman.td_target, k % 2, wrong))


@pytest.mark.parametrize(
    "k, wrong, told_",
    [
        (
            1,
            plus([0.5, 0.0]),
            "a batch of two transitions: mine [2.25, 2.0] vs reference [1.75, 2.0]; row 0 "
            "differs; row 1 agrees: r + gamma max_a' Q(s', a'), row by row",
        ),
        # the batch's mean is (0.5 + 1.5) / 2 = 1, (4 - 1) / 2 = 1.5: 1 + 0.5, 0 + 0.75
        (
            1,
            mean_unmasked,
            f"a batch of two transitions: mine [1.5, 0.75] vs reference [1.75, 2.0]; {MEAN}",
        ),
        # argmax over the last axis: [1, 0], so 1 + 0.5 * 1, 0 + 0.5 * 0
        (
            1,
            lambda r, next_q, done, gamma, right: r + gamma * next_q.argmax(-1),
            f"a batch of two transitions: mine [1.5, 0.0] vs reference [1.75, 2.0]; {ARGMAX}",
        ),
        # r alone, no bootstrap on a batch with no terminated row: no inverted-mask hint
        (
            1,
            lambda r, *rest, right: r,
            "a batch of two transitions: mine [1.0, 0.0] vs reference [1.75, 2.0]; row 0, row 1 "
            "differ: r + gamma max_a' Q(s', a'), row by row",
        ),
        (
            2,
            plus(0.5),
            "td_target(3, [1e6, 2e6], terminated=True, 0.99): mine 3.5 vs reference 3.0; a "
            "terminated transition's target is its reward r alone",
        ),
        # 3 + 0.99 * (1e6 + 2e6) / 2
        (
            2,
            mean_unmasked,
            "td_target(3, [1e6, 2e6], terminated=True, 0.99): mine 1485003.0 vs reference 3.0; a "
            "terminated transition's target is its reward r alone",
        ),
        # means 10.25 and 5.75: 1 + 0.5 * 10.25, -2 + 0.5 * 5.75
        (
            3,
            mean_unmasked,
            "a batch whose second row is terminated: mine [6.125, 0.875] vs reference [11.0, "
            "-2.0]; row 0 (not terminated), row 1 (terminated) differ: row 0: 1 + 0.5 * 20; row "
            "1: just r",
        ),
        # bootstraps where terminated: 1 + 0, -2 + 0.5 * 10
        (
            3,
            lambda r, next_q, done, gamma, right: r + gamma * done * next_q.max(-1),
            "a batch whose second row is terminated: mine [1.0, 3.0] vs reference [11.0, -2.0]; "
            "mask with (1 - terminated), not terminated",
        ),
        (
            3,
            lambda r, next_q, done, gamma, right: (1 - done) * (r + gamma * next_q.max(-1)),
            "a batch whose second row is terminated: mine [11.0, 0.0] vs reference [11.0, -2.0]; "
            f"{MASK}",
        ),
    ],
)
def test_each_td_target_scenario_tells_its_what_rows_and_hint_word_for_word(k, wrong, told_):
    assert td_target_message(k, wrong) == told_


def test_a_td_target_that_masks_with_not_terminated_passes_the_checks_bool_batch():
    from qlearn.teaching.exercises import targets

    def with_invert(reward, next_q, terminated, gamma):
        return reward + gamma * ~np.asarray(terminated) * np.max(next_q, -1)

    targets.td_target_hand_worked(with_invert)  # ~ on a float array would raise TypeError


def double_message(k, wrong):
    from qlearn import bellman
    from qlearn.teaching.exercises import targets

    answer = wrong_on_call(bellman.double_td_target, k, wrong)
    return told(targets.double_td_target_online_chooses_target_values, answer)


def test_each_double_td_target_scenario_and_mistake_is_told_word_for_word():
    start = "double_td_target on two rows: mine "
    assert double_message(0, plus([0.0, 0.5])) == (
        f"{start}[2.5, 0.5] vs reference [2.5, 0.0]; row 1 differs; row 0 agrees: y = r + gamma "
        "next_q_target[a'] with a' = argmax of next_q_online"
    )

    def online_values(r, online, target, done, gamma, right):
        return r + gamma * online.max(1)

    assert double_message(0, online_values) == (
        f"{start}[1.5, 1.5] vs reference [2.5, 0.0]; the online net chose a' and also valued it: "
        "value a' with next_q_target[a']"
    )
    rows = np.arange(2)  # target's argmax: [1, 0]; online there: [0, 0]

    def swapped(r, online, target, done, gamma, right):
        return r + gamma * online[rows, target.argmax(1)]

    assert double_message(0, swapped) == (
        f"{start}[1.0, 1.0] vs reference [2.5, 0.0]; the roles are swapped: next_q_online "
        "chooses (argmax), next_q_target values"
    )
    start = "a terminated transition: mine "
    assert double_message(1, plus(0.5)) == (
        f"{start}2.5 vs reference 2.0; a terminated transition's target is its reward r alone"
    )

    def unmasked(r, online, target, done, gamma, right):  # online picks 0, target values it 3
        return r + gamma * target[online.argmax()]

    assert double_message(1, unmasked) == f"{start}3.5 vs reference 2.0; {BOOTSTRAP}"
    assert (
        double_message(1, lambda *args, right: 0.0 * right)
        == f"{start}0.0 vs reference 2.0; {MASK}"
    )


def learners_q_update(mistake=None, on_call=0):
    """Tabular Q-learning's step, with ``mistake`` planted on its ``on_call``-th call."""
    calls = []

    def q_update(q, state, action, reward, next_state, terminated, alpha, gamma):
        calls.append(state)
        wrong = mistake if len(calls) == on_call + 1 else None
        s, s_next = np.atleast_1d(state), np.atleast_1d(next_state)
        bootstrap = {
            "from Q(s, .)": lambda: q[tuple(s)].max(),
            "table mean, unmasked": lambda: q.mean(),
        }.get(wrong, lambda: q[tuple(s_next)].max())()
        alive = 1 if wrong == "table mean, unmasked" else 1 - terminated
        y = reward + gamma * alive * bootstrap
        td_error = y - q[tuple(s) + (action,)]
        q[tuple(s) + (action,)] += alpha * (y if wrong == "alpha * y" else td_error)
        if wrong == "row 2 moves":
            q[2, 0] += 0.5
        if wrong == "cell moves too":
            q[tuple(s) + (1,)] += 0.5
        return td_error + (wrong == "error off")

    return q_update


@pytest.mark.parametrize(
    "mistake, on_call, told_",
    [
        (
            "error off",
            0,
            "the returned TD error: mine 3.6 vs reference 2.6; y - Q(s, a) = 1 + 0.9 * 4 - 2, "
            "measured before the update",
        ),
        # y = 1 + 0.9 * max(0, 2) = 2.8, td_error = 2.8 - 2
        (
            "from Q(s, .)",
            0,
            "the returned TD error: mine 0.8 vs reference 2.6; bootstrap from the next state's "
            "row Q(s', .), not Q(s, .)",
        ),
        (
            "row 2 moves",
            0,
            "the table after the update: mine [[0.0, 2.65], [4.0, 2.0], [0.5, 0.0]] vs reference "
            "[[0.0, 2.65], [4.0, 2.0], [0.0, 0.0]]; row 2 differs; row 0 (s), row 1 (s') agree: "
            "only Q(0, 1) moves: 2 + alpha * td_error = 2 + 0.25 * 2.6",
        ),
        # Q(0, 1) <- 2 + 0.25 * 4.6 = 3.15
        (
            "alpha * y",
            0,
            "the table after the update: mine [[0.0, 3.15], [4.0, 2.0], [0.0, 0.0]] vs reference "
            "[[0.0, 2.65], [4.0, 2.0], [0.0, 0.0]]; add alpha * (y - Q(s, a)), not alpha * y",
        ),
        (
            "cell moves too",
            1,
            "Q((0, 1), .) after a terminated step on a grid: mine [-0.5, 0.5] vs reference [-0.5, "
            "0.0]; 0 + 0.5 * (-1 - 0)",
        ),
        # the 2x2x2 table's mean is (6 + 1) / 8: 0.5 * (-1 + 0.9 * 0.875)
        (
            "table mean, unmasked",
            1,
            "Q((0, 1), .) after a terminated step on a grid: mine [-0.10625, 0.0] vs reference "
            "[-0.5, 0.0]; 0 + 0.5 * (-1 - 0)",
        ),
    ],
)
def test_each_q_update_scenario_tells_its_what_rows_and_hint_word_for_word(
    mistake, on_call, told_
):
    from qlearn.teaching.exercises import targets

    assert told(targets.q_update_hand_worked, learners_q_update(mistake, on_call)) == told_


def test_a_q_update_that_masks_the_whole_step_is_told_a_terminated_step_earns_r():
    from qlearn import bellman
    from qlearn.teaching.exercises import targets

    def mask_all(q, state, action, reward, next_state, terminated, alpha, gamma):
        if not terminated:
            return bellman.q_update(q, state, action, reward, next_state, False, alpha, gamma)
        return 0.0

    assert told(targets.q_update_hand_worked, mask_all) == (
        "Q((0, 1), .) after a terminated step on a grid: mine [0.0, 0.0] vs reference [-0.5, "
        f"0.0]; {MASK}"
    )


JUST_R = "a terminated transition's target is its reward r alone"
SARSA_TAKEN = "SARSA values the action actually taken next, Q(s', a'), not "
SARSA_BATCH = "a batch: actions [0, 1], the second row terminated: mine "


@pytest.mark.parametrize(
    "k, wrong, told_",
    [
        # the mean of [-5, -2, -2, -9] is -4.5
        (
            0,
            lambda r, next_q, *rest, right: r + next_q.mean(),
            "sarsa_target(-1, [-5, -2, -2, -9], next_action=3, False, 1): mine -5.5 vs reference "
            f"-10.0; {SARSA_TAKEN}the mean over actions",
        ),
        (1, plus(0.5), f"the same, terminated: mine -0.5 vs reference -1.0; {JUST_R}"),
        (1, lambda *args, right: 0.0, f"the same, terminated: mine 0.0 vs reference -1.0; {MASK}"),
        (
            2,
            plus([0.0, 0.5]),
            f"{SARSA_BATCH}[0.5, 1.5] vs reference [0.5, 1.0]; row 1 (terminated) differs; row 0 "
            "(not terminated) agrees: row 0: 0 + 0.5 * Q(s', 0) = 0.5 * 1; row 1: just r",
        ),
        (
            2,
            lambda r, next_q, a, done, gamma, right: r + gamma * (1 - done) * next_q.max(-1),
            f"{SARSA_BATCH}[1.0, 1.0] vs reference [0.5, 1.0]; {SARSA_TAKEN}the max (that is "
            "Q-learning)",
        ),
        (
            2,
            lambda r, next_q, a, done, gamma, right: r + gamma * next_q[[0, 1], a],
            f"{SARSA_BATCH}[0.5, 3.0] vs reference [0.5, 1.0]; {BOOTSTRAP}",
        ),
        # next_q[:, a] is [[1, 2], [3, 4]]; its row means 1.5 and 3.5
        (
            2,
            lambda r, next_q, a, done, gamma, right: (
                r + gamma * (1 - done) * next_q[:, a].mean(-1)
            ),
            f"{SARSA_BATCH}[0.75, 1.0] vs reference [0.5, 1.0]; one action per row: row i takes "
            "next_q[i, next_action[i]]",
        ),
        # row means 1.5 and 3.5, not masked: 0 + 0.75, 1 + 1.75
        (
            2,
            mean_unmasked,
            f"{SARSA_BATCH}[0.75, 2.75] vs reference [0.5, 1.0]; row 0 (not terminated), row 1 "
            "(terminated) differ: row 0: 0 + 0.5 * Q(s', 0) = 0.5 * 1; row 1: just r",
        ),
    ],
)
def test_each_sarsa_target_scenario_tells_its_what_rows_and_hint_word_for_word(k, wrong, told_):
    from qlearn import bellman
    from qlearn.teaching.exercises import targets

    answer = wrong_on_call(bellman.sarsa_target, k, wrong)
    assert told(targets.sarsa_target_hand_worked, answer) == told_


def test_an_expected_sarsa_target_off_when_terminated_is_told_a_terminated_target_is_r():
    from qlearn import bellman
    from qlearn.teaching.exercises import targets

    answer = wrong_on_call(bellman.expected_sarsa_target, 1, plus(0.5))
    assert told(
        targets.expected_sarsa_target_hand_worked, answer, bellman.epsilon_greedy_probs
    ) == (f"the same, terminated: mine -0.5 vs reference -1.0; {JUST_R}")


def learners_buffer(counts=None, weights=None, slot=None):
    """The library's prioritized buffer drawing, over its 300 batches of 32, each slot
    ``counts[i]`` times (in order), or its own draws; its weights (N P(i))^-beta / max,
    or ``weights(w)`` of the undivided w; ``slot``: one slot drawn in place of the first."""
    from qlearn.prioritized import PrioritizedReplayBuffer

    class Buffer(PrioritizedReplayBuffer):
        drawn = []

        def sample(self, batch_size, *, beta):
            idx = np.asarray(super().sample(batch_size, beta=beta).indices)
            if counts is not None:
                schedule = np.repeat(np.arange(6), counts)
                k = len(self.drawn)
                idx = schedule[k * batch_size : (k + 1) * batch_size]
            if slot is not None:
                idx = np.concatenate([[slot], idx[1:]])
            self.drawn.append(idx)
            w = (self.size * self.tree.values(np.minimum(idx, 5)) / self.tree.total) ** -beta
            w = w / w.max() if weights is None else weights(w)
            return self._batch(idx, w.astype(np.float32))

    return Buffer


FORMULA = "w_i = (N P(i))^(-beta), divided by the largest w in the batch"
P_OF_I = "[0.044, 0.115, 0.174, 0.264, 0.066, 0.337]"  # (|delta| + eps)^0.6, normalised


def test_a_sampler_4_standard_errors_off_on_one_slot_passes():
    # 9600 draws: P(i) 9600 = 420.1, 1103.3, 1672.3, 2534.7, 636.7, 3232.9, and 4 standard
    # errors of each slot's frequency, 4 sqrt(P (1 - P) / 9600), are 80.2, 125.0, 148.6,
    # 172.8, 97.5 and 185.2 draws, + 9.6 for the 1e-3: slot 3 drawn 182 times more and slot 0
    # 89 times less pass, at the edge of the bound
    within = [331, 1103, 1672, 2717, 637, 3140]
    memory.sampling_matches_priorities_and_weights_match_formula(learners_buffer(within))


def test_a_sampler_205_draws_off_on_one_slot_or_near_uniform_is_told_its_frequencies():
    beyond = [420, 1103, 1570, 2432, 637, 3438]  # slot 5: 205 draws over, 4 sigma is 195
    message = told(
        memory.sampling_matches_priorities_and_weights_match_formula, learners_buffer(beyond)
    )
    assert message == (
        "sampling frequencies mine [0.044, 0.115, 0.164, 0.253, 0.066, 0.358] vs reference P(i) "
        f"{P_OF_I}"
    )
    # uniform is within 4 sqrt((1/6)(5/6) / 9600) + 1e-3 of 1/6 on every slot: 155.7 draws
    # of 1600; 155 more on one slot is uniform still, 165 is not
    check = memory.sampling_matches_priorities_and_weights_match_formula
    uniform = told(check, learners_buffer([1755] + [1569] * 5))
    assert uniform == (
        "sampling frequencies mine [0.183, 0.163, 0.163, 0.163, 0.163, 0.163] vs reference "
        f"P(i) {P_OF_I} (yours draw uniformly: find each stratified prefix mass u in self.tree)"
    )
    assert told(check, learners_buffer([1765] + [1567] * 5)) == (
        "sampling frequencies mine [0.184, 0.163, 0.163, 0.163, 0.163, 0.163] vs reference "
        f"P(i) {P_OF_I}"
    )


def test_a_sampler_that_never_draws_a_slot_or_whose_weights_round_is_told_or_passes():
    check = memory.sampling_matches_priorities_and_weights_match_formula
    assert told(check, learners_buffer([1000, 2000, 2000, 2600, 2000, 0])) == (
        "sampling frequencies mine [0.104, 0.208, 0.208, 0.271, 0.208, 0.0] vs reference P(i) "
        f"{P_OF_I}"
    )
    # float32 weights may be a few 1e-6 off the float64 formula: 1e-5 relative is allowed
    check(learners_buffer(weights=lambda w: w / w.max() * (1 - 3e-6)))


def test_a_sampler_that_draws_an_empty_slot_is_told_which():
    message = told(
        memory.sampling_matches_priorities_and_weights_match_formula, learners_buffer(slot=6)
    )
    assert message == "sampled slot 6; only 0-5 are filled"


@pytest.mark.parametrize(
    "weights, hint",
    [
        (lambda w: w, f"{FORMULA}: yours are not divided by it"),
        (lambda w: w / w.sum(), f"{FORMULA}: yours divide by the sum"),
        (lambda w: w / w.mean(), f"{FORMULA}: yours divide by the mean"),
        (lambda w: w / w.min(), f"{FORMULA}: yours divide by the smallest"),
        (lambda w: w**-1 / (w**-1).max(), f"{FORMULA}: yours have +beta"),
        (
            lambda w: w ** (1 / 0.4) / (w ** (1 / 0.4)).max(),
            f"{FORMULA}: yours have no exponent beta",
        ),
        (lambda w: 0.5 * w / w.max(), FORMULA),
    ],
)
def test_each_wrong_importance_weight_is_told_its_hint_and_the_slots_drawn(weights, hint):
    answer = learners_buffer(weights=weights)
    message = told(memory.sampling_matches_priorities_and_weights_match_formula, answer)
    first = answer.drawn[0][:6].tolist()
    assert message.startswith(f"weights of a batch drawing slots {first}..., entries ")
    assert message.endswith(f"; {hint}")


@pytest.mark.parametrize(
    "answer, told_",
    [
        (
            lambda r, online, target, done, g: r + g * (1 - np.asarray(done)) * target.max(-1),
            "double_td_target on two rows: mine [4.5, 5.0] vs reference [2.5, 0.0]; a' = argmax "
            "of next_q_online: yours lets next_q_target choose (its max, plain DQN's target)",
        ),
        (
            lambda r, online, target, done, g: r + g * (1 - np.asarray(done)) * online.max(-1),
            "double_td_target on two rows: mine [1.5, 1.5] vs reference [2.5, 0.0]; the online "
            "net chose a' and also valued it: value a' with next_q_target[a']",
        ),
        (
            lambda r, online, target, done, g: (
                r
                + g
                * np.take_along_axis(
                    np.atleast_2d(online), np.atleast_2d(target).argmax(-1)[:, None], -1
                ).reshape(np.shape(r))
            ),
            "double_td_target on two rows: mine [1.0, 1.0] vs reference [2.5, 0.0]; the roles are "
            "swapped: next_q_online chooses (argmax), next_q_target values",
        ),
        (
            lambda r, online, target, done, g: r + g * online.argmax(-1),
            "double_td_target on two rows: mine [1.0, 1.5] vs reference [2.5, 0.0]; np.argmax "
            "gives the best action's index; it needs its value: max over actions",
        ),
        (
            lambda r, online, target, done, g: r + g * target.min(-1),
            "double_td_target on two rows: mine [2.5, 0.0] vs reference [2.5, 0.0]",
        ),
    ],
)
def test_each_wrong_double_target_is_told_its_hand_worked_numbers(answer, told_):
    from qlearn.bellman import double_td_target
    from qlearn.teaching.exercises import targets

    targets.double_td_target_online_chooses_target_values(double_td_target)
    if told_.endswith("[2.5, 0.0]"):  # right on the batch (min = the online's pick here)
        message = told(targets.double_td_target_online_chooses_target_values, answer)
        assert message == (
            "a terminated transition: mine 3.5 vs reference 2.0; a terminated s' has no future: "
            "multiply the bootstrap by (1 - terminated)"
        )
        return
    assert told(targets.double_td_target_online_chooses_target_values, answer) == told_


def test_a_q_update_is_told_what_it_returned_and_which_row_it_moved():
    from qlearn.bellman import q_update
    from qlearn.teaching.exercises import targets

    def returning(value):
        def answer(q, s, a, **step):
            td_error = q_update(q, s, a, **step)
            return value(td_error, q[s + (a,)] if isinstance(s, tuple) else q[s, a])

        return answer

    start = "the returned TD error: mine "
    for value, hint in [
        (
            lambda d, q: d - 0.65,  # y - Q after the update: 4.6 - 2.65
            "return y - Q(s, a) measured before the update, not after",
        ),
        (lambda d, q: 0.25 * d, "return the TD error y - Q(s, a), not alpha times it"),
        (lambda d, q: d + 2.0, "return the TD error y - Q(s, a), not the target y"),
        (lambda d, q: q, "return the TD error y - Q(s, a), not the new Q(s, a)"),
        (lambda d, q: d + 1.0, "y - Q(s, a) = 1 + 0.9 * 4 - 2, measured before the update"),
    ]:
        message = told(targets.q_update_hand_worked, returning(value))
        assert message.startswith(start) and message.endswith(f"; {hint}"), message

    def to_y(q, s, a, reward, next_state, terminated, alpha, gamma):
        y = reward + gamma * (not terminated) * q[next_state].max()
        d = y - q[s][a]
        q[s][a] = y
        return d

    assert told(targets.q_update_hand_worked, to_y) == (
        "the table after the update: mine [[0.0, 4.6], [4.0, 2.0], [0.0, 0.0]] vs reference "
        "[[0.0, 2.65], [4.0, 2.0], [0.0, 0.0]]; move Q(s, a) by alpha * (y - Q(s, a)), not "
        "all the way to y"
    )

    def untouched(q, s, a, **step):
        return q_update(q.copy(), s, a, **step)

    assert told(targets.q_update_hand_worked, untouched) == (
        "the table after the update: mine [[0.0, 2.0], [4.0, 2.0], [0.0, 0.0]] vs reference "
        "[[0.0, 2.65], [4.0, 2.0], [0.0, 0.0]]; q did not change: update the table in place "
        "(q[s + (a,)] += ...)"
    )

    def grid_bootstraps(q, s, a, reward, next_state, terminated, alpha, gamma):
        return q_update(
            q,
            s,
            a,
            reward=reward,
            next_state=next_state,
            terminated=False,
            alpha=alpha,
            gamma=gamma,
        )

    assert told(targets.q_update_hand_worked, grid_bootstraps) == (
        "Q((0, 1), .) after a terminated step on a grid: mine [2.2, 0.0] vs reference [-0.5, "
        f"0.0]; {BOOTSTRAP}"
    )


def test_each_wrong_sarsa_target_is_told_its_hand_worked_numbers():
    from qlearn.teaching.exercises import targets

    taken = "SARSA values the action actually taken next, Q(s', a'), not "
    start = "sarsa_target(-1, [-5, -2, -2, -9], next_action=3, False, 1): mine "
    for value, hint in [
        (lambda q, a: q.max(-1), taken + "the max (that is Q-learning)"),
        (lambda q, a: q.mean(-1), taken + "the mean over actions"),
        (lambda q, a: a, taken + "next_action itself: index next_q with it"),
        (lambda q, a: q.min(-1) + 1, "-1 + Q(s', 3) = -1 - 9"),
    ]:

        def answer(reward, next_q, next_action, terminated, gamma, value=value):
            return reward + gamma * (1 - np.asarray(terminated, float)) * value(
                next_q, next_action
            )

        message = told(targets.sarsa_target_hand_worked, answer)
        assert message.startswith(start) and message.endswith(f"; {hint}"), message

    def taken_value(next_q, next_action):
        return np.take_along_axis(np.atleast_2d(next_q), np.atleast_2d(next_action).T, -1)[:, 0]

    def unmasked(reward, next_q, next_action, terminated, gamma):
        return reward + gamma * taken_value(next_q, next_action).reshape(np.shape(reward))

    assert told(targets.sarsa_target_hand_worked, unmasked) == (
        f"the same, terminated: mine -10.0 vs reference -1.0; {BOOTSTRAP}"
    )


def test_each_wrong_expected_sarsa_is_told_its_hand_worked_numbers():
    from qlearn.bellman import epsilon_greedy_probs, expected_sarsa_target
    from qlearn.teaching.exercises import targets

    def probs(wrong):
        return lambda q, epsilon: np.asarray(wrong, float)

    start = "epsilon_greedy_probs([-5, -2, -2, -9], 0.1): mine "
    for wrong, hint in [
        (
            [0.025, 0.925, 0.925, 0.025],
            "1 - epsilon goes once, split evenly between the tied maxima (yours gives it to each)",
        ),
        (
            [0.025, 0.925, 0.025, 0.025],
            "the tied maxima share 1 - epsilon evenly (yours gives it to the first)",
        ),
        (
            [0.05, 0.45, 0.45, 0.05],
            "epsilon / n_actions goes to every action, the greedy ones included",
        ),
        (
            [0.0, 0.5, 0.5, 0.0],
            "0.1 / 4 to every action, and 1 - 0.1 split evenly between the two tied maxima",
        ),
    ]:
        message = told(
            targets.expected_sarsa_target_hand_worked, expected_sarsa_target, probs(wrong)
        )
        assert message.startswith(start) and message.endswith(f"; {hint}"), message
    pi_hint = "the expectation of Q(s', .) under the epsilon-greedy pi"
    start = "expected_sarsa_target(-1, [-5, -2, -2, -9], False, 1, epsilon=0.1): mine "
    for value, hint in [
        (lambda q: q.max(), f"{pi_hint}: yours is the max (pi greedy, epsilon 0)"),
        (lambda q: q.mean(), f"{pi_hint}: yours is the mean (pi uniform, epsilon 1)"),
        (lambda q: q.sum(), f"{pi_hint}: weight each Q(s', a) by pi(a | s')"),
        (
            lambda q: np.dot([0.025, 0.925, 0.925, 0.025], q),
            f"{pi_hint}: the tied maxima share 1 - epsilon (yours gives it to each)",
        ),
        (lambda q: q.min(), pi_hint),
    ]:

        def answer(reward, next_q, terminated, gamma, epsilon, value=value):
            return reward + gamma * (1 - float(terminated)) * value(np.asarray(next_q))

        message = told(targets.expected_sarsa_target_hand_worked, answer, epsilon_greedy_probs)
        assert message.startswith(start) and message.endswith(f"; {hint}"), message

    def unmasked(reward, next_q, terminated, gamma, epsilon):
        return expected_sarsa_target(reward, next_q, False, gamma, epsilon)

    assert told(targets.expected_sarsa_target_hand_worked, unmasked, epsilon_greedy_probs) == (
        f"the same, terminated: mine -3.25 vs reference -1.0; {BOOTSTRAP}"
    )

    def masks_all(reward, next_q, terminated, gamma, epsilon):
        return (1 - terminated) * expected_sarsa_target(reward, next_q, terminated, gamma, epsilon)

    assert told(targets.expected_sarsa_target_hand_worked, masks_all, epsilon_greedy_probs) == (
        f"the same, terminated: mine -0.0 vs reference -1.0; {MASK}"
    )


# --- features.py and traces.py: one hint per number ------------------------------------------


def but(right, when, wrong):
    """``right``'s answer, but ``wrong(answer, *args)`` where ``when(*args)``."""

    def answer(*args, **kwargs):
        out = right(*args, **kwargs)
        return wrong(out, *args) if when(*args) else out

    return answer


def test_each_tile_cells_check_tells_its_point_and_hint():
    from qlearn.teaching.exercises import features
    from qlearn.tiles import tile_cells

    def at(point):
        return lambda obs, *rest: np.allclose(obs, point)

    zero = but(tile_cells, at([0.3, 0.6]), lambda out, *a: 0 * out)
    assert told(features.tile_cells_hand_worked, zero) == (
        "tile_cells((0.3, 0.6)) on [0, 1] x [0, 2], 2 x 2 tiles, 4 tilings: mine [[0.0, 0.0], "
        "[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]] vs reference [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], "
        "[1.0, 0.0]]; tiling t is shifted by (t * (2i + 1) mod n) / n of a tile in dimension i, "
        "so tilings 1 and 3 differ: (1, 3) and (3, 1) quarter tiles"
    )
    zero = but(tile_cells, at([0.5, 1.0]), lambda out, *a: 0 * out)
    assert told(features.tile_cells_edges_floor, zero) == (
        "tile_cells((0.5, 1.0)), on tiling 0's edge: mine [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], "
        "[0.0, 0.0]] vs reference [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]; floor, not "
        "round: fine (4, 4), (4 + offset) // 4 = 1 in every tiling"
    )
    ones = but(tile_cells, at([0.49, 0.99]), lambda out, *a: 0 * out + 1)
    assert told(features.tile_cells_edges_floor, ones) == (
        "tile_cells((0.49, 0.99)), just below it: mine [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0], "
        "[1.0, 1.0]] vs reference [[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]; floor, not "
        "round: fine (3.92, 3.96) -> (3, 3)"
    )
    zero = but(tile_cells, at([-5.0, 7.0]), lambda out, *a: 0 * out)
    assert told(features.tile_cells_clip_outside, zero) == (
        "tile_cells((-5, 7)), outside the box: mine [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], "
        "[0.0, 0.0]] vs reference [[0.0, 2.0], [0.0, 2.0], [0.0, 2.0], [0.0, 2.0]]; clip obs "
        "into [low, high] first: (-5, 7) is coded as (0, 2)"
    )


def test_each_semi_gradient_and_tdc_number_is_told_its_hint():
    from qlearn.linear import semi_gradient_update
    from qlearn.off_policy import tdc_step
    from qlearn.teaching.exercises import features

    always = lambda *args, **kwargs: True  # noqa: E731
    plus_one = but(semi_gradient_update, always, lambda out, *a: out + 1)
    assert told(features.semi_gradient_update_hand_worked, plus_one) == (
        "the returned TD error: mine -23.0 vs reference -24.0; y - q(s, a), before the update"
    )

    def moved(out, w, *rest):
        w[0, 0] += 1
        return out

    assert told(
        features.semi_gradient_update_hand_worked, but(semi_gradient_update, always, moved)
    ) == (
        "w after the update, row 0 of 2: mine [1.0, 1.0, 2.0, 3.0, 4.0, 5.0] vs reference [0.0, "
        "1.0, 2.0, 3.0, 4.0, 5.0]; only action 1's active weights move, each by alpha * delta "
        "(x is 1 there)"
    )

    def fancy(w, active, action, y, alpha):  # w[a, active] += adds once per distinct index
        td_error = y - w[action, active].sum()
        w[action, active] += alpha * td_error
        return td_error

    features.semi_gradient_update_hand_worked(fancy)
    assert told(features.semi_gradient_update_repeated_index, fancy) == (
        "w after an update with active = [3, 3]: mine [[0.0, 0.0, 0.0, 0.25]] vs reference "
        "[[0.0, 0.0, 0.0, 0.5]]; w[a, active] += ... adds once per distinct index; np.add.at "
        "adds once per entry"
    )
    assert told(features.tdc_step_hand_worked, but(tdc_step, always, lambda out, *a: out + 1)) == (
        "the returned delta: mine 2.0 vs reference 1.0; r + gamma w . x' - w . x"
    )

    def nudge(name):
        def wrong(out, w, u, *rest):
            {"w": w, "u": u}[name][1] += 1
            return out

        return but(tdc_step, always, wrong)

    assert told(features.tdc_step_hand_worked, nudge("w")) == (
        "w after one TDC step: mine [1.2, 2.95] vs reference [1.2, 1.95]; the correction is - "
        "gamma * x(s') * (x(s) . u), with u before its update"
    )
    assert told(features.tdc_step_hand_worked, nudge("u")) == (
        "u after one TDC step: mine [1.0, 1.0] vs reference [1.0, 0.0]; u += beta * rho * "
        "(delta - x . u) * x: rho weights both updates"
    )


TRACES_BOOTSTRAP = "a terminated S_{t+m} has no future: multiply the bootstrap by (1 - terminated)"


def test_each_n_step_return_number_is_told_its_hint():
    from qlearn.returns import n_step_return
    from qlearn.teaching.exercises import traces

    plus_one = but(n_step_return, lambda rewards, *a: len(rewards) == 3, lambda out, *a: out + 1)
    assert told(traces.n_step_return_hand_worked, plus_one) == (
        "n_step_return([1, -2, 3], bootstrap=10, terminated=False, gamma=0.9): mine 9.92 vs "
        "reference 8.92; the first reward is not discounted (gamma^0), the bootstrap gets "
        "gamma^m, m = 3"
    )

    def never_terminated(rewards, bootstrap, terminated, gamma):
        return n_step_return(rewards, bootstrap, False, gamma)

    assert told(traces.n_step_return_at_episode_ends, never_terminated) == (
        "two rewards, then a terminal state: mine 809999.2 vs reference -0.8; " + TRACES_BOOTSTRAP
    )

    def gamma_cubed(rewards, bootstrap, terminated, gamma):
        ret = sum(gamma**k * r for k, r in enumerate(rewards))
        return ret + (not terminated) * gamma ** max(len(rewards), 3) * bootstrap

    traces.n_step_return_hand_worked(gamma_cubed)
    assert told(traces.n_step_return_at_episode_ends, gamma_cubed) == (
        "two rewards, then a time limit (terminated=False): mine 2.845 vs reference 3.25; "
        "gamma^m with m the number of rewards given (2 here), not n"
    )


def test_each_backward_step_number_is_told_its_hint():
    from qlearn.teaching.exercises import traces
    from qlearn.traces import backward_step

    def nudge(name, when=lambda *a: True):
        def answer(q, z, index, td_error, alpha, decay, trace):
            backward_step(q, z, index, td_error, alpha, decay, trace)
            if when(trace, td_error):
                {"q": q, "z": z}[name][0] += 1

        return answer

    assert told(traces.backward_step_hand_worked, nudge("q")) == (
        "Q after td_error = 2, alpha = 0.1, z = [0.5, 0 -> 1, 0.25]: mine [1.1, 0.2, 0.05] vs "
        "reference [0.1, 0.2, 0.05]; update Q with the marked trace, then decay: Q += alpha * "
        "td_error * z, z *= decay"
    )
    assert told(traces.backward_step_hand_worked, nudge("z")) == (
        "z after the step: mine [1.45, 0.9, 0.225] vs reference [0.45, 0.9, 0.225]; z *= decay "
        "(gamma * lam) after Q"
    )
    for trace, mine, value in (
        ("accumulating", 2.5, 1.5),
        ("replacing", 2.0, 1.0),
        ("dutch", 2.375, 1.375),
    ):
        wrong = nudge("z", lambda t, d, trace=trace: t == trace and d == 0.0)
        assert told(traces.backward_step_hand_worked, wrong) == (
            f"a {trace} trace of 0.5 on a revisit: mine {mine} vs reference {value}; "
            "accumulating: z += 1; replacing: z = 1; dutch: z = (1 - alpha) z + 1"
        )


def test_each_sarsa_lambda_number_is_told_its_hint():
    from qlearn.teaching.exercises import traces
    from qlearn.traces import sarsa_lambda_update

    def wrong(at, change):
        """The library's update, with ``change(q, z, td_error)`` after call number ``at``."""
        calls = []

        def answer(q, z, *step):
            td_error = sarsa_lambda_update(q, z, *step)
            calls.append(1)
            return change(q, z, td_error) if len(calls) == at else td_error

        return answer

    def bump(name):
        def change(q, z, td_error):
            {"q": q, "z": z}[name][0, 0] += 1
            return td_error

        return change

    cases = [
        (
            1,
            bump("z"),
            "z after the first step: mine [1.5, 0.0, 0.0] vs reference [0.5, 0.0, 0.0]; z *= "
            "gamma * lam",
        ),
        (
            2,
            lambda q, z, d: d + 1,
            f"the second TD error: mine 2.0 vs reference 1.0; {TRACES_BOOTSTRAP}",
        ),
        (
            2,
            bump("q"),
            "Q after the episode: mine [1.25, 0.5, 0.0] vs reference [0.25, 0.5, 0.0]; every "
            "entry moves by alpha * td_error * z: state 0 by 0.5 * 1 * 0.5",
        ),
        (
            2,
            bump("z"),
            "z after a terminated step: mine [[1.0], [0.0], [0.0]] vs reference [[0.0], [0.0], "
            "[0.0]]; clear the traces (z = 0)",
        ),
        (
            3,
            lambda q, z, d: d + 1,
            "TD error with a' = 1: mine 2.8 vs reference 1.8; SARSA bootstraps from Q(S', A') "
            "of the next action taken",
        ),
        (
            4,
            lambda q, z, d: d + 1,
            "TD error of a truncated step: mine 0.9 vs reference -0.1; a time limit keeps the "
            "bootstrap: only terminated zeroes gamma Q(S', A')",
        ),
        (
            4,
            bump("z"),
            "z after a truncated step: mine [[1.0, 0.0], [0.0, 0.0]] vs reference [[0.0, 0.0], "
            "[0.0, 0.0]]; clear the traces (z = 0)",
        ),
    ]
    for at, change, told_ in cases:
        assert told(traces.sarsa_lambda_update_hand_worked, wrong(at, change)) == told_


def learners_sarsa_lambda(bootstrap="next", masks=("terminated",), clears=None):
    """A learner's SARSA(lambda), written with a loop over every entry of the table (no
    broadcasting, no library code), with accumulating traces. ``bootstrap`` is the entry
    it bootstraps from: ``"next"`` Q(S', A'), ``"max"`` max_a Q(S', a), ``"here"``
    Q(S, A), ``"here, next action"`` Q(S, A'); ``masks`` the episode ends that drop the
    bootstrap, ``clears`` those after which the traces are set to 0 (both ends if None)."""
    clears = ("terminated", "truncated") if clears is None else clears

    def sarsa_lambda_update(q, z, s, a, reward, s_next, a_next, terminated, truncated, *rest):
        alpha, gamma, lam = rest
        ends = {"terminated": terminated, "truncated": truncated}
        entry = {
            "next": q[s_next, a_next],
            "max": max(q[s_next]),
            "here": q[s, a],
            "here, next action": q[s, a_next],
        }[bootstrap]
        masked = any(ends[end] for end in masks)
        td_error = reward + (0.0 if masked else gamma * entry) - q[s, a]
        z[s, a] += 1.0
        for i in np.ndindex(q.shape):
            q[i] += alpha * td_error * z[i]
            z[i] *= gamma * lam
        if any(ends[end] for end in clears):
            z[...] = 0.0
        return td_error

    return sarsa_lambda_update


def test_the_sarsa_lambda_check_passes_a_learner_looping_over_every_entry():
    from qlearn.teaching.exercises import traces

    traces.sarsa_lambda_update_hand_worked(learners_sarsa_lambda())


def test_a_sarsa_lambda_bootstrapping_from_any_other_entry_is_told_the_td_error():
    # Q = [[1, 3], [4, 2]], 0 -> 1 with r = 1, a' = 1, gamma = 0.9: 1 + 0.9 * Q(.) - Q(0, 0)
    from qlearn.teaching.exercises import traces

    for bootstrap, mine in (("max", 3.6), ("here", 0.9), ("here, next action", 2.7)):
        assert told(traces.sarsa_lambda_update_hand_worked, learners_sarsa_lambda(bootstrap)) == (
            f"TD error with a' = 1: mine {mine} vs reference 1.8; SARSA bootstraps from "
            "Q(S', A') of the next action taken"
        )


def test_a_sarsa_lambda_whose_time_limit_drops_the_bootstrap_is_told_so():
    # Q(0, 0) = 1.9 after the first step: 0 - 1.9 without the bootstrap, 0.9 * 2 - 1.9 with
    from qlearn.teaching.exercises import traces

    masked = learners_sarsa_lambda(masks=("terminated", "truncated"))
    assert told(traces.sarsa_lambda_update_hand_worked, masked) == (
        "TD error of a truncated step: mine -1.9 vs reference -0.1; a time limit keeps the "
        "bootstrap: only terminated zeroes gamma Q(S', A')"
    )


def test_a_sarsa_lambda_clearing_its_traces_at_one_end_only_is_told_at_the_other():
    from qlearn.teaching.exercises import traces

    # z = [0.5, 0 -> 1, 0] after the terminated step, decayed by 0.5 and kept
    only_truncated = learners_sarsa_lambda(clears=("truncated",))
    assert told(traces.sarsa_lambda_update_hand_worked, only_truncated) == (
        "z after a terminated step: mine [[0.25], [0.5], [0.0]] vs reference [[0.0], [0.0], "
        "[0.0]]; clear the traces (z = 0)"
    )
    # z(0, 0) = 0.45 after the first step of the second episode, then (0.45 + 1) * 0.45
    only_terminated = learners_sarsa_lambda(clears=("terminated",))
    assert told(traces.sarsa_lambda_update_hand_worked, only_terminated) == (
        "z after a truncated step: mine [[0.6525, 0.0], [0.0, 0.0]] vs reference [[0.0, 0.0], "
        "[0.0, 0.0]]; clear the traces (z = 0)"
    )


# --- __init__.py: expect_close's message, which_mistake, where_it_differs -------------------


def test_expect_close_passes_within_its_tolerances_and_not_beyond():
    from qlearn.teaching.exercises import expect_close

    expect_close(1.0 + 1e-7, 1.0, "x")  # rtol 1e-6
    expect_close(1e-10, 0.0, "x")  # atol 1e-9
    expect_close([np.nan, 1.0], [np.nan, 1.0], "x")  # NaN equals NaN
    for mine in (1.0 + 1e-5, 2e-9):
        with pytest.raises(AssertionError):
            expect_close(mine, 1.0 if mine > 1 else 0.0, "x")
    expect_close(1.05, 1.0, "x", rtol=0.1)
    expect_close(0.05, 0.0, "x", atol=0.1)
    with pytest.raises(AssertionError):  # [1, 1] is not [1], whatever broadcasting says
        expect_close([1.0, 1.0], [1.0], "x")


def test_expect_close_says_mine_vs_reference_then_the_named_mistake_or_the_hint():
    from qlearn.teaching.exercises import expect_close

    def message(*args, **kwargs):
        return told(expect_close, *args, **kwargs)

    assert message([1, 2], [1, 3], "v") == "v: mine [1.0, 2.0] vs reference [1.0, 3.0]"
    assert message([1, 2], [1, 3], "v", "h") == "v: mine [1.0, 2.0] vs reference [1.0, 3.0]; h"
    assert message(0.1234567, 0.0, "s") == "s: mine 0.123457 vs reference 0.0"
    named = [("not this", [9, 9]), ("this one", [1, 2 + 1e-8]), ("nor this", [1, 2])]
    assert message([1, 2], [1, 3], "v", "h", mistakes=named) == (
        "v: mine [1.0, 2.0] vs reference [1.0, 3.0]; this one"
    )
    close = [("within the tolerances given", [1.0, 2.05])]
    assert message([1, 2], [1, 3], "v", "h", rtol=0.1, mistakes=close) == (
        "v: mine [1.0, 2.0] vs reference [1.0, 3.0]; within the tolerances given"
    )
    assert message([1, 2], [1, 3], "v", "h", atol=1e-12, rtol=1e-12, mistakes=close) == (
        "v: mine [1.0, 2.0] vs reference [1.0, 3.0]; h"
    )


def test_a_shape_mismatch_is_told_both_shapes_and_a_named_mistake():
    from qlearn.teaching.exercises import expect_close

    assert told(expect_close, [1, 2], [1, 2, 3], "v", "h") == (
        "v: mine has shape (2,), the reference (3,)"
    )
    assert told(expect_close, [1, 2], [1, 2, 3], "v", "h", mistakes=[("a max", [1, 2])]) == (
        "v: mine has shape (2,), the reference (3,); a max"
    )


def test_rows_say_which_differ_and_which_agree_before_the_hint():
    from qlearn.teaching.exercises import expect_close

    rows = ["a", "b", "c"]
    assert told(expect_close, [1, 2, 3], [1, 0, 3], "v", "h", rows=rows) == (
        "v: mine [1.0, 2.0, 3.0] vs reference [1.0, 0.0, 3.0]; b differs; a, c agree: h"
    )
    assert told(expect_close, [1, 2, 3], [0, 0, 3], "v", rows=rows) == (
        "v: mine [1.0, 2.0, 3.0] vs reference [0.0, 0.0, 3.0]; a, b differ; c agrees"
    )
    assert told(expect_close, [1, 2, 3], [0, 0, 0], "v", "h", rows=rows) == (
        "v: mine [1.0, 2.0, 3.0] vs reference [0.0, 0.0, 0.0]; a, b, c differ: h"
    )
    # a named mistake wins over rows; rows of the wrong length, or a scalar, are not used
    assert told(
        expect_close, [1, 2, 3], [1, 0, 3], "v", "h", rows=rows, mistakes=[("m", [1, 2, 3])]
    ) == ("v: mine [1.0, 2.0, 3.0] vs reference [1.0, 0.0, 3.0]; m")
    assert told(expect_close, [1, 2, 3], [1, 0, 3], "v", "h", rows=["a", "b"]) == (
        "v: mine [1.0, 2.0, 3.0] vs reference [1.0, 0.0, 3.0]; h"
    )
    assert told(expect_close, 1.0, 0.0, "s", "h", rows=["a"]) == "s: mine 1.0 vs reference 0.0; h"
    # 2-D rows are whole rows: row 1 differs in one entry, row 0 agrees in both
    assert told(expect_close, [[1, 2], [3, 4]], [[1, 2], [3, 5]], "m", rows=["r0", "r1"]) == (
        "m: mine [[1.0, 2.0], [3.0, 4.0]] vs reference [[1.0, 2.0], [3.0, 5.0]]; r1 differs; "
        "r0 agrees"
    )


def test_a_big_answer_shows_its_first_row_or_six_entries_that_differ():
    from qlearn.teaching.exercises import expect_close

    mine, ref = np.zeros((3, 3)), np.zeros((3, 3))  # 9 entries: more than 8
    mine[1, 2] = 1.0
    assert told(expect_close, mine, ref, "m", "h") == (
        "m, row 1 of 3: mine [0.0, 0.0, 1.0] vs reference [0.0, 0.0, 0.0]; h"
    )
    assert told(expect_close, np.zeros((2, 4)), np.eye(2, 4), "m") == (  # 8 entries: whole
        "m: mine [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]] vs reference [[1.0, 0.0, 0.0, "
        "0.0], [0.0, 1.0, 0.0, 0.0]]"
    )
    deep = np.zeros((2, 3, 2))  # a row of a 3-D answer is named by its index
    deep[1, 2, 0] = 1.0
    assert told(expect_close, deep, np.zeros((2, 3, 2)), "d") == (
        "d, row (1, 2) of (2, 3): mine [1.0, 0.0] vs reference [0.0, 0.0]"
    )
    long = np.arange(20.0)
    assert told(expect_close, long, np.where(long == 15, 0, long), "l") == (
        "l, entries 15-19 of 20: mine [15.0, 16.0, 17.0, 18.0, 19.0] vs reference [0.0, 16.0, "
        "17.0, 18.0, 19.0]"
    )
    assert told(expect_close, long, np.where(long == 3, 0, long), "l") == (
        "l, entries 3-8 of 20: mine [3.0, 4.0, 5.0, 6.0, 7.0, 8.0] vs reference [0.0, 4.0, 5.0, "
        "6.0, 7.0, 8.0]"
    )
    twelve = np.arange(12.0)
    assert told(expect_close, twelve, twelve + 1, "t") == (
        f"t: mine {twelve.tolist()} vs reference {(twelve + 1).tolist()}"
    )


def test_a_long_answer_is_cut_from_13_entries_on():
    from qlearn.teaching.exercises import expect_close

    thirteen = np.arange(13.0)
    assert told(expect_close, thirteen, np.where(thirteen == 7, 0, thirteen), "t") == (
        "t, entries 7-12 of 13: mine [7.0, 8.0, 9.0, 10.0, 11.0, 12.0] vs reference [0.0, 8.0, "
        "9.0, 10.0, 11.0, 12.0]"
    )


def test_where_it_differs_agrees_within_rtol_1e_6_and_atol_1e_9_and_not_beyond():
    from qlearn.teaching.exercises import where_it_differs

    # |mine - reference| <= 1e-9 + 1e-6 |reference|: 2e-6 of 1 and 2e-9 of 0 are beyond,
    # 5e-7 of 1 and 5e-10 of 0 within; e is 1 off
    mine, reference = [1 + 2e-6, 2e-9, 1 + 5e-7, 5e-10, 1.0], [1.0, 0.0, 1.0, 0.0, 0.0]
    assert where_it_differs(mine, reference, list("abcde")) == "a, b, e differ; c, d agree"
    assert where_it_differs(mine, reference, list("abcde"), rtol=1e-5, atol=1e-8) == (
        "e differs; a, b, c, d agree"
    )


def test_expect_close_names_rows_and_mistakes_with_the_tolerances_it_is_given():
    from qlearn.teaching.exercises import expect_close

    # row 0 is 4e-7 off relative to 1: it agrees at rtol 1e-6 (not at 1e-9)
    assert told(expect_close, [[1 + 4e-7], [2.0]], [[1.0], [1.0]], "v", rows=["r0", "r1"]) == (
        "v: mine [[1.0], [2.0]] vs reference [[1.0], [1.0]]; r1 differs; r0 agrees"
    )
    # at atol 0.1, row 0's 0.05 from 0 agrees and a mistake 0.05 from the answer is it
    loose = dict(atol=0.1, rtol=0.0)
    assert told(expect_close, [0.05, 2.0], [0.0, 1.0], "v", rows=["r0", "r1"], **loose) == (
        "v: mine [0.05, 2.0] vs reference [0.0, 1.0]; r1 differs; r0 agrees"
    )
    mistakes = [("off by 0.05", [0.0, 2.05])]
    assert told(expect_close, [0.05, 2.0], [0.0, 1.0], "v", "h", mistakes=mistakes, **loose) == (
        "v: mine [0.05, 2.0] vs reference [0.0, 1.0]; off by 0.05"
    )


def test_a_big_answer_shows_the_first_row_or_entry_beyond_the_tolerances():
    from qlearn.teaching.exercises import expect_close

    # 5e-9 from 0 is beyond atol 1e-9; 5e-7 relative to 1 is within rtol 1e-6
    mine = np.zeros((3, 3))
    mine[0, 0], mine[2, 1] = 5e-9, 1.0
    assert told(expect_close, mine, np.zeros((3, 3)), "m").startswith("m, row 0 of 3: ")
    mine = np.ones((3, 3))
    mine[0, 0], mine[2, 1] = 1 + 5e-7, 2.0
    assert told(expect_close, mine, np.ones((3, 3)), "m").startswith("m, row 2 of 3: ")
    long = np.zeros(20)
    long[2], long[9] = 5e-9, 1.0
    assert told(expect_close, long, np.zeros(20), "l").startswith("l, entries 2-7 of 20: ")
    long = np.ones(20)
    long[2], long[9] = 1 + 5e-7, 2.0
    assert told(expect_close, long, np.ones(20), "l").startswith("l, entries 9-14 of 20: ")


def test_which_mistake_names_the_first_match_and_skips_what_is_no_array():
    from qlearn.teaching.exercises import which_mistake

    assert which_mistake([1.0, 2.0], [("a", [1.0, 3.0]), ("b", [1.0, 2.0]), ("c", [1, 2])]) == "b"
    assert which_mistake([1.0, 2.0], [("ragged", [[1.0], [2.0, 3.0]]), ("ok", [1.0, 2.0])]) == "ok"
    assert which_mistake([1.0, 2.0], [("text", "abc"), ("none", None)]) is None
    assert which_mistake(1.0, [("near", 1.0 + 1e-7)]) == "near"
    assert which_mistake(1.0, [("far", 1.0 + 1e-5)]) is None
    assert which_mistake(1.0, [("near enough", 1.05)], rtol=0.1) == "near enough"
    assert which_mistake(0.0, [("near enough", 0.05)], atol=0.1) == "near enough"


def test_the_bins_check_asks_54_observations_of_cartpole_seeded_at_0():
    import gymnasium as gym

    from qlearn.teaching.exercises import tables

    seen = []

    class Bins(gym.ObservationWrapper):  # keeps its bounds under names of its own
        def __init__(self, env, bins, low, high):
            super().__init__(env)
            seen.append((env.spec.id, np.asarray(bins).tolist(), list(low), list(high)))
            self._bins, self._low, self._high = np.asarray(bins), np.asarray(low), np.asarray(high)

        def observation(self, obs):
            seen.append(np.array(obs))
            scaled = (obs - self._low) / (self._high - self._low) * self._bins
            index = np.clip(np.floor(scaled), 0, self._bins - 1).astype(np.int64)
            return np.where(self._bins == 1, 0, index)

    tables.discretize_matches_floor_and_clip(Bins)
    low, high = [-2.4, -3.0, -0.21, -2.0], [2.4, 3.0, 0.21, 2.0]
    assert seen[0] == ("CartPole-v1", [3, 1, 6, 4], low, high)
    drawn = np.random.default_rng(0).uniform(low, high, (50, 4))
    assert len(seen) == 1 + 54 and np.array_equal(np.array(seen[1:51]), drawn)
    three = 3 * np.array(low)
    assert np.allclose(seen[51:], [low, high, three, -three])


def seed_of(rng):
    """Which of seeds 0-9 ``rng`` is fresh from (None: none of them)."""
    states = {s: np.random.default_rng(s).bit_generator.state["state"]["state"] for s in range(10)}
    return next(
        (s for s, v in states.items() if rng.bit_generator.state["state"]["state"] == v), None
    )


def test_the_dyna_checks_plan_with_the_models_and_seed_their_comments_give():
    from qlearn.planning import DynaQ
    from qlearn.teaching.exercises import tables

    seen = []

    class Recording(DynaQ):
        def __init__(self, n_states, n_actions, planning_steps, kappa=None):
            seen.append(("DynaQ", n_states, n_actions, planning_steps, kappa))
            super().__init__(n_states, n_actions, planning_steps, kappa)

        def plan(self, q, alpha, gamma, rng):
            m = self.model
            pair = (
                m.reward[0, 0],
                m.next_state[0, 0],
                bool(m.terminated[0, 0]),
                m.last_tried[0, 0],
            )
            seen.append(("plan", q.tolist(), alpha, gamma, seed_of(rng), self.t, *pair))
            return super().plan(q, alpha, gamma, rng)

    for check in tables.CHECKS["dyna_planning"]:
        check(Recording)
    assert seen == [
        ("DynaQ", 2, 1, 3, None),
        ("plan", [[0.0], [0.0]], 0.5, 0.5, 0, 0, 1.0, 0, False, 0),
        ("DynaQ", 2, 1, 2, None),
        ("plan", [[0.0], [5.0]], 0.5, 0.9, 0, 0, 1.0, 1, True, 0),
        ("DynaQ", 2, 1, 1, 0.1),
        ("plan", [[0.0], [0.0]], 1.0, 0.9, 0, 10, 0.0, 1, True, 1),
    ]


def test_the_greedy_check_draws_its_ties_from_seed_0():
    from qlearn.tabular import greedy_action
    from qlearn.teaching.exercises import tables

    seeds, asked = [], []

    def recording(q_s, rng):
        seeds.append(seed_of(rng) if not seeds else rng)
        asked.append(q_s.tolist())
        return greedy_action(q_s, rng)

    tables.greedy_action_breaks_ties_at_random(recording)
    assert seeds[0] == 0 and asked == [[1.0, 3.0, 2.0]] + [[0.0, 5.0, 5.0, 1.0]] * 2000


def test_a_tie_broken_851_times_one_way_in_2000_passes_and_850_fails():
    from qlearn.teaching.exercises import tables

    def broken(n_first, first, then):
        ties = []

        def greedy_action(q_s, rng):
            if (q_s == q_s.max()).sum() == 1:
                return int(np.argmax(q_s))
            ties.append(1)
            return first if len(ties) <= n_first else then

        return greedy_action

    tables.greedy_action_breaks_ties_at_random(broken(851, 1, 2))
    tables.greedy_action_breaks_ties_at_random(broken(1149, 2, 1))
    for n_first, first, then in ((850, 1, 2), (1150, 1, 2), (850, 2, 1)):
        message = told(tables.greedy_action_breaks_ties_at_random, broken(n_first, first, then))
        counts = [0, n_first, 2000 - n_first, 0] if first == 1 else [0, 2000 - n_first, n_first, 0]
        assert message == (
            f"greedy_action([0, 5, 5, 1]) 2000 times chose actions 0-3 {counts} times; "
            "reference: only actions 1 and 2, about 1000 each (break ties with rng.choice, "
            "np.argmax always takes the first)"
        )
    # a tie that also picks action 0, but never action 3, is told to stay among the maxima
    message = told(tables.greedy_action_breaks_ties_at_random, broken(10, 0, 1))
    assert message.endswith(
        "(choose only among the tied maxima: rng.choice(np.flatnonzero(q_s == q_s.max())))"
    )


def test_the_epsilon_greedy_check_asks_what_its_docstring_says_from_seeds_7_and_1():
    from collections import Counter

    from qlearn.tabular import epsilon_greedy
    from qlearn.teaching.exercises import tables

    asked, seeds, kept = Counter(), {}, []  # kept: no two generators share an id

    def recording(q_s, epsilon, rng):
        if id(rng) not in seeds:
            seeds[id(rng)] = seed_of(rng)
            kept.append(rng)
        asked[(tuple(q_s.tolist()), epsilon, seeds[id(rng)])] += 1
        return epsilon_greedy(q_s, epsilon, rng)

    tables.epsilon_greedy_explores_at_rate_epsilon(recording)
    assert asked == {
        ((0.0, 1.0, 1.0, 0.0), 0.5, 7): 80,  # twice 40, each from a fresh seed 7
        ((0.0, 1.0, 0.0, 0.0), 0.0, 1): 200,
        ((0.0, 1.0, 0.0, 0.0), 0.3, 1): 4000,
        ((0.0, 1.0, 0.0, 0.0), 1.0, 1): 4000,
    }
    assert list(seeds.values()) == [7, 7, 1]


def test_epsilon_greedy_115_draws_over_on_the_greedy_action_is_told_its_frequencies():
    from qlearn.teaching.exercises import tables

    # epsilon 0.3 over 4000 draws: P(greedy) 0.775, 4 standard errors sqrt(0.775 * 0.225 /
    # 4000) + 1e-3 = 109.6 draws; 3215 of 4000 (115 over) fails, where 5 would pass; the
    # frequencies are shown to 3 decimals (265 / 4000 = 0.06625)
    drawn = {}

    def scheduled(q_s, epsilon, rng):
        k = drawn[epsilon] = drawn.get(epsilon, -1) + 1
        if epsilon == 0.3:
            return int(np.repeat([0, 1, 2, 3], [265, 3215, 260, 260])[k])
        return k % 4 if epsilon == 1.0 else 1

    assert told(tables.epsilon_greedy_explores_at_rate_epsilon, scheduled) == (
        "epsilon=0.3: action frequencies mine [0.066, 0.804, 0.065, 0.065] vs reference "
        "[0.075, 0.7749999999999999, 0.075, 0.075] (explore with probability epsilon, "
        "uniformly over all actions; else act greedily)"
    )


def test_dqn_targets_off_by_float32_rounding_pass():
    # a net's float32 arithmetic may differ from the check's float64 by a few 1e-6: the
    # check allows 1e-5 relative and absolute, so 5e-6 of each passes
    from qlearn.dqn_agent import DQNAgent

    class Rounded(DQNAgent):
        def targets(self, batch):
            y = super().targets(batch).astype(np.float64)
            return y * (1 + 5e-6) + 5e-6

    memory.dqn_targets_from_the_target_network(Rounded)
    seen = []

    class Recording(DQNAgent):
        def targets(self, batch):
            seen.append(np.abs(super().targets(batch)))
            return super().targets(batch)

    memory.dqn_targets_from_the_target_network(Recording)
    # rows above 1.25 and below 1, where 1e-6 relative or 1e-9 absolute would refuse it
    assert max(y.max() for y in seen) > 1.25 and min(y.min() for y in seen) < 1


def test_a_dueling_backward_that_sets_no_gradient_is_told_the_streams_short_name():
    from qlearn.nn import DuelingHead
    from qlearn.teaching.exercises import networks

    class Idle(DuelingHead):
        def backward(self, dq):
            return dq @ np.zeros((dq.shape[1], self.value.W.shape[0]))

    assert told(networks.dueling_head_backward_per_stream, Idle) == (
        "grads[0] (value.W) is unchanged by backward: backward must set dW too"
    )


def test_the_adam_check_steps_seed_0s_arrays_five_times_then_tiny_gradients():
    from qlearn.optim import Adam
    from qlearn.teaching.exercises import networks

    made, stepped = [], []

    class Recording(Adam):
        def __init__(self, params, **settings):
            made.append(([p.copy() for p in params], settings))
            super().__init__(params, **settings)

        def step(self, grads):
            stepped.append([g.copy() for g in grads])
            return super().step(grads)

    networks.adam_matches_algorithm_1(Recording)
    rng = np.random.default_rng(0)  # two arrays, then gradients of 1000, 1, 1/1000, 5, 1
    params = [rng.normal(size=(3, 2)), rng.normal(size=4)]
    grads = [[rng.normal(size=p.shape) * s for p in params] for s in (1e3, 1, 1e-3, 5, 1)]
    assert [len(p) for p, _ in made] == [2, 1]
    assert all(np.array_equal(a, b) for a, b in zip(made[0][0], params))
    assert made[0][1] == {"lr": 0.01, "beta1": 0.8, "beta2": 0.95, "eps": 1e-6}
    assert made[1][1] == {"lr": 0.01, "beta1": 0.9, "beta2": 0.999, "eps": 1e-8}
    assert np.array_equal(made[1][0][0], np.zeros(3))
    assert len(stepped) == 6
    for mine, ref in zip(stepped, grads):
        assert all(np.array_equal(a, b) for a, b in zip(mine, ref))
    assert np.array_equal(stepped[5][0], np.full(3, 1e-9))


def test_the_layer_checks_build_their_layers_in_float64_from_seed_0():
    from qlearn.nn import Dense, DuelingHead
    from qlearn.teaching.exercises import networks

    built = []

    def recording(base):
        class Recording(base):
            def __init__(self, n_in, n_out, *, rng, dtype=np.float32):
                built.append((base.__name__, n_in, n_out, np.dtype(dtype).name, seed_of(rng)))
                super().__init__(n_in, n_out, rng=rng, dtype=dtype)

            def forward(self, x):
                built.append(np.shape(x))
                return super().forward(x)

        return Recording

    networks.dense_backward_matches_finite_differences(recording(Dense))
    assert built[:2] == [("Dense", 3, 2, "float64", 0), (5, 3)]
    built.clear()
    networks.dueling_head_mean_over_actions_per_state(recording(DuelingHead))
    assert built == [("DuelingHead", 4, 3, "float64", 0), (5, 4), (1, 4)]
    built.clear()
    networks.dueling_head_backward_per_stream(recording(DuelingHead))
    assert built[:2] == [("DuelingHead", 4, 3, "float64", 0), (5, 4)]
