"""Time one DQN-sized training step and one acting forward: qlearn's NumPy net vs PyTorch.

    OPENBLAS_NUM_THREADS=1 python benchmarks/nn_step.py          # one thread on both sides
    python benchmarks/nn_step.py --threads 2

A training step is: forward on a batch of observations, MSE on Q(s, a) of the chosen
actions against fixed targets, backward, Adam. Acting is the forward of one observation
(a NumPy array in, as an env gives it) and its argmax. PyTorch is timed only when it is
installed (pip install -r benchmarks/requirements.txt). Both sides run in the same process,
alternating, and the table gives medians over rounds of microseconds per call.
"""

import argparse
import os
import platform
import time

import numpy as np

from qlearn.losses import mse_loss
from qlearn.nn import MLP
from qlearn.optim import Adam


def numpy_case(sizes, batch, rng):
    net = MLP(sizes, rng=rng)
    opt = Adam(net.params, lr=1e-3)
    x = rng.normal(size=(batch, sizes[0])).astype(np.float32)
    actions = rng.integers(sizes[-1], size=batch)
    target = rng.normal(size=batch).astype(np.float32)
    rows = np.arange(batch)
    dq = np.zeros((batch, sizes[-1]), np.float32)
    obs = x[0].copy()

    def train_step():
        q = net.forward(x)                                  # (B, A)
        _, dpred = mse_loss(q[rows, actions], target)       # (B,)
        dq.fill(0.0)
        dq[rows, actions] = dpred
        net.backward(dq)
        opt.step(net.grads)

    def act():
        return int(net.forward(obs).argmax())         # the method: np.argmax adds ~0.7 us

    return train_step, act


def torch_case(sizes, batch, rng):
    import torch
    torch.manual_seed(0)
    layers = []
    for n_in, n_out in zip(sizes[:-2], sizes[1:-1]):
        layers += [torch.nn.Linear(n_in, n_out), torch.nn.ReLU()]
    net = torch.nn.Sequential(*layers, torch.nn.Linear(sizes[-2], sizes[-1]))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    x = torch.as_tensor(rng.normal(size=(batch, sizes[0])).astype(np.float32))
    actions = torch.as_tensor(rng.integers(sizes[-1], size=(batch, 1)))
    target = torch.as_tensor(rng.normal(size=(batch, 1)).astype(np.float32))
    obs = rng.normal(size=sizes[0]).astype(np.float32)

    def train_step():
        q = net(x).gather(1, actions)
        loss = torch.nn.functional.mse_loss(q, target)
        opt.zero_grad()
        loss.backward()
        opt.step()

    def act():
        with torch.no_grad():
            return int(net(torch.as_tensor(obs)).argmax())

    return train_step, act


def per_call_us(fn, reps):
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps * 1e6


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--reps", type=int, default=300)
    args = parser.parse_args()
    try:
        import torch
        torch.set_num_threads(args.threads)
        have_torch = f"torch {torch.__version__}, {args.threads} thread(s)"
    except ImportError:
        have_torch = None
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"numpy {np.__version__}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}; "
          f"{have_torch or 'torch not installed'}")
    print(f"median over {args.rounds} alternating rounds of {args.reps} calls, microseconds per call")
    print(f"{'case':34s} {'numpy':>9s} {'torch':>9s} {'torch/numpy':>12s}")
    cases = [([4, 64, 64, 2], 64), ([4, 64, 64, 2], 128), ([4, 256, 256, 2], 64),
             ([4, 256, 256, 2], 128)]
    for sizes, batch in cases:
        rng = np.random.default_rng(0)
        sides = {"numpy": numpy_case(sizes, batch, rng)}
        if have_torch:
            sides["torch"] = torch_case(sizes, batch, rng)
        for what, index in (("train step", 0), ("act (1 obs)", 1)):
            if what == "act (1 obs)" and batch != 64:
                continue                                   # acting does not depend on batch
            times = {name: [] for name in sides}
            for name, fns in sides.items():
                per_call_us(fns[index], args.reps // 10)   # warm up
            for _ in range(args.rounds):
                for name, fns in sides.items():            # alternate sides every round
                    times[name].append(per_call_us(fns[index], args.reps))
            med = {n: float(np.median(t)) for n, t in times.items()}
            label = f"{what} {'-'.join(map(str, sizes))}" + (f" B={batch}" if index == 0 else "")
            ratio = f"{med['torch'] / med['numpy']:11.1f}x" if "torch" in med else f"{'-':>12s}"
            print(f"{label:34s} {med['numpy']:9.1f} {med.get('torch', float('nan')):9.1f} {ratio}")


if __name__ == "__main__":
    main()
