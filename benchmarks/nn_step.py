"""Time one DQN training update and one acting forward: qlearn's NumPy net, the floor of its
matrix products, and PyTorch.

    OPENBLAS_NUM_THREADS=1 python benchmarks/nn_step.py          # one thread on both sides
    python benchmarks/nn_step.py --threads 2

An update is what ``DQNAgent.update`` does after the TD targets: forward on a batch of
observations, MSE on Q(s, a) of the taken actions against fixed targets, backward,
global-norm gradient clipping (max norm 10) and Adam. The **floor** is the same matrix
products alone (forward ``x @ W`` per layer, backward ``x.T @ dy`` and ``dy @ W.T`` per
layer) into preallocated outputs: what the update would cost if nothing but its
arithmetic took time. Acting is the forward of one observation (a NumPy array in, as an
env gives it) and its argmax. PyTorch is timed only when it is installed (pip install -r
benchmarks/requirements.txt). All sides run in the same process, alternating every round;
the table gives medians over rounds of microseconds per call. The clock is the process's
CPU time by default (``--clock cpu``): on a shared machine it leaves out the time the
process waits while others run, which wall time (``--clock wall``) counts as its own.
"""

import argparse
import os
import platform
import time

import numpy as np

from qlearn.losses import mse_loss
from qlearn.nn import MLP
from qlearn.optim import Adam, clip_grad_norm

MAX_NORM = 10.0


def numpy_case(sizes, batch, rng):
    net = MLP(sizes, rng=rng)
    # One array for all parameters and one for all gradients: Adam and clipping are then
    # one NumPy call per step each (qlearn versions before flat vectors: the lists).
    flat = hasattr(net, "flat_params")
    params, grads = ([net.flat_params], [net.flat_grads]) if flat else (net.params, net.grads)
    opt = Adam(params, lr=1e-3)
    x = rng.normal(size=(batch, sizes[0])).astype(np.float32)
    actions = rng.integers(sizes[-1], size=batch)
    target = rng.normal(size=batch).astype(np.float32)
    obs = x[0].copy()
    predict = getattr(net, "predict", net.forward)

    def update():  # as DQNAgent.update
        q = net.forward(x)  # (B, A)
        taken = np.arange(0, q.size, q.shape[1]) + actions  # q[rows, actions], flat
        _, dq_sa = mse_loss(q.take(taken), target)  # (B,)
        dq = np.zeros(q.shape, q.dtype)
        dq.put(taken, dq_sa)  # only the taken actions
        net.backward(dq)
        clip_grad_norm(grads, MAX_NORM)
        opt.step(grads)

    def act():
        return int(predict(obs).argmax())  # the method: np.argmax adds ~0.7 us

    return update, act, floor_case(net, x)


def floor_case(net, x):
    """The update's matrix products alone, every output preallocated (``out=``)."""
    weights = [p for p in net.params if p.ndim == 2]
    batch = x.shape[0]
    acts = [x] + [np.empty((batch, w.shape[1]), np.float32) for w in weights]
    d_acts = [np.empty_like(a) for a in acts]
    d_weights = [np.empty_like(w) for w in weights]
    d_acts[-1][...] = 0.01

    def floor():
        for i, w in enumerate(weights):  # forward: h_{i+1} = h_i @ W_i
            np.matmul(acts[i], w, out=acts[i + 1])
        for i in reversed(range(len(weights))):  # backward: dW_i, dh_i
            np.matmul(acts[i].T, d_acts[i + 1], out=d_weights[i])
            np.matmul(d_acts[i + 1], weights[i].T, out=d_acts[i])

    return floor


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

    def update():
        q = net(x).gather(1, actions)
        loss = torch.nn.functional.mse_loss(q, target)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), MAX_NORM)
        opt.step()

    def act():
        with torch.no_grad():
            return int(net(torch.as_tensor(obs)).argmax())

    return update, act


CLOCKS = {"cpu": time.process_time, "wall": time.perf_counter}


def per_call_us(fn, reps, clock):
    t0 = clock()
    for _ in range(reps):
        fn()
    return (clock() - t0) / reps * 1e6


def medians(sides, reps, rounds, clock):
    """``{name: median us per call}``, the sides alternating inside every round."""
    times = {name: [] for name in sides}
    for fn in sides.values():
        per_call_us(fn, max(reps // 10, 1), clock)  # warm up
    for _ in range(rounds):
        for name, fn in sides.items():
            times[name].append(per_call_us(fn, reps, clock))
    return {name: float(np.median(t)) for name, t in times.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    parser.add_argument("--rounds", type=int, default=21)
    parser.add_argument("--reps", type=int, default=300, help="calls per round at 64 hidden")
    parser.add_argument("--hidden", type=int, nargs="+", default=[64, 128, 256, 384, 512])
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="cpu")
    args = parser.parse_args()
    clock = CLOCKS[args.clock]
    try:
        import torch

        torch.set_num_threads(args.threads)
        have_torch = f"torch {torch.__version__}, {args.threads} thread(s)"
    except ImportError:
        have_torch = None
    env = {k: os.environ.get(k, "unset") for k in ("OPENBLAS_NUM_THREADS", "OPENBLAS_CORETYPE")}
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
        f"numpy {np.__version__}, {', '.join(f'{k}={v}' for k, v in env.items())}; "
        f"{have_torch or 'torch not installed'}"
    )
    print(
        f"median over {args.rounds} alternating rounds, microseconds per call ({args.clock} time)"
    )
    print(
        f"{'case':30s} {'numpy':>8s} {'floor':>8s} {'numpy/floor':>12s} {'torch':>8s} "
        f"{'torch/numpy':>12s}"
    )
    cases = [([4, h, h, 2], 64) for h in args.hidden] + [([4, 64, 64, 2], 128)]
    for sizes, batch in cases:
        rng = np.random.default_rng(0)
        update, act, floor = numpy_case(sizes, batch, rng)
        sides = {"numpy": update, "floor": floor}
        if have_torch:
            sides["torch"] = torch_case(sizes, batch, rng)[0]
        reps = max(10, args.reps * 64 * 64 // (sizes[1] * sizes[2]))  # ~same time per round
        med = medians(sides, reps, args.rounds, clock)
        label = f"update {'-'.join(map(str, sizes))} B={batch}"
        torch_us = med.get("torch", float("nan"))
        ratio = f"{torch_us / med['numpy']:11.2f}x" if have_torch else f"{'-':>12s}"
        print(
            f"{label:30s} {med['numpy']:8.1f} {med['floor']:8.1f} "
            f"{med['numpy'] / med['floor']:11.2f}x {torch_us:8.1f} {ratio}"
        )
    for hidden in (64, 256):
        sizes, rng = [4, hidden, hidden, 2], np.random.default_rng(0)
        sides = {"numpy": numpy_case(sizes, 64, rng)[1]}
        if have_torch:
            sides["torch"] = torch_case(sizes, 64, rng)[1]
        med = medians(sides, args.reps, args.rounds, clock)
        torch_us = med.get("torch", float("nan"))
        ratio = f"{torch_us / med['numpy']:11.2f}x" if have_torch else f"{'-':>12s}"
        print(
            f"{'act (1 obs) ' + '-'.join(map(str, sizes)):30s} {med['numpy']:8.1f} "
            f"{'':8s} {'':12s} {torch_us:8.1f} {ratio}"
        )


if __name__ == "__main__":
    main()
