"""PyTorch CPU reference for the training benchmark: the paper's networks (docs/model.md §5),
one PPO minibatch step, samples per second.

--nets 1 times the policy net alone (forward, clipped surrogate, backward, Adam); --nets 2 times
a whole PPO update of one minibatch as argus_trainer makes it: the policy step, then the value
net's step (squared return error). --adam picks torch.optim.Adam's implementation (`fused` is
PyTorch's fastest on CPU), --jit runs the nets through torch.jit.trace (absent from PyTorch
2.16 on: the script then exits with status 3 and says so), --compile through torch.compile
(its compilation happens in the warm-up steps, outside the timing).

Run by `cargo bench -p argus_nn --bench training`, which tries every configuration, one process
per run, and prints the best beside argus_nn.
Usage: python bench/pytorch_train_step.py --batch 64 --threads 2 --seconds 2 --adam fused --nets 2
"""
import argparse
import json
import sys
import time

import torch
from torch import nn


def network(out):
    return nn.Sequential(
        nn.Conv2d(4, 4, 2), nn.ReLU(), nn.Flatten(),
        nn.Linear(1600, 200), nn.ReLU(), nn.Linear(200, 200), nn.ReLU(), nn.Linear(200, out),
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--adam", choices=["foreach", "fused", "plain"], default="foreach")
    ap.add_argument("--jit", action="store_true")
    ap.add_argument("--compile", action="store_true")
    ap.add_argument("--nets", type=int, choices=[1, 2], default=1)
    a = ap.parse_args()
    if a.jit and not hasattr(torch.jit, "trace"):
        print(f"torch {torch.__version__} has no torch.jit.trace", file=sys.stderr)
        sys.exit(3)
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    obs = torch.rand(a.batch, 4, 21, 21)
    actions = torch.randint(0, 9, (a.batch,))
    adv = torch.randn(a.batch)
    logp_old = torch.full((a.batch,), -2.197)
    returns = torch.randn(a.batch)
    kind = {"fused": {"fused": True}, "foreach": {"foreach": True}, "plain": {"foreach": False}}

    def prepared(out):
        net = network(out)
        opt = torch.optim.Adam(net.parameters(), lr=5e-5, **kind[a.adam])
        if a.jit:
            net = torch.jit.trace(net, obs)
        if a.compile:
            net = torch.compile(net)
        return net, opt

    policy, policy_opt = prepared(9)
    value, value_opt = prepared(1)

    def policy_step():
        logp = torch.log_softmax(policy(obs), dim=1).gather(1, actions[:, None])[:, 0]
        ratio = torch.exp(logp - logp_old)
        loss = -torch.min(ratio * adv, ratio.clamp(0.9, 1.1) * adv).mean()
        policy_opt.zero_grad()
        loss.backward()
        policy_opt.step()

    def value_step():
        loss = ((value(obs)[:, 0] - returns) ** 2).mean()
        value_opt.zero_grad()
        loss.backward()
        value_opt.step()

    def step():
        policy_step()
        if a.nets == 2:
            value_step()

    for _ in range(20):
        step()
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < a.seconds:
        step()
        n += 1
    dt = (time.perf_counter() - start) / n
    print(json.dumps({"batch": a.batch, "threads": a.threads, "adam": a.adam, "jit": a.jit,
                      "compile": a.compile, "nets": a.nets, "ms_per_step": dt * 1e3,
                      "samples_per_s": a.batch / dt, "torch": torch.__version__}))


if __name__ == "__main__":
    main()
