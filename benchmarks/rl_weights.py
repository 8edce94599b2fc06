"""Ship trained SARL/RGL runs as the package's weights, record their validation outcomes, plot
their training curves.

    python benchmarks/rl_weights.py ship RUN_DIR...     # RUN_DIR from `crowdnav train --out`
    python benchmarks/rl_weights.py outcomes [--scenes 20]
    python benchmarks/rl_weights.py plot [--out docs/rl_training.png] RUN_DIR...

``ship`` copies each run's ``model.pt`` to ``crowdnav/policies/weights/{policy}_n{N}.pt`` with a
JSON sidecar (command, seed, timesteps, training times, validation results: from the run's
``train.json``). A run stopped before its end (no final validation in ``train.json``) ships its
validation-selected checkpoint so far (``checkpoints/model_{step}.pt``, marked ``"partial"``),
measured here on the whole validation split. ``outcomes`` runs every shipped model on the first
doorway validation scenes and writes ``weights/val_outcomes.json``, which the test suite
reproduces exactly. ``plot`` draws the validation success at each checkpoint and the training
episodes' success.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
from pathlib import Path

import torch
from crowdnav.policies import make_policy
from crowdnav.policies.training import evaluate, summary
from crowdnav.policies.value_rl import WEIGHTS_DIR

MODELS = ("sarl_n3", "rgl_n3", "sarl_n5", "rgl_n5")


def ship(runs: list[Path]) -> None:
    WEIGHTS_DIR.mkdir(parents=True, exist_ok=True)
    for run in runs:
        record = json.loads((run / "train.json").read_text())
        cfg = record["config"]
        name = f"{cfg['policy']}_n{cfg['humans']}"
        partial = "validation" not in record
        if partial:  # stopped early: its best checkpoint so far, validated here
            step = record["best"]["timesteps"]
            shutil.copyfile(run / "checkpoints" / f"model_{step}.pt", WEIGHTS_DIR / f"{name}.pt")
            torch.set_num_threads(1)
            policy = make_policy(cfg["policy"], weights=WEIGHTS_DIR / f"{name}.pt")
            result = evaluate(policy, cfg["humans"], range(100), cfg["sim"])
            record["validation"] = {"split": f"doorway-n{cfg['humans']}-val", "sim": cfg["sim"],
                                    **summary(result)}
            record["selected_timesteps"] = step
        else:
            shutil.copyfile(run / "model.pt", WEIGHTS_DIR / f"{name}.pt")
        seconds = record["training_seconds"]
        sidecar = {
            "policy": cfg["policy"], "humans": cfg["humans"], "command": record["command"],
            "seed": cfg["seed"], "family": cfg["family"], "sim": cfg["sim"],
            "timesteps": record["timesteps_done"], "partial": partial,
            "selected_timesteps": record.get("selected_timesteps", record["timesteps_done"]),
            "training_seconds": {**seconds, "total": seconds["imitation"] + seconds["dqn"]},
            "imitation": record.get("imitation"), "validation": record.get("validation"),
            "curve": record.get("curve"), "config": cfg,
            "torch": torch.__version__,
        }  # fmt: skip
        (WEIGHTS_DIR / f"{name}.json").write_text(json.dumps(sidecar, indent=2) + "\n")
        print(f"shipped {name}: validation {record.get('validation')}")


def outcomes(scenes: int) -> None:
    torch.set_num_threads(1)
    out = {}
    for name in MODELS:
        kind, n = name.split("_n")
        policy = make_policy(kind, weights=WEIGHTS_DIR / f"{name}.pt")
        result = evaluate(policy, int(n), list(range(scenes)))
        out[name] = {"split": f"doorway-n{n}-val", "scenarios": list(range(scenes)),
                     "summary": summary(result), "outcomes": result}
        print(name, out[name]["summary"])
    (WEIGHTS_DIR / "val_outcomes.json").write_text(json.dumps(out, indent=1) + "\n")


def plot(runs: list[Path], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    used: set[str] = set()
    for run in runs:
        record = json.loads((run / "train.json").read_text())
        cfg = record["config"]
        label = f"{cfg['policy'].upper()} N={cfg['humans']}"
        label = f"{label} ({run.name})" if label in used else label  # two runs of one model
        used.add(label)
        curve = record.get("curve", [])
        line, = ax1.plot([p["timesteps"] for p in curve], [p["success_rate"] for p in curve],
                         marker="o", ms=3, label=label)
        with (run / "episodes.csv").open() as f:
            rows = list(csv.DictReader(f))
        steps = [int(r["timesteps"]) for r in rows]
        ok = [float(r["success"] == "True") for r in rows]
        window = 50
        rolling = [sum(ok[max(0, i - window + 1):i + 1]) / len(ok[max(0, i - window + 1):i + 1])
                   for i in range(len(ok))]
        ax2.plot(steps, rolling, color=line.get_color(), label=label)
    ax1.set(xlabel="DQN timesteps (0: after imitation learning)",
            ylabel="success rate", title="doorway validation (first 20 scenes)", ylim=(0, 1.02))
    ax2.set(xlabel="DQN timesteps", ylabel="success rate",
            title="training episodes (rolling 50; epsilon 0.05, random warm-up)", ylim=(0, 1.02))
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="action", required=True)
    s = sub.add_parser("ship", help="copy runs' model.pt and a JSON sidecar into the package")
    s.add_argument("runs", nargs="+", type=Path)
    o = sub.add_parser("outcomes", help="record the shipped models' validation outcomes")
    o.add_argument("--scenes", type=int, default=20)
    g = sub.add_parser("plot", help="training curves PNG")
    g.add_argument("runs", nargs="+", type=Path)
    g.add_argument("--out", type=Path, default=Path("docs/rl_training.png"))
    args = p.parse_args(argv)
    if args.action == "ship":
        ship(args.runs)
    elif args.action == "outcomes":
        outcomes(args.scenes)
    else:
        plot(args.runs, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
