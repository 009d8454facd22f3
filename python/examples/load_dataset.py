#!/usr/bin/env python3
"""Loads a cleanarena recording (robomimic's HDF5 layout, docs/recording.md) into numpy and
fits the paper's transition model offline from it.

    python3 python/examples/load_dataset.py DIR/dataset.hdf5 [--agent NAME] [--scenario NAME]

Eq. 9: t_ij counts the acted cells' pixels seen as class i before a clean and j after it —
`info/cell_transitions` of every step, exactly what an online learner counts; eq. 10:
P(j | i) = t_ij / Σ_j' t_ij', from a uniform prior of 1 per entry (the learner's default). For
one episode this is that episode's learned matrix, so a dataset recorded by the
transition-learner reproduces the matrices in episodes.jsonl.

Needs only Debian's python3-h5py and python3-numpy.
"""
import argparse
import json

import h5py
import numpy as np


def load(path):
    """Every demo as a dict of numpy arrays (obs/<key>, next_obs/<key>, info/<key>, actions,
    rewards, dones, states) plus its attributes, in demo order; and the file's env_args."""
    with h5py.File(path, "r") as f:
        data = f["data"]
        env_args = json.loads(data.attrs["env_args"])
        names = sorted(data.keys(), key=lambda n: int(n.split("_")[1]))
        demos = []
        for name in names:
            g = data[name]
            demo = {"name": name, "attrs": {k: (v.decode() if isinstance(v, bytes) else v) for k, v in g.attrs.items()}}
            g.visititems(lambda key, item: demo.__setitem__(key, item[()]) if isinstance(item, h5py.Dataset) else None)
            assert demo["actions"].shape[0] == demo["attrs"]["num_samples"], name
            demos.append(demo)
        masks = {k: [x.decode() for x in f["mask"][k][()]] for k in f["mask"]} if "mask" in f else {}
    return env_args, demos, masks


def fit_transition(demos, prior=1.0):
    """Eq. 9-10 over the demos' cell transitions: P(j | i), rows summing to 1."""
    k = demos[0]["info/cell_transitions"].shape[1]
    counts = np.full((k, k), prior)
    for d in demos:
        counts += d["info/cell_transitions"].sum(axis=0)
    return counts / counts.sum(axis=1, keepdims=True)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("file")
    p.add_argument("--agent")
    p.add_argument("--scenario")
    a = p.parse_args()
    env_args, demos, masks = load(a.file)
    picked = [d for d in demos if (a.agent is None or d["attrs"]["agent"] == a.agent) and
              (a.scenario is None or d["attrs"]["scenario"] == a.scenario)]
    if not picked:
        raise SystemExit("no demo matches")
    steps = sum(d["actions"].shape[0] for d in picked)
    print(f"{a.file}: {len(demos)} demos ({env_args['env_name']}), {len(picked)} picked, {steps} steps; "
          f"train/valid {len(masks.get('train', []))}/{len(masks.get('valid', []))}")
    print("obs/class_probs", picked[0]["obs/class_probs"].shape, picked[0]["obs/class_probs"].dtype)
    np.set_printoptions(precision=3, suppress=True)
    print("P(j | i) fitted offline (eq. 9-10):")
    print(fit_transition(picked))


if __name__ == "__main__":
    main()
