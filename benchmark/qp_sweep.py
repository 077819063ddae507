"""A published tuning sweep of the QP safety layer (baselines/qp.py; thesis section 2.2.2.2, eqs. 2.20, 2.21), so
that the leaderboard compares the thesis' shields with a QP layer at its best, not at untuned defaults.

For one scene, every setting of a grid of damping xi x influence distance d_i x safety distance d_s runs the
random agent and the scripted reaching agent (the leaderboard's policies; the random agent's collisions, the
scripted agent's target points per second) for `episodes` episodes each (`worlds` at once, one seed, kinematic
fidelity, the leaderboard's judge). One CSV row per (setting, policy) goes to results/qp_sweep/<scene>.csv as soon
as it is done (written to a temporary file and renamed: an interrupted sweep keeps every finished row, and a
rerun with the same grid and sizes continues where it stopped); `plot` draws results/qp_sweep/<scene>.png.

"Best" (`best`): the setting with the fewest episodes with a collision, the random and the scripted agent's
episodes together; ties broken by the scripted agent's higher target points per second, then by the lower
adjustment rate. The grid holds the layer's old default (xi = 1.0, d_i = 0.2 m, d_s = 0.01 m), so the sweep
also measures what tuning gained.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime
import itertools
import os
import tempfile
import time
from pathlib import Path

import numpy as np

DAMPINGS = (0.5, 1.0, 2.0, 4.0)
INFLUENCE_DISTANCES = (0.2, 0.3, 0.5)  # m
SAFETY_DISTANCES = (0.01, 0.03)  # m
POLICIES = ("random", "scripted_reach")
OLD_DEFAULT = (1.0, 0.2, 0.01)  # damping, influence distance, safety distance before the sweep
FIELDS = ("scene", "policy", "damping", "influence_distance", "safety_distance", "episodes", "worlds",
          "episode_seconds", "seed", "collision_share", "collision_self", "collision_static", "collision_moving",
          "adjustment_rate", "infeasible_share", "targets_per_second", "seconds", "config_hash", "commit", "date")
KEY = ("policy", "damping", "influence_distance", "safety_distance", "episodes", "worlds", "episode_seconds",
       "seed")


@dataclasses.dataclass(frozen=True)
class Setting:
    damping: float
    influence_distance: float
    safety_distance: float

    def options(self) -> dict:
        return {"damping": self.damping, "influence_distance": self.influence_distance,
                "safety_distance": self.safety_distance}


def grid(dampings=DAMPINGS, influences=INFLUENCE_DISTANCES, safeties=SAFETY_DISTANCES) -> list[Setting]:
    """Every combination (settings with d_s >= d_i are left out: the layer refuses them)."""
    return [Setting(float(x), float(i), float(s)) for x, i, s in itertools.product(dampings, influences, safeties)
            if s < i]


def run_setting(scene: str, setting: Setting, policy: str, episodes: int, worlds: int, episode_seconds: float,
                seed: int = 0, device: str = "cpu") -> dict:
    """One sweep row: each world's first episodes, as every evaluation counts them (`FirstEpisodes`: not biased to
    the short ones)."""
    from benchmark import registry
    from benchmark.agents import make_policy
    from benchmark.envs import make_env
    from benchmark.envs.episodes import FirstEpisodes
    from benchmark.runner import RunConfig, provenance

    config = registry.shield_config("qp", **setting.options())
    cfg = RunConfig.make(scene=scene, shield="qp", policy=policy, episodes=episodes, worlds=worlds,
                         episode_seconds=episode_seconds, shield_config=config, device=device)
    start = time.perf_counter()
    env = make_env(cfg.env.replace(seed=seed))
    act = make_policy(policy, env, seed=seed)
    first = FirstEpisodes(episodes, worlds)
    obs, steps = env.reset(), 0
    while not first.done:
        obs, _, _, _, info = env.step(act(obs))
        steps += 1
        first.add(info["episodes"])
    eps = first.episodes()
    mean = lambda xs: float(np.mean(xs))  # noqa: E731
    return {"scene": scene, "policy": policy, **setting.options(), "episodes": len(eps), "worlds": worlds,
            "episode_seconds": episode_seconds, "seed": seed,
            "collision_share": mean([any(e.collision.values()) for e in eps]),
            **{f"collision_{c}": mean([e.collision[c] for e in eps]) for c in ("self", "static", "moving")},
            "adjustment_rate": mean([e.adjustment_rate for e in eps]),
            "infeasible_share": env.shield.infeasible_total / (steps * worlds),
            "targets_per_second": mean([e.targets_per_second for e in eps]),
            "seconds": time.perf_counter() - start, "config_hash": cfg.hash(), "commit": provenance()["commit"],
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def _key(row: dict) -> tuple:
    return (row["policy"], float(row["damping"]), float(row["influence_distance"]), float(row["safety_distance"]),
            int(row["episodes"]), int(row["worlds"]), float(row["episode_seconds"]), int(row["seed"]))


def read(path: Path) -> list[dict]:
    """The sweep's rows (numbers parsed), [] where there is no file."""
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    text = ("scene", "policy", "config_hash", "commit", "date")
    return [{k: (v if k in text else float(v)) for k, v in r.items()} for r in rows]


def _write(path: Path, rows: list[dict]):
    """The whole file anew, through a temporary file renamed over it (never half written)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=FIELDS)
            writer.writeheader()
            writer.writerows({k: r[k] for k in FIELDS} for r in rows)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def sweep(scene: str, settings: list[Setting], out_dir: Path = Path("results/qp_sweep"), episodes: int = 64,
          worlds: int = 64, episode_seconds: float = 8.0, seed: int = 0, policies=POLICIES, device: str = "cpu",
          progress=None) -> list[dict]:
    """Run every (setting, policy) not yet in out_dir/<scene>.csv; return all of the file's rows. `progress(done,
    total, row)` after each."""
    path = Path(out_dir) / f"{scene}.csv"
    rows = read(path)
    have = {_key(r) for r in rows}
    todo = [(s, p) for s in settings for p in policies]
    for n, (setting, policy) in enumerate(todo, 1):
        key = (policy, setting.damping, setting.influence_distance, setting.safety_distance, episodes, worlds,
               float(episode_seconds), seed)
        row = None
        if key not in have:
            row = run_setting(scene, setting, policy, episodes, worlds, episode_seconds, seed, device)
            rows.append(row)
            have.add(key)
            _write(path, rows)
        if progress is not None:
            progress(n, len(todo), row)
    return rows


def summarise(rows: list[dict]) -> list[dict]:
    """Per setting: the collision episodes of every policy, the scripted agent's target points/s, the mean
    adjustment rate and infeasible share (settings missing a policy are left out)."""
    by: dict[tuple, dict] = {}
    for r in rows:
        key = (r["damping"], r["influence_distance"], r["safety_distance"])
        by.setdefault(key, {})[r["policy"]] = r
    out = []
    for (xi, di, ds), per in sorted(by.items()):
        if not all(p in per for p in POLICIES):
            continue
        out.append({"damping": xi, "influence_distance": di, "safety_distance": ds,
                    "collision_episodes": int(round(sum(per[p]["collision_share"] * per[p]["episodes"]
                                                        for p in POLICIES))),
                    "episodes": int(sum(per[p]["episodes"] for p in POLICIES)),
                    **{f"collision_{p}": per[p]["collision_share"] for p in POLICIES},
                    "targets_per_second": per["scripted_reach"]["targets_per_second"],
                    "adjustment_rate": float(np.mean([per[p]["adjustment_rate"] for p in POLICIES])),
                    "infeasible_share": float(np.mean([per[p]["infeasible_share"] for p in POLICIES]))})
    return out


def best(rows: list[dict]) -> dict | None:
    """The best setting (see the module's docstring), with its summary; None without a complete setting."""
    table = summarise(rows)
    if not table:
        return None
    return min(table, key=lambda s: (s["collision_episodes"], -s["targets_per_second"], s["adjustment_rate"]))


def old_default(rows: list[dict]) -> dict | None:
    for s in summarise(rows):
        if (s["damping"], s["influence_distance"], s["safety_distance"]) == OLD_DEFAULT:
            return s
    return None


def plot(rows: list[dict], scene: str, path: Path) -> Path:
    """Collision share (random and scripted agent) and the scripted agent's target points/s over the influence
    distance, a line per damping, a column per safety distance; the best setting and the old default marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = summarise(rows)
    safeties = sorted({s["safety_distance"] for s in table})
    dampings = sorted({s["damping"] for s in table})
    fig, axes = plt.subplots(3, len(safeties), figsize=(4.2 * len(safeties), 9), squeeze=False, sharex=True)
    top, base = best(rows), old_default(rows)
    metrics = (("collision_random", "episodes with a collision, random agent"),
               ("collision_scripted_reach", "episodes with a collision, scripted reach"),
               ("targets_per_second", "target points / s, scripted reach"))
    for col, ds in enumerate(safeties):
        for row_i, (metric, label) in enumerate(metrics):
            ax = axes[row_i, col]
            for xi in dampings:
                pts = sorted((s["influence_distance"], s[metric]) for s in table
                             if s["safety_distance"] == ds and s["damping"] == xi)
                if pts:
                    ax.plot(*zip(*pts), marker="o", label=f"damping {xi:g}")
            for mark, s, style in ((top, "best", "*"), (base, "old default", "s")):
                if mark is not None and mark["safety_distance"] == ds:
                    ax.plot(mark["influence_distance"], mark[metric], style, markersize=14, mfc="none",
                            color="k", label=s)
            ax.set_ylabel(label, fontsize=8)
            ax.grid(alpha=0.3)
            if row_i == 0:
                ax.set_title(f"safety distance {ds * 100:g} cm")
            if row_i == 2:
                ax.set_xlabel("influence distance (m)")
    axes[0, 0].legend(fontsize=7)
    n = int(rows[0]["episodes"]) if rows else 0
    fig.suptitle(f"QP safety layer sweep, {scene} ({n} episodes of {rows[0]['episode_seconds']:g} s per point)"
                 if rows else scene)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
