"""Learning curves of rl-zoo3 runs from their Monitor logs (episode return against timesteps).

    python -m rl_zoo3.train --algo ppo --env friction_env/Braking-v0 --gym-packages friction_env \\
        --conf-file agents/rl_zoo/ppo.yml -n 100000 --log-folder out/zoo --eval-freq -1 --seed 0
    python -m agents.rl_zoo.plot_curves out/zoo --out docs/figures/rl_zoo_curves.png

Every ``<log-folder>/<algo>/<env>_<n>/`` run found is one panel line; a run's Monitor files
(``*.monitor.csv``, one per env copy) are merged in the order of their wall times, and the curve is
the running mean over ``--window`` episodes.
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np


def load_run(folder: pathlib.Path) -> tuple[np.ndarray, np.ndarray]:
    """(timesteps at each episode end, episode returns) of one rl-zoo3 run folder."""
    rows = []
    for f in sorted(folder.rglob("*.monitor.csv")):
        with open(f) as fh:
            lines = fh.read().splitlines()[2:]  # a JSON header, then "r,l,t"
        for line in lines:
            r, length, t = line.split(",")[:3]
            rows.append((float(t), float(r), int(float(length))))
    if not rows:
        raise SystemExit(f"{folder}: no *.monitor.csv (was the run started with rl_zoo3.train?)")
    rows.sort()
    ret = np.array([r for _t, r, _l in rows])
    steps = np.cumsum([n for _t, _r, n in rows])
    return steps, ret


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log_folder")
    ap.add_argument("--out", required=True, help="PNG to write")
    ap.add_argument("--window", type=int, default=50, help="running-mean window [episodes]")
    args = ap.parse_args(argv)
    if args.window < 1:
        raise SystemExit(f"--window = {args.window}: must be at least 1")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = sorted(p for p in pathlib.Path(args.log_folder).glob("*/*") if p.is_dir() and any(p.rglob("*.monitor.csv")))
    if not runs:
        raise SystemExit(f"{args.log_folder}: no rl-zoo3 runs with Monitor logs")
    envs = sorted({p.name.rsplit("_", 1)[0] for p in runs})
    fig, axes = plt.subplots(1, len(envs), figsize=(5.5 * len(envs), 3.8), squeeze=False)
    for ax, env in zip(axes[0], envs):
        for p in runs:
            if p.name.rsplit("_", 1)[0] != env:
                continue
            steps, ret = load_run(p)
            w = min(args.window, len(ret))
            mean = np.convolve(ret, np.ones(w) / w, mode="valid")
            ax.plot(steps[w - 1:], mean, label=f"{p.parent.name} {p.name}")
        ax.set_title(env.replace("friction_env-", "friction_env/"))
        ax.set_xlabel("timesteps")
        ax.set_ylabel(f"episode return (running mean of {args.window})")
        ax.legend(fontsize=7)
    fig.tight_layout()
    pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
