"""How a training run's action noise (the Gaussian's std, mean over action components) grew: its value at a few
points of the run, read from the run's own log (progress.json's `action_std`, or rsl-rl's tensorboard scalar
`Model/mean_policy_std` for runs made before progress.json recorded it). Actions are clipped to [-1, 1], so a std
far above 1 means that what PPO executes and learns from is a random corner whatever the mean says, while the
mean, which the tables evaluate, gets almost no gradient (TrainConfig.max_std).

    python scripts/action_noise.py --out results/diagnostics/action_noise.txt runs/cpu/<run> ...
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs


def noise_curve(run: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """(iterations, std per iteration, env steps per iteration) of a run directory."""
    config = json.loads((run / "config.json").read_text())["config"]
    per_iteration = config["steps_per_iteration"] * config["env"]["num_worlds"]
    records = json.loads((run / "progress.json").read_text()) if (run / "progress.json").is_file() else []
    if records and all(r.get("action_std") is not None for r in records):
        return (np.array([r["iteration"] for r in records]), np.array([r["action_std"] for r in records]),
                per_iteration)
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    values = {}
    for events in sorted((run / "tensorboard").glob("events.out.tfevents.*")):  # a resumed run: one file per call
        acc = EventAccumulator(str(events), size_guidance={"scalars": 0})
        acc.Reload()
        if "Model/mean_policy_std" in acc.Tags()["scalars"]:
            for s in acc.Scalars("Model/mean_policy_std"):
                values[s.step] = s.value
    if not values:
        raise SystemExit(f"{run}: no action std in progress.json nor in its tensorboard log")
    order = sorted(values)
    return np.array(order), np.array([values[k] for k in order]), per_iteration


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="training run directories (config.json, progress.json)")
    parser.add_argument("--points", type=int, default=6, help="points of each run to report, evenly spaced")
    parser.add_argument("--out", default=None, help="also append the report to this file")
    args = parser.parse_args()
    report = Report("action_noise.py")
    report("mean action std (the Gaussian's, over action components) along each run: iteration (env steps) = std")
    for run in args.runs:
        iterations, std, per_iteration = noise_curve(run)
        picks = np.unique(np.linspace(0, len(iterations) - 1, args.points).round().astype(int))
        points = ", ".join(f"{iterations[k]} ({(iterations[k] + 1) * per_iteration:.1e}) = {std[k]:.2f}"
                           for k in picks)
        report(f"  {run}: {points}")
    report.save(args.out, append=False)


if __name__ == "__main__":
    main()
