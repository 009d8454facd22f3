#!/usr/bin/env python3
"""Trains a linear-softmax policy with REINFORCE on a cleanarena server and compares it with
the random policy on held-out seeds.

    PYTHONPATH=build/python:python python3 python/examples/train_policy.py --serve
    PYTHONPATH=build/python:python python3 python/examples/train_policy.py --address host:port

The policy scores each cell a from what the agent observes: the cell's class distribution
P(s_a = j) and the tool's travel to it (metres); STOP has a score of its own. Nothing tells it
which class is dirt: it learns that from the rewards (eq. 5). Training runs on a vector session
(N envs stepped in one call, same-step autoreset); evaluation runs whole episodes. Only Debian's
python3, python3-numpy and python3-grpcio are needed.
"""
import argparse
import sys
import time

import numpy as np

import cleanarena


def travel_table(spec):
    """Travel between cell centres, metres, [n, n], in the spec's distance metric."""
    r, c = np.divmod(np.arange(spec.rows * spec.cols), spec.cols)
    dr, dc = np.abs(r[:, None] - r[None, :]), np.abs(c[:, None] - c[None, :])
    if spec.distance_metric == "manhattan":
        d = dr + dc
    elif spec.distance_metric == "chebyshev":
        d = np.maximum(dr, dc)
    else:
        d = np.hypot(dr, dc)
    return d * spec.cell_size_m


class LinearSoftmaxPolicy:
    """logit(a) = w_class · P(s_a) + w_travel · travel(tool, a) for cells, w_stop for STOP."""

    def __init__(self, spec, rng):
        self.k = spec.num_classes
        self.travel = travel_table(spec)
        self.theta = np.zeros(self.k + 2)  # w_class (k), w_travel, w_stop: uniform at first
        self.rng = rng

    def features(self, obs):
        """[N, n + 1, k + 2] features of every action of every env."""
        probs = obs["class_probs"].reshape(-1, *obs["class_probs"].shape[-2:])  # [N, n, k]
        tool = np.asarray(obs["tool_cell"]).reshape(-1)
        N, n, k = probs.shape
        phi = np.zeros((N, n + 1, k + 2))
        phi[:, :n, :k] = probs
        phi[:, :n, k] = self.travel[tool]
        phi[:, n, k + 1] = 1.0
        return phi

    def distribution(self, phi, mask):
        logits = phi @ self.theta
        logits = np.where(mask.reshape(logits.shape) > 0, logits, -np.inf)
        logits -= logits.max(axis=1, keepdims=True)
        p = np.exp(logits)
        return p / p.sum(axis=1, keepdims=True)

    def act(self, obs, mask):
        phi = self.features(obs)
        p = self.distribution(phi, mask)
        u = self.rng.random((p.shape[0], 1))
        actions = np.minimum((p.cumsum(axis=1) < u).sum(axis=1), p.shape[1] - 1)
        # ∇θ log π(a) = φ(a) − E_π[φ]
        grad = phi[np.arange(len(actions)), actions] - np.einsum("na,naf->nf", p, phi)
        return actions, grad


def train(venv, policy, iterations, horizon=40, gamma=0.9, lr=0.3, log=print):
    """REINFORCE with a per-step mean baseline over rollouts of `horizon` steps of N envs,
    ascended with Adam."""
    obs, info = venv.reset(seed=0)
    N = venv.num_envs
    m, v = np.zeros_like(policy.theta), np.zeros_like(policy.theta)
    for it in range(iterations):
        grads, rewards, dones = [], [], []
        for _ in range(horizon):
            actions, grad = policy.act(obs, info["action_mask"])
            obs, reward, terminated, truncated, info = venv.step(actions)
            grads.append(grad)
            rewards.append(reward)
            dones.append(terminated | truncated)
        returns = np.zeros((horizon, N))
        ret = np.zeros(N)
        for t in reversed(range(horizon)):  # returns to go, cut where an episode ended
            ret = rewards[t] + gamma * ret * (~dones[t])
            returns[t] = ret
        adv = (returns - returns.mean(axis=1, keepdims=True)) / (returns.std() + 1e-8)
        g = np.einsum("tn,tnf->f", adv, np.stack(grads)) / (horizon * N)
        m = 0.9 * m + 0.1 * g
        v = 0.999 * v + 0.001 * g * g
        policy.theta += lr * (m / (1 - 0.9 ** (it + 1))) / (np.sqrt(v / (1 - 0.999 ** (it + 1))) + 1e-8)
        if log and (it % 10 == 0 or it == iterations - 1):
            log(f"iteration {it:4d}: mean reward per action {np.mean(rewards):+.4f}")


def evaluate(env, act, seeds, max_actions=None):
    """Whole episodes on `seeds`; returns (mean return, mean final dirt fraction). The dirt
    fraction is the server's privileged ground truth, read for the evaluation only."""
    totals, dirt = [], []
    for seed in seeds:
        obs, info = env.reset(seed=int(seed))
        total, steps, done = 0.0, 0, False
        while not done and (max_actions is None or steps < max_actions):
            obs, reward, terminated, truncated, info = env.step(int(act(obs, info)))
            total += reward
            steps += 1
            done = terminated or truncated
        totals.append(total)
        dirt.append(info["privileged"]["dirt_fraction"])
    return float(np.mean(totals)), float(np.mean(dirt))


def run(address, scenario="paper-env-1", iterations=60, num_envs=16, eval_seeds=range(1000, 1008),
        max_actions=60, seed=0, log=print):
    """Trains on `address` and returns {"trained": (return, dirt), "random": (return, dirt)}."""
    rng = np.random.default_rng(seed)
    with cleanarena.make(scenario, address=address, fidelity="grid", num_envs=num_envs,
                         autoreset="same_step", seed=seed, stream=True) as venv:
        policy = LinearSoftmaxPolicy(venv._session.spec, rng)
        t0 = time.perf_counter()
        train(venv, policy, iterations, log=log)
        if log:
            log(f"trained in {time.perf_counter() - t0:.1f} s; weights: class {np.round(policy.theta[:-2], 2)}, "
                f"travel {policy.theta[-2]:+.2f}, stop {policy.theta[-1]:+.2f}")
    results = {}
    with cleanarena.make(scenario, address=address, fidelity="grid") as env:
        def trained(obs, info):
            return policy.act({k: v[None] for k, v in obs.items()}, info["action_mask"][None])[0][0]

        def uniform(obs, info):
            return rng.choice(np.flatnonzero(info["action_mask"]))

        results["trained"] = evaluate(env, trained, eval_seeds, max_actions)
        results["random"] = evaluate(env, uniform, eval_seeds, max_actions)
    if log:
        log(f"{'policy':8s} {'return':>8s} {'dirt left':>10s}   ({len(eval_seeds)} held-out seeds, "
            f"{max_actions} actions each)")
        for name, (ret, dirt) in results.items():
            log(f"{name:8s} {ret:+8.3f} {100 * dirt:9.1f}%")
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--address", help="host:port of a running `cleanarena serve`")
    where.add_argument("--serve", action="store_true", help="start a local server (CLEANARENA_BIN or build/bin/cleanarena)")
    parser.add_argument("--scenario", default="paper-env-1")
    parser.add_argument("--iterations", type=int, default=60)
    parser.add_argument("--num-envs", type=int, default=16)
    args = parser.parse_args()
    if args.iterations < 1 or args.num_envs < 1:
        parser.error("--iterations and --num-envs must be at least 1")
    server = cleanarena.LocalServer() if args.serve else None
    try:
        results = run(server.address if server else args.address, args.scenario, args.iterations, args.num_envs)
    finally:
        if server:
            server.stop()
    return 0 if results["trained"][0] > results["random"][0] else 1


if __name__ == "__main__":
    sys.exit(main())
