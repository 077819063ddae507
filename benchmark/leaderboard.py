"""The leaderboard: rows of the results CSVs aggregated per configuration, and its rendering (a Rich table for
the terminal, Markdown for `results/leaderboard.md`)."""

from __future__ import annotations

import math

import numpy as np

from benchmark.runner import METRICS


def aggregate(rows: list[dict]) -> list[dict]:
    """Per configuration (scene, task, targets, shield, policy and the rest of the config hash): mean and 95 %
    confidence half-width over seeds of each metric."""
    from scipy import stats

    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault((r["scene"], r["task"], r["targets"], r["shield"], r["policy"], r["config_hash"]),
                          []).append(r)
    table = []
    for key, group in sorted(groups.items()):
        entry = dict(zip(("scene", "task", "targets", "shield", "policy", "config_hash"), key))
        entry["seeds"] = len(group)
        entry["episodes"] = sum(r["episodes"] for r in group)
        for m in METRICS:
            values = np.array([r[m] for r in group], float)
            values = values[np.isfinite(values)]
            if values.size == 0:
                entry[m], entry[m + "_ci"] = math.nan, math.nan
                continue
            entry[m] = float(values.mean())
            entry[m + "_ci"] = float(stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / np.sqrt(values.size)) \
                if values.size > 1 else math.nan
        table.append(entry)
    return table


def _with_ci(entry: dict, key: str, fmt: str, sep: str) -> str:
    half = entry[key + "_ci"]
    return fmt.format(entry[key]) + ("" if not np.isfinite(half) else sep + fmt.format(half))


def rich_table(table: list[dict], title: str):
    """The aggregated leaderboard as a Rich table."""
    from rich.table import Table

    view = Table(title=title)
    for col in ("scene", "shield", "policy", "seeds", "episodes", "targets/s", "collisions", "adjustment",
                "closest (cm)", "kin. violations", "real-time"):
        view.add_column(col, justify="right")
    for e in table:
        view.add_row(e["scene"], e["shield"], e["policy"], str(e["seeds"]), str(e["episodes"]),
                     _with_ci(e, "targets_per_second", "{:.2f}", " +- "),
                     _with_ci(e, "collision_any", "{:.0%}", " +- "), _with_ci(e, "adjustment_rate", "{:.1%}", " +- "),
                     f"{e['closest_distance'] * 100:.2f}", f"{e['kinematic_violation_rate']:.1%}",
                     f"{e['real_time_ratio']:.2%}")
    return view


def markdown(table: list[dict]) -> str:
    """The aggregated leaderboard as a Markdown table."""
    lines = ["| scene | shield | policy | episodes | target points/s | episodes with collision | adjustment rate |"
             " closest distance | kinematic violations |", "|" + " --- |" * 9]
    for e in table:
        lines.append(f"| {e['scene']} | {e['shield']} | {e['policy']} | {e['episodes']} | "
                     f"{_with_ci(e, 'targets_per_second', '{:.2f}', ' ± ')} | "
                     f"{_with_ci(e, 'collision_any', '{:.0%}', ' ± ')} | "
                     f"{_with_ci(e, 'adjustment_rate', '{:.1%}', ' ± ')} | {e['closest_distance'] * 100:.2f} cm | "
                     f"{e['kinematic_violation_rate']:.1%} |")
    return "\n".join(lines) + "\n"
