"""Were the committed agents still learning when their training stopped? Per published agent
(results/policies/<name>/progress.json.gz), a metric of its training episodes averaged over equal parts of the run
(quarters by default) or over windows of a fixed number of iterations, weighted by the episodes that ended in each
iteration:

    python scripts/learning_curves.py --metric targets_per_second --parts 4 \
        --out results/diagnostics/learning_curves_table_5_1.txt human-single-risk-* space-single-risk-A-14pct-s0
    python scripts/learning_curves.py --env-steps 4 space-single-risk-A-14pct-s0 runs/cpu/RUN  # by env steps
    python scripts/learning_curves.py --metric collision --window 200 \
        --out results/diagnostics/learning_curves_ball_backup.txt \
        ball-backup-continue-s0 ball-backup-relative-continue-s0
"""

from __future__ import annotations

import argparse
import fnmatch
from pathlib import Path

import numpy as np

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs

POLICIES = Path(__file__).resolve().parents[1] / "results" / "policies"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="+", help="folders of results/policies/ (shell-style patterns allowed) or "
                        "run directories (a path with a /)")
    parser.add_argument("--metric", default="targets_per_second", help="a key of the records, e.g. collision")
    parser.add_argument("--parts", type=int, default=4, help="equal parts of each run (ignored with --window)")
    parser.add_argument("--window", type=int, default=None, help="iterations per window instead of parts")
    parser.add_argument("--env-steps", type=float, default=None,
                        help="millions of env steps per window instead (runs of different batch sizes side by side)")
    parser.add_argument("--out", default=None, help="also write the report to this file")
    args = parser.parse_args()
    report = Report("learning_curves.py")

    from benchmark.training.trainer import read_curve

    runs = [Path(n) for n in args.names if "/" in n]  # a run directory (runs/...) before it is published
    folders = sorted({p.name for p in POLICIES.iterdir() for pattern in args.names
                      if "/" not in pattern and fnmatch.fnmatch(p.name, pattern)})
    if not folders and not runs:
        raise SystemExit(f"no folder of {POLICIES} matches {' '.join(args.names)}")
    for folder in [POLICIES / f for f in folders] + runs:
        name = folder.name if folder.parent == POLICIES else str(folder)
        records = read_curve(folder)
        if not any(args.metric in r for r in records):
            raise SystemExit(f"{name}: no metric {args.metric!r}; the records have {', '.join(records[0])}")
        # an iteration in which no episode ended has no episode metrics (the first ones of a run, and after a
        # resume that restarts the episodes: moving obstacles, dynamic fidelity); it weighs nothing
        value = np.array([r.get(args.metric, np.nan) for r in records], float)
        weight = np.array([r.get("episodes_ended", 1) if args.metric in r else 0 for r in records], float)
        n = len(records)
        if args.env_steps:  # iteration edges where each window of env steps begins
            steps = np.array([r["env_steps"] for r in records], float) / (args.env_steps * 1e6)
            edges = list(np.searchsorted(steps, np.arange(0, np.ceil(steps[-1])), side="right")) + [n]
            edges = sorted(set(edges))
        else:
            edges = list(range(0, n, args.window)) + [n] if args.window else \
                [round(i * n / args.parts) for i in range(args.parts + 1)]
        cells = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            w = weight[lo:hi]
            mean = np.average(np.nan_to_num(value[lo:hi]), weights=w) if w.sum() > 0 else float("nan")
            where = f"{records[lo]['env_steps'] / 1e6:.1f}-{records[hi - 1]['env_steps'] / 1e6:.1f}M" \
                if args.env_steps else f"{lo}-{hi - 1}"
            cells.append(f"{where}: {mean:.3f}")
        report(f"{name} ({n} iterations, {records[-1]['env_steps'] / 1e6:.1f}M env steps, {args.metric}): "
               + ", ".join(cells))
    report.save(args.out)


if __name__ == "__main__":
    main()
