"""Leaderboard figures: per scene, target points per second against episodes with a collision and against the
action adjustment rate, one marker per shield, one colour per policy; error bars: the leaderboard's 95 % intervals
(rates: Wilson over the pooled episodes; target points per second: t over seeds; none with one seed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

MARKERS = {"none": "x", "kinematic": "o", "qp": "s", "braking": "D", "penalty_soft": "^", "penalty_hard": "v"}
COLOURS = {"random": "#1f77b4", "scripted_reach": "#d62728"}


def plot_leaderboard(table: list[dict], out_dir: Path) -> list[Path]:
    """Write out_dir/leaderboard.png from an aggregated leaderboard (`benchmark.leaderboard.aggregate`)."""
    if not table:
        raise ValueError("no results to plot")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    scenes = sorted({e["scene"] for e in table})
    fig, axes = plt.subplots(len(scenes), 2, figsize=(10, 3.2 * len(scenes)), squeeze=False)
    for row, scene in zip(axes, scenes):
        entries = [e for e in table if e["scene"] == scene]
        for ax, (x, label) in zip(row, (("collision_any", "episodes with a collision"),
                                        ("adjustment_rate", "action adjustment rate"))):
            for e in entries:
                ax.errorbar(e[x], e["targets_per_second"], xerr=_ci(e, x), yerr=_ci(e, "targets_per_second"),
                            marker=MARKERS.get(e["shield"], "*"), color=COLOURS.get(e["policy"], "k"),
                            markersize=8, linestyle="none", capsize=3)
            ax.set_xlabel(label)
            ax.set_ylabel("target points per second")
            ax.set_title(f"{scene} ({entries[0]['task']}, {entries[0]['targets']} targets)", fontsize=9)
            ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], marker=m, linestyle="none", color="k", label=s) for s, m in MARKERS.items()
               if any(e["shield"] == s for e in table)]
    handles += [plt.Line2D([], [], marker="o", linestyle="none", color=c, label=p) for p, c in COLOURS.items()
                if any(e["policy"] == p for e in table)]
    fig.legend(handles=handles, loc="upper center", ncol=len(handles), fontsize=8)
    fig.text(0.01, 0.005, "error bars: 95 % intervals; rates: Wilson over the pooled episodes, target points/s: t "
                          "over seeds (none with one seed)", fontsize=7, va="bottom")
    fig.tight_layout(rect=(0, 0.02, 1, 0.97))
    path = out_dir / "leaderboard.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written


def _ci(entry, key):
    """The interval (low, high) as matplotlib's asymmetric error [[below], [above]], or None."""
    interval, value = entry.get(key + "_ci"), entry[key]
    if interval is None or not np.isfinite(value) or not np.all(np.isfinite(interval)):
        return None
    return [[max(value - interval[0], 0.0)], [max(interval[1] - value, 0.0)]]
