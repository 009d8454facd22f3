#!/usr/bin/env python3
"""Draws a tournament report's figures from DIR/summary.json and DIR/episodes.jsonl:
  fig7_dirt_<scenario>.png     dirt fraction vs cleaning actions, mean with +-2 sigma bands
  fig6_matrix_<scenario>.png   the transition-learner's mean learned matrix (class colours)
  fig4b_path_<scenario>.png    one learner episode's executed path over the discretised table
Usage: plot_report.py DIR. Needs Debian's python3-matplotlib; files are written atomically."""
import json
import os
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save(fig, path):
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".png")
    os.close(fd)
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    out = sys.argv[1]
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    episodes = []
    with open(os.path.join(out, "episodes.jsonl")) as f:
        for line in f:
            line = line.strip()
            if line:
                episodes.append(json.loads(line))
    written = []
    for scenario, agents in summary["scenarios"].items():
        # Fig. 7
        fig, ax = plt.subplots(figsize=(7, 4))
        for agent, s in sorted(agents.items()):
            mean = [100 * x for x in s["dirt_curve"]["mean"]]
            band = [100 * x for x in s["dirt_curve"]["two_sigma"]]
            xs = list(range(len(mean)))
            label = agent + (" (privileged)" if s.get("privileged") else "")
            line, = ax.plot(xs, mean, label=label)
            ax.fill_between(xs, [max(0, m - b) for m, b in zip(mean, band)],
                            [min(100, m + b) for m, b in zip(mean, band)], color=line.get_color(), alpha=0.15)
        ax.set_xlabel("cleaning actions")
        ax.set_ylabel("dirt left [%]")
        ax.set_title(f"{scenario}: dirt vs actions (mean, ±2σ; {summary['fidelity']})")
        ax.set_ylim(0, 105)
        ax.legend(fontsize=8)
        path = os.path.join(out, f"fig7_dirt_{scenario}.png")
        save(fig, path)
        written.append(path)
        learner = [e for e in episodes if e["scenario"] == scenario and e["agent"] == "transition-learner"]
        # Fig. 6
        if "transition-learner" in agents and "mean_learned_transition" in agents["transition-learner"]:
            m = agents["transition-learner"]["mean_learned_transition"]
            k = int(round(len(m) ** 0.5))
            colors = learner[0]["class_colors"] if learner and learner[0]["class_colors"] else None
            fig, ax = plt.subplots(figsize=(4.5, 4))
            grid = [m[i * k:(i + 1) * k] for i in range(k)]
            ax.imshow(grid, cmap="Greys", vmin=0, vmax=1)
            for i in range(k):
                for j in range(k):
                    ax.text(j, i, f"{grid[i][j]:.2f}", ha="center", va="center",
                            color="white" if grid[i][j] > 0.5 else "black")
            ax.set_xticks(range(k))
            ax.set_yticks(range(k))
            ax.set_xticklabels([str(j + 1) for j in range(k)])
            ax.set_yticklabels([str(i + 1) for i in range(k)])
            if colors:
                for j in range(k):
                    c = colors[3 * j:3 * j + 3]
                    ax.add_patch(plt.Rectangle((j - 0.5, k - 0.45), 1, 0.3, color=c, clip_on=False))
                    ax.add_patch(plt.Rectangle((-0.85, j - 0.5), 0.3, 1, color=c, clip_on=False))
            ax.set_xlabel("class after cleaning")
            ax.set_ylabel("class before cleaning")
            ax.set_title(f"{scenario}: learned P(j | i)")
            path = os.path.join(out, f"fig6_matrix_{scenario}.png")
            save(fig, path)
            written.append(path)
        # Fig. 4b
        if learner and learner[0]["final_dominant_class"]:
            e = learner[0]
            dom, colors = e["final_dominant_class"], e["class_colors"]
            n = len(dom)
            rows, cols = e["rows"], e["cols"]
            fig, ax = plt.subplots(figsize=(4, 6))
            img = [[colors[3 * dom[r * cols + c]:3 * dom[r * cols + c] + 3] if colors else [0.8] * 3
                    for c in range(cols)] for r in range(rows)]
            ax.imshow(img, origin="lower")
            cells = [a for a in e["actions"] if a < n]
            xs = [a % cols for a in cells]
            ys = [a // cols for a in cells]
            ax.plot(xs, ys, "-o", color="tab:blue", markersize=3, linewidth=1)
            if cells:
                ax.plot(xs[0], ys[0], "o", color="blue", markersize=8)
            ax.set_title(f"{scenario} seed {e['seed']}: executed path ({len(cells)} cleans)")
            ax.set_xticks([])
            ax.set_yticks([])
            path = os.path.join(out, f"fig4b_path_{scenario}.png")
            save(fig, path)
            written.append(path)
    for p in written:
        print(f"plot: {p}")


if __name__ == "__main__":
    main()
