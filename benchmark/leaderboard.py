"""The leaderboard: rows of the results CSVs aggregated per configuration and benchmark version, and its rendering
(a Rich table for the terminal, Markdown for `results/leaderboard.md`).

Intervals (95 %), stored per entry as `<metric>_ci` = (low, high) or None and `<metric>_interval` = a label:
- collision rates and torque violations (per episode: yes or no): Wilson score interval over the pooled episodes
  of all seeds (rate x episodes = episodes with the event); it stays inside [0, 1].
- adjustment and kinematic-violation rates (per episode: a fraction of its decisions): the CSV keeps only each
  row's mean, so the same Wilson interval over the pooled episodes of the per-episode rates; a rate in [0, 1] with
  mean p has variance <= p (1 - p), so the interval is conservative for independent episodes, and inside [0, 1].
- continuous metrics (targets per second, closest distances, time until collision, real-time ratio): a Student t
  interval over seeds (the rows' means); none with one seed ("n/a (1 seed)").

Every text cell that comes from a CSV is escaped: control characters are shown as `\\x..` text, Rich markup is
escaped in the table, and Markdown's special characters in the Markdown.
"""

from __future__ import annotations

import collections
import math
import re
import unicodedata

import numpy as np

from benchmark.runner import METRICS, UNRECORDED, Rows, changed_input_files
from benchmark.version import BENCHMARK_VERSION

EVENT_RATES = ("collision_self", "collision_static", "collision_moving", "collision_any", "torque_violation")
DECISION_RATES = ("adjustment_rate", "kinematic_violation_rate", "torque_saturation")
CONTINUOUS = tuple(m for m in METRICS if m not in EVENT_RATES + DECISION_RATES)
Z95 = 1.959963984540054

INTERVALS = ("95 % intervals: collisions: Wilson score over the pooled episodes (column episodes); adjustment and "
             "kinematic violations: Wilson score over the pooled episodes of the per-episode rates (conservative; "
             "the CSV keeps each row's mean); targets/s and closest distance: t over seeds (column seeds), n/a "
             "with one seed.")


def wilson(successes: float, n: float, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a proportion successes / n (inside [0, 1])."""
    if n <= 0:
        return math.nan, math.nan
    p = min(max(successes / n, 0.0), 1.0)
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    low = 0.0 if p == 0.0 else max(0.0, centre - half)  # exact at the ends (no rounding past them)
    high = 1.0 if p == 1.0 else min(1.0, centre + half)
    return low, high


NON_NEGATIVE = ("targets_per_second", "time_until_collision", "real_time_ratio")  # intervals clipped at 0


def t_interval(values, lower: float = -math.inf) -> tuple[float, float] | None:
    """The Student t interval of the mean of `values` (None with fewer than two), clipped below at `lower` (a
    metric that cannot be negative gets no negative bound)."""
    from scipy import stats

    values = np.asarray(values, float)
    if values.size < 2:
        return None
    half = float(stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / np.sqrt(values.size))
    return max(float(values.mean()) - half, lower), float(values.mean()) + half


def _metric(entry: dict, group: list[dict], m: str) -> None:
    rows = [r for r in group if np.isfinite(r[m])]
    if not rows:
        entry[m], entry[m + "_ci"], entry[m + "_interval"] = math.nan, None, "not measured"
        return
    if m in EVENT_RATES or m in DECISION_RATES:
        n = sum(r["episodes"] for r in rows)
        hits = sum(r[m] * r["episodes"] for r in rows)
        if m in EVENT_RATES:
            hits = float(round(hits))  # whole episodes
        entry[m], entry[m + "_ci"] = hits / n, wilson(hits, n)
        entry[m + "_interval"] = f"Wilson 95 % over {n} episodes" + ("" if m in EVENT_RATES else
                                                                      " (per-episode rates)")
        return
    values = [r[m] for r in rows]
    entry[m], entry[m + "_ci"] = float(np.mean(values)), t_interval(values, 0.0 if m in NON_NEGATIVE else -math.inf)
    entry[m + "_interval"] = f"t 95 % over {len(values)} seeds" if len(values) > 1 else "n/a (1 seed)"


def shield_label(entry: dict) -> str:
    """The shield's name, with its non-default options where a row has any (e.g. "braking (torque_check=true)"),
    and the fidelity where it is dynamic (the actual robot tracked in Newton, judged on its actual positions)."""
    config = entry.get("shield_config", "default")
    label = entry["shield"] if config == "default" else f"{entry['shield']} ({config.replace(';', ', ')})"
    return label + (", dynamic fidelity" if entry.get("fidelity") == "dynamic" else "") + \
        (f" [config {entry['config_hash']}]" if entry.get("alike") else "")


def aggregate(rows: list[dict]) -> Rows:
    """Per configuration (scene, task, targets, shield, policy and the rest of the config hash) of this benchmark
    version: each metric's estimate and 95 % interval (see the module's docstring). Rows of other benchmark versions
    are left out and counted in the result's `left_out` (with those `rows` left out already, if a `runner.Rows`),
    and so are rows whose input files (trained policy, backup policy, risk network, trained human) hold other bytes
    now than when they were measured, counted in `changed` by the file's role.
    A seed twice in one configuration is a ValueError: a seed counts once."""
    left_out = dict(getattr(rows, "left_out", {}))
    changed = dict(getattr(rows, "changed", {}))
    groups: dict[tuple, list] = {}
    for r in rows:
        if r["benchmark_version"] != BENCHMARK_VERSION:
            left_out[r["benchmark_version"]] = left_out.get(r["benchmark_version"], 0) + 1
            continue
        stale = changed_input_files(r.get("input_files", UNRECORDED))
        if stale:  # measured with weights the file no longer holds: it would speak for the new ones
            changed[stale[0]] = changed.get(stale[0], 0) + 1
            continue
        groups.setdefault((r["scene"], r["task"], r["targets"], r["shield"], r["policy"], r["config_hash"]),
                          []).append(r)
    table = []
    for key, group in sorted(groups.items()):
        seeds = [r["seed"] for r in group]
        if len(set(seeds)) != len(seeds):
            twice = sorted({s for s in seeds if seeds.count(s) > 1})
            raise ValueError(f"seed {twice[0]} of configuration {key[-1]} ({key[0]} {key[3]} {key[4]}) appears "
                             f"twice: a seed counts once")
        entry = dict(zip(("scene", "task", "targets", "shield", "policy", "config_hash"), key))
        entry["shield_config"] = group[0].get("shield_config", "default")
        entry["fidelity"] = group[0].get("fidelity", "kinematic")
        entry["benchmark_version"] = BENCHMARK_VERSION
        entry["seeds"] = len(group)
        entry["episodes"] = sum(r["episodes"] for r in group)
        for m in METRICS:
            _metric(entry, group, m)
        # extremes, not means: the closest any episode came and the largest tracking deviation of any row
        for m, pick in (("closest_distance_min", min), ("tracking_deviation", max)):
            values = [r[m] for r in group if math.isfinite(r.get(m, math.nan))]
            entry[m] = pick(values) if values else math.nan
            entry[m + "_ci"], entry[m + "_interval"] = None, f"{pick.__name__} over {len(values)} rows"
        table.append(entry)
    # configurations that differ only in what no column shows (a row of an older default's hash beside a rerun,
    # another episode length) would read as one measured twice: each of them names its config hash
    shown = collections.Counter((e["scene"], shield_label(e), e["policy"]) for e in table)
    alike = [e for e in table if shown[(e["scene"], shield_label(e), e["policy"])] > 1]
    for e in alike:
        e["alike"] = True
    return Rows(table, left_out, changed, alike=len(alike))


# ----------------------------------------------------------------------------------------------------------------
# Rendering: every text from a CSV escaped
# ----------------------------------------------------------------------------------------------------------------

_BIDI = set(range(0x202A, 0x202F)) | set(range(0x2066, 0x206A))


def clean(text) -> str:
    """`text` with control characters (C0, DEL, C1, bidirectional overrides) shown as escapes, e.g. ESC as \\x1b."""
    out = []
    for ch in str(text):
        if unicodedata.category(ch) == "Cc" or ord(ch) in _BIDI:
            out.append(f"\\x{ord(ch):02x}" if ord(ch) < 0x100 else f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return "".join(out)


def rich_text(text) -> str:
    """`text` safe to print through Rich: control characters shown as escapes, markup escaped."""
    from rich.markup import escape

    return escape(clean(text))


_MD_SPECIAL = re.compile(r"([\\`|<>\[\]*_])")


def markdown_text(text) -> str:
    """`text` safe in a Markdown table cell: control characters shown as escapes, Markdown specials escaped."""
    return _MD_SPECIAL.sub(r"\\\1", clean(text))


def _fmt(entry: dict, key: str, fmt: str, sep: str = " ") -> str:
    value, ci = entry[key], entry[key + "_ci"]
    if not np.isfinite(value):
        return "-"
    if ci is None:
        return fmt.format(value) + (sep + "(n/a: 1 seed)" if entry[key + "_interval"] == "n/a (1 seed)" else "")
    return f"{fmt.format(value)}{sep}[{fmt.format(ci[0])}, {fmt.format(ci[1])}]"


def _cm(entry: dict, key: str) -> dict:
    ci = entry[key + "_ci"]
    return {key: entry[key] * 100, key + "_ci": None if ci is None else (ci[0] * 100, ci[1] * 100),
            key + "_interval": entry[key + "_interval"]}


def footer(table) -> str:
    """What the intervals are, and which rows were left out (if any)."""
    note = getattr(table, "note", None)
    return f"Benchmark version {BENCHMARK_VERSION}. {INTERVALS}" + "".join(f"\n{line}." for line in
                                                                           (note or "").splitlines())


def _cells(e: dict, sep: str = " ") -> list[str]:
    return [_fmt(e, "targets_per_second", "{:.2f}", sep), _fmt(e, "collision_any", "{:.0%}", sep),
            _fmt(e, "adjustment_rate", "{:.1%}", sep),
            _fmt(_cm(e, "closest_distance"), "closest_distance", "{:.2f}", sep),
            _fmt(e, "kinematic_violation_rate", "{:.1%}", sep), f"{e['real_time_ratio']:.2%}"]


def _extremes(e: dict) -> list[str]:
    """The closest distance of any episode (the minimum over its rows' minima) and the largest tracking
    deviation of the actual robot from its setpoints (dynamic fidelity; "-" under kinematic)."""
    closest = e["closest_distance_min"]
    deviation = e["tracking_deviation"]
    return ["-" if not math.isfinite(closest) else f"{closest * 100:.2f}",
            "-" if not math.isfinite(deviation) else f"{deviation * 1000:.3f}"]


def rich_table(table: list[dict], title: str):
    """The aggregated leaderboard as a Rich table: estimate [95 % interval], the intervals named in the caption.
    `title` is printed as text (no markup)."""
    from rich import box
    from rich.markup import escape
    from rich.table import Table

    caption = "\n".join(rich_text(line) for line in footer(table).splitlines())  # its lines kept, each escaped
    view = Table(title=rich_text(title), caption=caption, caption_justify="left", box=box.SIMPLE_HEAD,
                 padding=(0, 0))
    for col in ("scene", "shield", "policy"):
        view.add_column(col, no_wrap=True)
    for col in ("seeds", "episodes", "targets/s", "collisions", "adjustment", "closest (cm)", "kin. violations",
                "real-time"):
        view.add_column(col, justify="right")
    for e in table:  # estimate over its interval, so that the table fits 120 columns
        view.add_row(rich_text(e["scene"]), rich_text(shield_label(e)), rich_text(e["policy"]), str(e["seeds"]),
                     str(e["episodes"]), *(escape(c) for c in _cells(e, "\n")))
    return view


def markdown(table: list[dict]) -> str:
    """The aggregated leaderboard as a Markdown table: estimate [95 % interval], the intervals named under it."""
    lines = [("| scene | shield | policy | seeds | episodes | target points/s | episodes with collision | "
              "adjustment rate | closest distance (cm) | kinematic violations | real-time ratio | "
              "closest in any episode (cm) | tracking deviation (mm) |"),
             "|" + " --- |" * 13]
    for e in table:
        lines.append("| " + " | ".join([markdown_text(e["scene"]), markdown_text(shield_label(e)),
                                        markdown_text(e["policy"]), str(e["seeds"]), str(e["episodes"]),
                                        *_cells(e), *_extremes(e)]) + " |")  # numbers: no text from a CSV
    for line in footer(table).splitlines():
        lines += ["", line]
    return "\n".join(lines) + "\n"
