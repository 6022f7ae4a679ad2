"""One DQN update in qlearn and in PyTorch from the same weights, batch and settings: do
they agree? A correctness check beside the timings (the tests never need PyTorch).

    python benchmarks/torch_parity.py    # needs: pip install -r benchmarks/requirements.txt

Both sides start from qlearn's initial online and target networks (float32, 4-64-64-2),
take the same three replay batches and do what ``DQNAgent.update`` does: TD targets from
the target network (or, for Double DQN, the online net's argmax valued by the target
net), the loss on Q(s, a) of the taken actions, backward, global-norm clipping and Adam.
PyTorch does it with ``nn.Sequential``, ``gather``, ``F.mse_loss`` / ``F.smooth_l1_loss``,
``clip_grad_norm_`` and ``torch.optim.Adam``. The table gives, after each step, the
largest difference between the two sides' weights, absolute and relative to the largest
weight. Float32 rounding alone leaves differences of about 1e-7 of the weights' scale.
"""

import numpy as np
import torch

from qlearn.dqn import DQNAgent, DQNConfig
from qlearn.replay import ReplayBuffer

CASES = {
    "DQN, MSE, clip 10": dict(),
    "DQN, Huber": dict(loss="huber"),
    "Double DQN": dict(double=True),
    "clipping active (max norm 0.01)": dict(grad_clip=0.01),
}


def torch_net(qlearn_net):
    """``nn.Sequential`` with the qlearn network's weights (PyTorch stores ``W.T``)."""
    dense = [layer for layer in qlearn_net.layers if hasattr(layer, "W")]
    layers = []
    for i, layer in enumerate(dense):
        linear = torch.nn.Linear(*layer.W.shape)
        with torch.no_grad():
            linear.weight.copy_(torch.from_numpy(layer.W.T.copy()))
            linear.bias.copy_(torch.from_numpy(layer.b.copy()))
        layers += [linear] + ([torch.nn.ReLU()] if i < len(dense) - 1 else [])
    return torch.nn.Sequential(*layers)


def torch_update(online, target, optimizer, batch, config):
    obs, next_obs = torch.from_numpy(batch.obs), torch.from_numpy(batch.next_obs)
    with torch.no_grad():
        next_q = target(next_obs)
        if config.double:
            best = online(next_obs).argmax(1, keepdim=True)
            next_v = next_q.gather(1, best)[:, 0]
        else:
            next_v = next_q.max(1).values
        y = (
            torch.from_numpy(batch.reward)
            + config.gamma * (1 - torch.from_numpy(batch.terminated)) * next_v
        )
    q_sa = online(obs).gather(1, torch.from_numpy(batch.action)[:, None])[:, 0]
    if config.loss == "huber":
        loss = torch.nn.functional.smooth_l1_loss(q_sa, y)
    else:
        loss = torch.nn.functional.mse_loss(q_sa, y)
    optimizer.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(online.parameters(), config.grad_clip)
    optimizer.step()


def largest_difference(qlearn_net, torch_net):
    mine = [layer for layer in qlearn_net.layers if hasattr(layer, "W")]
    theirs = [m for m in torch_net if isinstance(m, torch.nn.Linear)]
    diff = scale = 0.0
    for a, b in zip(mine, theirs):
        for x, y in ((a.W, b.weight.detach().numpy().T), (a.b, b.bias.detach().numpy())):
            diff, scale = max(diff, float(np.abs(x - y).max())), max(scale, float(np.abs(x).max()))
    return diff, diff / scale


def main():
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, numpy {np.__version__}; 4-64-64-2, batch 64, float32")
    print(f"{'case':34s} {'step':>4s} {'max |diff|':>11s} {'relative':>10s}")
    for name, settings in CASES.items():
        config = DQNConfig(n_step=1, lr="1e-3", **settings)
        rng = np.random.default_rng(0)
        agent = DQNAgent(4, 2, config, rng)
        online, target = torch_net(agent.online), torch_net(agent.target)
        optimizer = torch.optim.Adam(online.parameters(), lr=1e-3)
        buffer = ReplayBuffer(1000, (4,), rng=rng)
        for _ in range(500):
            obs = rng.normal(size=4).astype(np.float32)
            action, reward, terminated = int(rng.integers(2)), rng.normal(), rng.random() < 0.1
            buffer.add(obs, action, reward, obs * 0.9, terminated)
        for step in range(1, 4):
            batch = buffer.sample(64)
            agent.update(batch)
            torch_update(online, target, optimizer, batch, config)
            diff, relative = largest_difference(agent.online, online)
            print(f"{name:34s} {step:4d} {diff:11.2e} {relative:10.2e}")


if __name__ == "__main__":
    main()
