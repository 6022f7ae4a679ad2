"""What one Rainbow run costs, and proof that making it cheaper changed no number.

    OPENBLAS_NUM_THREADS=1 python benchmarks/rainbow_cost.py hashes          # ~1-2 CPU min
    OPENBLAS_NUM_THREADS=1 python benchmarks/rainbow_cost.py parts [--env Acrobot-v1]
    OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/rainbow_cost.py time \\
        --trees /path/to/before /path/to/after [--env Acrobot-v1] [--steps 5000] [--pairs 3]

``hashes`` trains short runs (a few hundred updates each, ``learning_starts`` 200) of
Rainbow, Rainbow minus each component (as benchmarks/rainbow_ablation.py takes them out),
Rainbow with QR-DQN's head, each component alone and the plain recipe, on CartPole-v1 and
Acrobot-v1, seed 0, and prints a SHA-256 of the online and target weights, Adam's
moments and every loss: run it on two commits (same machine, same NumPy build) and the
two tables must be the same line for line.

``parts`` trains 1,400 env steps of Rainbow on ``--env``'s recipe, then times each part
of an env step's work on one prioritized batch (``--repeats`` times each, CPU
microseconds): acting, the two noise draws, the target pass (the target net, the online
net for Double, a*, the projection), the online forward, the loss, the backward, clipping,
Adam and the sum tree; and, for scale, the matrix products alone at the net's shapes (the
arithmetic no rewrite of the Python removes).

``time`` trains ``--steps`` env steps of Rainbow on ``--env``'s recipe (its ``--rainbow``
config, seed 0) once per tree, alternating A, B, A, B, ... ``--pairs`` times, each run a
fresh process with ``PYTHONPATH`` at that tree (so ``qlearn`` is that tree's), and
prints the CPU seconds of ``train`` (imports excluded) of each run, the median per tree
and the ratio. Single-threaded: ``OPENBLAS_NUM_THREADS=1`` is set in every child.
"""

import argparse
import hashlib
import json
import os
import subprocess
import sys

import numpy as np

ENVS = ("CartPole-v1", "Acrobot-v1")
STEPS = {"CartPole-v1": 1100, "Acrobot-v1": 800}  # 512 and 600 gradient steps
OFF = dict(double=False, dueling=False, prioritized=False, noisy=False, distributional="none")
COMBOS = {  # name -> (start from Rainbow?, config fields over it)
    "rainbow": (True, {}),
    "no-double": (True, dict(double=False)),
    "no-dueling": (True, dict(dueling=False)),
    "no-prioritized": (True, dict(prioritized=False)),
    "no-n-step": (True, dict(n_step=1)),
    "no-noisy": (True, dict(noisy=False, epsilon="linear(1.0, 0.1, 500)")),
    "no-distributional": (True, dict(distributional="none")),
    "rainbow-qr": (True, dict(distributional="qr", quantiles=10)),
    "double": (False, dict(double=True)),
    "dueling": (False, dict(dueling=True)),
    "prioritized": (False, dict(prioritized=True)),
    "n-step-3": (False, dict(n_step=3)),
    "noisy": (True, OFF | dict(noisy=True)),
    "c51": (True, OFF | dict(distributional="c51")),
    "dueling-c51": (True, OFF | dict(dueling=True, distributional="c51")),
    "qr": (False, dict(distributional="qr", quantiles=10)),
    "dqn": (False, {}),
}

TIMED = """
import json, sys, time
import gymnasium as gym
from qlearn.dqn import default_config, train
env_id, steps = sys.argv[1], int(sys.argv[2])
config = default_config(env_id, rainbow=True)
env = gym.make(env_id)
c0 = time.process_time()
train(env, config, 0, steps=steps)
print(json.dumps(time.process_time() - c0))
"""


def digest(result):
    agent = result.agent
    h = hashlib.sha256()
    for a in (agent.online.flat_params, agent.target.flat_params, agent.optimizer.m,
              agent.optimizer.v, np.array(result.losses)):  # fmt: skip
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def hashes():
    import gymnasium as gym

    import qlearn
    from qlearn.dqn import default_config, train

    where = os.path.dirname(qlearn.__file__)
    print(f"qlearn {qlearn.__version__} at {where}, numpy {np.__version__}")
    print(f"{'env':12s} {'combination':18s} {'updates':>7s}  sha256[:16]")
    for env_id in ENVS:
        for name, (rainbow, fields) in COMBOS.items():
            config = default_config(env_id, rainbow=rainbow)
            r = train(gym.make(env_id), config, 0, steps=STEPS[env_id], learning_starts=200,
                      **fields)  # fmt: skip
            print(f"{env_id:12s} {name:18s} {len(r.losses):7d}  {digest(r)}", flush=True)


def parts(env_id, repeats):
    import time

    import gymnasium as gym

    from qlearn.distributional import distributional_loss
    from qlearn.dqn import default_config, train
    from qlearn.noisy import noisy_layers, reset_noise
    from qlearn.optim import clip_grad_norm

    config = default_config(env_id, rainbow=True)
    r = train(gym.make(env_id), config, 0, steps=1400)
    agent, buffer, head = r.agent, r.buffer, r.agent.head
    batch = buffer.sample(config.batch_size, beta=0.5)
    rows = np.arange(len(batch.action))
    y = agent.distributional_targets(batch)
    out = agent.online.forward(batch.obs)
    _, dtaken, td_errors = distributional_loss(head, out[rows, batch.action], y, batch.weights)
    dout = np.zeros(out.shape, out.dtype)
    dout[rows, batch.action] = dtaken
    x = {layer: layer.x for layer in noisy_layers(agent.online)}  # each layer's input
    products = []  # the forward, backward dW and dx products of one pass at these shapes
    for layer, inputs in x.items():
        dy = np.ones((len(rows), layer.W.shape[1]), np.float32)
        products += [lambda i=inputs, w=layer.W: i.dot(w), lambda i=inputs, d=dy: i.T.dot(d),
                     lambda d=dy, w=layer.W: d.dot(w.T)]  # fmt: skip
    each = {
        "act (noise draw, forward of 1 row)": lambda: agent.act(batch.obs[0]),
        "update, all of it": lambda: agent.update(batch),
        "  noise draws, online and target": lambda: (
            reset_noise(agent.online, agent.rng),
            reset_noise(agent.target, agent.rng),
        ),
        "  target pass (2 nets, a*, projection)": lambda: agent.distributional_targets(batch),
        "  online forward": lambda: agent.online.forward(batch.obs),
        "  loss (cross-entropy, priorities)": lambda: distributional_loss(
            head, out[rows, batch.action], y, batch.weights
        ),
        "  online backward": lambda: agent.online.backward(dout),
        "  gradient clipping": lambda: clip_grad_norm([agent.online.flat_grads], 1e9),
        "  Adam": lambda: agent.optimizer.step([np.zeros_like(agent.online.flat_grads)]),
        "PER sample": lambda: buffer.sample(config.batch_size, beta=0.5),
        "PER update_priorities": lambda: buffer.update_priorities(batch.indices, td_errors),
        "matrix products of 1 forward + dW + dx": lambda: [f() for f in products],
    }
    print(f"Rainbow on {env_id}'s recipe (batch {config.batch_size}, hidden "
          f"{config.hidden}), CPU us per call, median of 5 rounds of {repeats}")  # fmt: skip
    print("\n| part | CPU us |\n| --- | --- |")
    for name, f in each.items():
        rounds = []
        for _ in range(5):
            c0 = time.process_time()
            for _ in range(repeats):
                f()
            rounds.append((time.process_time() - c0) / repeats * 1e6)
        print(f"| {name} | {np.median(rounds):.0f} |", flush=True)


def timed_run(tree, env_id, steps):
    env = os.environ | dict(PYTHONPATH=tree, OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", TIMED, env_id, str(steps)], env=env,
                         capture_output=True, text=True, check=True)  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def timing(trees, env_id, steps, pairs):
    labels = "AB"
    cpu = {t: [] for t in trees}
    print(f"Rainbow on {env_id}, {steps:,} env steps, seed 0; CPU s of train, A/B alternating")
    for i in range(pairs):
        for label, tree in zip(labels, trees):
            cpu[tree].append(timed_run(tree, env_id, steps))
            print(f"  pair {i}: {label} {cpu[tree][-1]:6.2f} s  ({tree})", flush=True)
    print("\n| tree | runs | CPU s each | median |\n| --- | --- | --- | --- |")
    for label, tree in zip(labels, trees):
        each = ", ".join(f"{c:.2f}" for c in cpu[tree])
        print(f"| {label}: {tree} | {len(cpu[tree])} | {each} | {np.median(cpu[tree]):.2f} |")
    a, b = (np.median(cpu[t]) for t in trees)
    print(f"\nmedian A / median B = {a / b:.2f}x")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("hashes", help="hashes of short runs of every combination")
    q = sub.add_parser("parts", help="CPU us of each part of an update")
    q.add_argument("--env", default="Acrobot-v1", choices=ENVS)
    q.add_argument("--repeats", type=int, default=100)
    p = sub.add_parser("time", help="CPU s per run, two trees alternating")
    p.add_argument("--trees", nargs=2, required=True, metavar=("A", "B"))
    p.add_argument("--env", default="Acrobot-v1", choices=ENVS)
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--pairs", type=int, default=3)
    args = parser.parse_args()
    if args.what == "hashes":
        hashes()
    elif args.what == "parts":
        parts(args.env, args.repeats)
    else:
        timing([os.path.abspath(t) for t in args.trees], args.env, args.steps, args.pairs)


if __name__ == "__main__":
    main()
