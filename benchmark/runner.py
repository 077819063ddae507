"""The benchmark runner: episodes per (scene, task, targets, shield, policy, seed) -> one CSV row.

Each row is the mean over its episodes of the per-episode metrics (benchmark.envs.Episode), with its provenance
(shieldbench version, git commit, device, config hash, date). Rows are written atomically as soon as their
episodes finish (the whole CSV is rewritten to a temporary file and renamed over the old one), so an interrupted
run keeps every finished row and `resume` skips them. Identical seed and configuration give identical metrics.

Episodes are not biased towards short ones: every world contributes the same number of episodes (its first
ones), however often it resets.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime
import hashlib
import json
import math
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from benchmark import registry
from benchmark.envs.config import EnvConfig

FIELDS = ("scene", "task", "targets", "shield", "policy", "seed", "episodes", "targets_per_second",
          "targets_per_second_per_arm", "closest_distance", "adjustment_rate", "collision_self", "collision_static",
          "collision_moving", "collision_any", "torque_violation", "kinematic_violation_rate",
          "time_until_collision", "real_time_ratio", "qp_infeasible", "version", "commit", "device", "config_hash",
          "date")
METRICS = ("targets_per_second", "closest_distance", "adjustment_rate", "collision_self", "collision_static",
           "collision_moving", "collision_any", "torque_violation", "kinematic_violation_rate",
           "time_until_collision", "real_time_ratio")


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One leaderboard row's configuration: the environment (its `num_worlds` run in parallel; its seed is set per
    row), the task policy, and how many episodes a row averages."""

    env: EnvConfig
    policy: str
    episodes: int = 100

    def __post_init__(self):
        if self.policy not in registry.POLICIES:
            raise ValueError(f"unknown policy {self.policy!r}; valid policies: {', '.join(registry.POLICIES)}")
        if isinstance(self.episodes, bool) or not (isinstance(self.episodes, int) and self.episodes >= 1):
            raise ValueError(f"episodes must be a positive integer, got {self.episodes!r}")

    @classmethod
    def make(cls, scene: str, shield: str, policy: str, episodes: int = 100, worlds: int = 50,
             **env_fields) -> RunConfig:
        """From a scene, shield and policy name and `EnvConfig` fields (`worlds`: its num_worlds)."""
        return cls(EnvConfig(scene=scene, shield=shield, num_worlds=worlds, **env_fields), policy, episodes)

    # the row's columns
    scene = property(lambda self: self.env.scene)
    shield = property(lambda self: self.env.shield)
    task = property(lambda self: self.env.task)
    targets = property(lambda self: self.env.targets)
    worlds = property(lambda self: self.env.num_worlds)
    device = property(lambda self: self.env.device)

    def hash(self) -> str:
        """Everything that decides the metrics except the seed."""
        identity = {"env": self.env.identity(), "policy": self.policy, "episodes": self.episodes}
        return hashlib.sha1(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:12]


def _provenance() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("shieldbench")
    except PackageNotFoundError:
        ver = "unknown"
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).resolve().parent, check=False).stdout.strip() or "unknown"
    except OSError:
        commit = "unknown"
    return {"version": ver, "commit": commit}


def run_row(cfg: RunConfig, seed: int, progress=None) -> dict:
    """Run cfg.episodes episodes (cfg.worlds at a time) and return the row."""
    import warp as wp

    from benchmark.agents import make_policy
    from benchmark.envs import make_env

    env = make_env(cfg.env.replace(seed=seed))
    policy = make_policy(cfg.policy, env, seed=seed)
    quota = -(-cfg.episodes // cfg.worlds)
    per_world: dict[int, list] = {w: [] for w in range(cfg.worlds)}
    obs = env.reset()
    done = 0
    while done < cfg.worlds * quota:
        obs, _, _, _, info = env.step(policy(obs))
        for e in info["episodes"]:
            if len(per_world[e.world]) < quota:
                per_world[e.world].append(e)
                done += 1
        if progress is not None:
            progress(done, cfg.worlds * quota)
    episodes = [e for w in range(cfg.worlds) for e in per_world[w]][: cfg.episodes]
    wp.synchronize()
    collided = [e for e in episodes if any(e.collision.values())]
    mean = lambda xs: float(np.mean(xs)) if len(xs) else math.nan  # noqa: E731
    row = {
        "scene": cfg.scene, "task": cfg.task, "targets": cfg.targets, "shield": cfg.shield, "policy": cfg.policy,
        "seed": seed, "episodes": len(episodes),
        "targets_per_second": mean([e.targets_per_second for e in episodes]),
        "targets_per_second_per_arm": ";".join(f"{x:.4f}" for x in
                                               np.mean([e.targets_per_second_per_arm for e in episodes], axis=0)),
        "closest_distance": mean([e.closest_distance for e in episodes]),
        "adjustment_rate": mean([e.adjustment_rate for e in episodes]),
        "collision_self": mean([e.collision["self"] for e in episodes]),
        "collision_static": mean([e.collision["static"] for e in episodes]),
        "collision_moving": mean([e.collision["moving"] for e in episodes]),
        "collision_any": len(collided) / len(episodes),
        "torque_violation": mean([e.torque_violation for e in episodes]) if env.measure_torque else math.nan,
        "kinematic_violation_rate": mean([e.kinematic_violation_rate for e in episodes]),
        "time_until_collision": mean([e.time_until_collision for e in collided]),
        "real_time_ratio": mean([e.real_time_ratio for e in episodes]),
        "qp_infeasible": getattr(env.shield, "infeasible_total", math.nan),
        "device": cfg.device, "config_hash": cfg.hash(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    return row | _provenance()


# ----------------------------------------------------------------------------------------------------------------
# CSV files
# ----------------------------------------------------------------------------------------------------------------

def read_rows(path: Path) -> list[dict]:
    """The rows of a results CSV; a malformed file raises ValueError naming the file and the line."""
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is None or list(reader.fieldnames) != list(FIELDS):
            raise ValueError(f"{path}: not a shieldbench results file (expected the columns {', '.join(FIELDS)})")
        rows = []
        for line, row in enumerate(reader, start=2):
            if None in row or any(v is None for v in row.values()):
                raise ValueError(f"{path}, line {line}: wrong number of fields")
            try:
                for key in METRICS:
                    row[key] = float(row[key])
                row["seed"] = int(row["seed"])
                row["episodes"] = int(row["episodes"])
            except ValueError as err:
                raise ValueError(f"{path}, line {line}: {err}") from None
            rows.append(row)
    return rows


def write_row_atomically(path: Path, row: dict) -> None:
    """Append `row` by writing the whole file anew and renaming it into place (never a half-written file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = read_rows(path) + [row]
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=FIELDS)
            writer.writeheader()
            for r in rows:
                writer.writerow({k: r[k] for k in FIELDS})
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def done_keys(path: Path) -> set:
    return {(r["config_hash"], r["seed"]) for r in read_rows(path)}


def run(cfg: RunConfig, seeds, out_dir: Path, resume: bool = True, progress=None, on_row=None) -> list[dict]:
    """Run every seed of cfg not yet in out_dir/<scene>.csv (with resume), writing each row when it is done."""
    path = Path(out_dir) / f"{cfg.scene}.csv"
    skip = done_keys(path) if resume else set()
    rows = []
    for seed in seeds:
        if (cfg.hash(), seed) in skip:
            continue
        row = run_row(cfg, seed, progress=None if progress is None else (lambda d, n, s=seed: progress(cfg, s, d, n)))
        write_row_atomically(path, row)
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return rows


def load_all(out_dir: Path, scene: str | None = None) -> list[dict]:
    out_dir = Path(out_dir)
    if scene is not None:
        return read_rows(out_dir / f"{scene}.csv")
    return [r for p in sorted(out_dir.glob("*.csv")) for r in read_rows(p)]
