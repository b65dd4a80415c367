"""PyTorch CPU reference for the training benchmark: the paper's policy network (docs/model.md §5),
one PPO minibatch step (forward, clipped surrogate, backward, Adam), samples per second.

Run by `cargo bench -p argus_nn --bench training`, which prints both figures side by side.
Usage: python bench/pytorch_train_step.py --batch 64 --threads 2 --seconds 3
"""
import argparse
import json
import time

import torch
from torch import nn


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=3.0)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    net = nn.Sequential(
        nn.Conv2d(4, 4, 2), nn.ReLU(), nn.Flatten(),
        nn.Linear(1600, 200), nn.ReLU(), nn.Linear(200, 200), nn.ReLU(), nn.Linear(200, 9),
    )
    opt = torch.optim.Adam(net.parameters(), lr=5e-5)
    obs = torch.rand(a.batch, 4, 21, 21)
    actions = torch.randint(0, 9, (a.batch,))
    adv = torch.randn(a.batch)
    logp_old = torch.full((a.batch,), -2.197)

    def step():
        logp = torch.log_softmax(net(obs), dim=1).gather(1, actions[:, None])[:, 0]
        ratio = torch.exp(logp - logp_old)
        loss = -torch.min(ratio * adv, ratio.clamp(0.9, 1.1) * adv).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    for _ in range(20):
        step()
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < a.seconds:
        step()
        n += 1
    dt = (time.perf_counter() - start) / n
    print(json.dumps({"batch": a.batch, "threads": a.threads, "ms_per_step": dt * 1e3,
                      "samples_per_s": a.batch / dt, "torch": torch.__version__}))


if __name__ == "__main__":
    main()
