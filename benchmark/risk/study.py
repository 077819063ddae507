"""The thesis' experiments with the risk shield (chapter 5.5) beside ours, written to results/thesis/:

- `calibrate`: the threshold q_Th that gives a requested *initial* adjustment rate (Table 5.1's operating points:
  the share of a random agent's decisions that the backup replaces, from the episodes' starts), found by
  quantile iteration on the same seed (so the rate is a deterministic function of q_Th): run, set q_Th to the
  (1 - rate) quantile of the risks just seen, repeat until the measured rate is within the tolerance; the
  threshold is kept inside the bracket of those measured so far (bisection where the quantile leaves it).
- Figure 5.3: a random agent's time until a collision against its adjustment rate, over a sweep of thresholds,
  per scene and variant (`figure_5_3`, `plot_figure_5_3`), from starts where the backup policy is safe for 3 s
  (as Table 4.8; `benchmark.backup_study.waiting_time`), and the thesis' ordering checked (`ordering`: B2b best,
  B1 worst, by the mean log time until collision over the adjustment rates every variant covers).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from benchmark.risk.features import VARIANTS, check_variant

SCENES = ("space", "ball", "human")
THRESHOLDS = (0.9, 0.7, 0.5, 0.3, 0.15, 0.07, 0.03)  # Figure 5.3's sweep of q_Th
# Table 5.1: initial adjustment rates (%) of the thesis' training runs, per scene (A and B2b alike)
THESIS_RATES = {"space": (14.0, 16.5), "ball": (15.0, 30.0), "human": (6.5, 7.5)}
# Table 5.4: computation time over trajectory time (%), one world on an i9-9900K core, A / B1 / B2a / B2b
THESIS_5_4 = {"space": (8.7, 8.6, 8.6, 8.8), "ball": (10.7, 10.5, 11.1, 10.9), "human": (18.5, 17.6, 18.2, 18.6)}


@dataclasses.dataclass
class Calibration:
    scene: str
    variant: str
    requested: float  # the adjustment rate asked for (share)
    threshold: float  # q_Th
    rate: float  # the adjustment rate measured at q_Th on the calibration's seed
    history: list  # [(q_Th, rate), ...] of every run


def adjustment_rate(scene: str, variant: str, threshold: float, worlds: int = 64, steps: int = 40, seed: int = 0,
                    device: str = "cpu", network: str = "", task: str = "reach") -> tuple[float, np.ndarray]:
    """A random agent's adjustment rate behind the risk shield over the first `steps` decisions of every world
    (episodes that end start afresh), and every risk q_hat it saw (decisions x worlds)."""
    from benchmark.agents import make_policy
    from benchmark.envs import make_env

    check_variant(variant)
    env = make_env(scene, task=task, shield="risk", num_worlds=worlds, seed=seed, device=device,
                   shield_options={"variant": variant, "threshold": float(threshold), "network": network})
    env.keep_finished = False
    policy = make_policy("random", env, seed=seed + 1)
    obs = env.observe()
    adjusted, risks = 0, []
    for _ in range(steps):
        obs, _, _, _, info = env.step(policy(obs))
        adjusted += int(info["adjusted"].numpy().sum())
        risks.append(info["shield_info"]["risk"].numpy().copy())
    return adjusted / (steps * worlds), np.concatenate(risks)


def calibrate(scene: str, variant: str, rate: float, worlds: int = 64, steps: int = 40, seed: int = 0,
              device: str = "cpu", network: str = "", tolerance: float = 0.005, iterations: int = 10,
              progress=None) -> Calibration:
    """q_Th for an initial adjustment rate `rate` (a share in (0, 1)); see the module's docstring."""
    if not 0 < rate < 1:
        raise ValueError(f"calibrate: rate must be a share in (0, 1), got {rate!r}")
    lo, hi = 0.0, 1.0  # thresholds whose rates were above / below the requested one
    threshold, history = 0.5, []
    for i in range(iterations):
        measured, risks = adjustment_rate(scene, variant, threshold, worlds, steps, seed, device, network)
        history.append((threshold, measured))
        if progress is not None:
            progress(i + 1, iterations)
        if abs(measured - rate) <= tolerance:
            break
        if measured > rate:
            lo = max(lo, threshold)
        else:
            hi = min(hi, threshold)
        proposal = float(np.quantile(risks, 1 - rate))
        threshold = proposal if lo < proposal < hi else 0.5 * (lo + hi)
    best = min(history, key=lambda h: abs(h[1] - rate))
    return Calibration(scene, variant, rate, best[0], best[1], history)


def figure_5_3(out: Path, scenes=SCENES, variants=VARIANTS, thresholds=THRESHOLDS, worlds: int = 64,
               seconds: float = 60.0, device: str = "cpu", progress=None) -> list[dict]:
    """The sweep's rows (scene, variant, threshold: adjustment rate, time until collision), stored in
    OUT/figure_5_3.json after each one; rows already there are kept (an interrupted sweep goes on)."""
    from benchmark.backup_study import waiting_time

    path = Path(out) / "figure_5_3.json"
    rows = json.loads(path.read_text()) if path.is_file() else []
    have = {(r["scene"], r["variant"], r["threshold"]) for r in rows}
    todo = [(s, v, t) for s in scenes for v in variants for t in thresholds if (s, v, t) not in have]
    for i, (scene, variant, threshold) in enumerate(todo):
        w = waiting_time(scene, "random", shield="risk", shield_options={"variant": variant,
                                                                         "threshold": threshold},
                         task="reach", worlds=worlds, seconds=seconds, safe_for=3.0, device=device)
        rows.append({"scene": scene, "variant": variant, "threshold": threshold, "worlds": w.worlds,
                     "collisions": w.collisions, "seconds": w.seconds, "without_moving": w.without_moving,
                     "decisions": w.decisions, "adjusted": w.adjusted, "adjustment_rate": w.adjustment_rate,
                     "time_to_collision": w.time_to_collision if w.collisions else None, "text": w.text()})
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(rows, indent=1) + "\n")
        if progress is not None:
            progress(i + 1, len(todo))
    return rows


def _log_time(r: dict) -> float:
    """log10 of the time until collision; without a collision, of the time observed (a lower bound)."""
    return math.log10(r["seconds"] / max(r["collisions"], 1))


def ordering(rows: list[dict], scene: str) -> list[tuple[str, float]]:
    """Variants best first by the mean log10 time until collision, interpolated over the adjustment rates that
    every variant's sweep covers (0.5 percentage-point steps)."""
    curves = {}
    for v in VARIANTS:
        pts = sorted((r["adjustment_rate"], _log_time(r)) for r in rows if r["scene"] == scene and r["variant"] == v)
        if len(pts) >= 2:
            curves[v] = np.array(pts)
    if len(curves) < 2:
        return []
    lo = max(c[0, 0] for c in curves.values())
    hi = min(c[-1, 0] for c in curves.values())
    if hi <= lo:
        return []
    grid = np.linspace(lo, hi, max(2, int((hi - lo) / 0.005) + 1))
    score = {v: float(np.mean(np.interp(grid, c[:, 0], c[:, 1]))) for v, c in curves.items()}
    return sorted(score.items(), key=lambda kv: -kv[1])


def plot_figure_5_3(rows: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = [s for s in SCENES if any(r["scene"] == s for r in rows)]
    fig, axes = plt.subplots(1, max(1, len(scenes)), figsize=(4.2 * max(1, len(scenes)), 3.6), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        for v in VARIANTS:
            pts = sorted((r["adjustment_rate"], r["seconds"] / max(r["collisions"], 1), r["collisions"] == 0)
                         for r in rows if r["scene"] == scene and r["variant"] == v)
            if not pts:
                continue
            x, y, censored = (np.array(c) for c in zip(*pts))
            line = ax.plot(100 * x, y, marker="o", label=v)[0]
            if censored.any():  # no collision: the time observed, a lower bound
                ax.plot(100 * x[censored], y[censored], "^", ms=9, mfc="none", color=line.get_color())
        ax.set_yscale("log")
        ax.set_xlabel("action adjustment rate (%)")
        ax.set_title(scene)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("time until collision (s)")
    axes[0][-1].legend(title="variant")
    fig.suptitle("Random agent behind the risk shield (cf. thesis Fig. 5.3); open triangles: no collision seen")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def markdown_figure_5_3(rows: list[dict]) -> str:
    lines = ["# Thesis Figure 5.3 beside shieldbench", "",
             "A random task agent behind the risk shield (`shields.risk`, eq. 5.2) over a sweep of thresholds q_Th, "
             "per scene and variant (A: action network; B1, B2a, B2b: the state network fed the state now, the "
             "robot's next state with the obstacles now, the full next state); time until a collision from starts "
             "where the backup policy is safe for 3 s (total observed time over collisions; '>' where none "
             "occurred). Plot: `figure_5_3.png`. Regenerate with `shieldbench thesis --table 5.3f` (the figure's "
             "sweep).", "",
             "| scene | variant | q_Th | adjustment rate | time until collision | collisions (without moving) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in sorted(rows, key=lambda r: (SCENES.index(r["scene"]), VARIANTS.index(r["variant"]), -r["threshold"])):
        lines.append(f"| {r['scene']} | {r['variant']} | {r['threshold']:g} | {100 * r['adjustment_rate']:.1f} % | "
                     f"{r['text']} | {r['collisions']} ({r['without_moving']}) |")
    lines += ["", "Ordering (mean log10 time until collision over the adjustment rates all variants cover; the "
              "thesis: B2b best, B1 worst):", ""]
    for scene in SCENES:
        order = ordering(rows, scene)
        if order:
            names = [v for v, _ in order]
            ok = names[0] == "B2b" and names[-1] == "B1"
            lines.append(f"- {scene}: " + " > ".join(f"{v} ({s:.2f})" for v, s in order)
                         + (" : as the thesis" if ok else " : differs from the thesis"))
    return "\n".join(lines) + "\n"
