"""The thesis' study of the learned backup (section 4.6.2) beside ours: Tables 4.7, 4.8 and 4.9 for the space, ball
and human scenes, written to results/thesis/ by `shieldbench thesis --table 4.7|4.8`.

- Table 4.7 A (training settings): the share of backup-task episodes (20 steps from a random state in motion,
  section 4.6.1) without a collision, random agent vs the trained backup policy.
- Collision checks: ours judge every decision step at JUDGE_SAMPLES points in time; the thesis' training checks the
  pose the action leads to, at t + 1 (section 4.6.1, "the resulting robot position at t + 1 is used"), one check
  per decision. Where an obstacle moves further in a step than it is wide (the ball: 0.6 m per step at 10 Hz, its
  diameter 0.24 m) it can pass through a link between two checks unseen, so Table 4.7 has, for those scenes
  (THESIS_CHECKS), rows judged as the thesis checks besides ours.
- Table 4.7 B and Table 4.8 (evaluation settings): the time until a collision from starts where the backup policy
  is safe for a while (2 s for 4.7 B, 3 s for 4.8), for the backup policy alone (4.7 B) or a random task agent
  behind the learned-backup shield with horizon N (4.8); Table 4.9: the share of those collisions that involve no
  moving obstacle.

"Safe for T s" is decided the way the thesis' experiments need it: a twin environment with the same seed starts
in the same states with the same obstacle futures (the obstacles do not react to the robot), runs the backup
policy for T s, and the worlds whose twin collides are left out. Each kept world then runs one long episode; the
time until collision is the total time observed over the number of collisions (episodes that end without one
count their time: the estimate of an exponential waiting time with censoring); "> T" where none collided.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

SCENES = ("space", "ball", "human")
THESIS_4_7 = {"space": (38, 91, 2.6, "> 40 000"), "ball": (48, 91, 3.3, "85.4"), "human": (51, 94, 3.4, "> 40 000")}
# Table 4.8: time to collision (s) of a random agent behind the learned backup, per horizon N
HORIZONS = (0, 1, 5, 20, 30)
THESIS_4_8 = {  # (scene, forecast) -> time to collision (s) per N, thesis Table 4.8 (">2000" where it says so)
    ("space", "deterministic"): ("2.7", "6.8", "170.4", ">2000", ">2000"),
    ("ball", "stochastic"): ("3.6", "10.4", "64.1", "160.3", "116.3"),
    ("ball", "deterministic"): ("3.8", "10.9", "68.7", "164.7", "181.6"),
    ("human", "stochastic"): ("3.7", "11.1", "62.9", "72.3", "64.5"),
    ("human", "deterministic"): ("3.7", "11.3", "700.6", ">2000", ">2000"),
}
THESIS_4_9 = {  # the share of collisions without a moving obstacle (%), thesis Table 4.9
    ("space", "deterministic"): (57, 32, 0, 0, 0),
    ("ball", "stochastic"): (78, 43, 6, 4, 9),
    ("ball", "deterministic"): (82, 43, 0, 0, 0),
    ("human", "stochastic"): (76, 53, 13, 13, 11),
    ("human", "deterministic"): (74, 67, 0, 0, 0),
}


POLICIES = Path("results/policies")

JUDGE_SAMPLES = 6  # collision checks per decision step of our tables' judge (t = dt k / 6, k = 1..6)
# Scenes whose Table 4.7 rows are also judged the thesis' way, one check per decision at t + 1 (section 4.6.1). The
# ball's random agent matches the thesis' figures only so (results/diagnostics/ball_checks.txt: 48.8 % collision-free
# episodes and 3.4 s until a collision, thesis 48 % and 3.3 s, against 31 % and 2.5 s under our 6 checks); the space
# and human obstacles move little in a step (their random agents: 65 / 62 % and 50 / 50 % collision-free).
THESIS_CHECKS = {"ball": 1}


def backup_policy(scene: str, root: Path = POLICIES) -> Path:
    return root / f"{scene}-backup-s0" / "policy.pt"


# Backup policies trained otherwise than section 4.6.1 (ours, not in the thesis), Table 4.7 rows of their own once
# committed: (scene, folder under results/policies/, how it was trained). The scene's row keeps the backup that the
# learned-backup and risk shields use.
EXPERIMENTS = (
    ("human", "human-backup-continue-s0",
     "half the collision-free episodes go on from where they ended (EnvConfig.backup_continue 0.5)"),
    ("ball", "ball-backup-continue-s0",
     "half the collision-free episodes go on from where they ended (EnvConfig.backup_continue 0.5)"),
    ("ball", "ball-backup-relative-continue-s0",
     "it also observes each link's vector to the ball (EnvConfig.backup_observation 'relative'), and half the "
     "collision-free episodes go on (backup_continue 0.5)"),
    ("ball", "ball-backup-decision-checks-s0",
     "trained with one collision check per decision, at t + 1 (judge_samples 1, the thesis' section 4.6.1; the "
     "scene's backup: 3 checks)"),
    ("human", "human-backup-bounded-noise-s0",
     "its action noise bounded to std [0.25, 1] and no entropy bonus (TrainConfig.min_std / max_std, entropy_coef "
     "0; the scene's backup grew its std without bound)"),
    ("ball", "ball-backup-bounded-noise-s0-gpu",
     "trained on one GPU with 4096 worlds and 96 steps per PPO update (32 times the scene's backup's batch), its "
     "action noise bounded to std [0.25, 1], no entropy bonus, undiscounted (gamma 1)"),
)


@dataclasses.dataclass
class Waiting:
    """Collisions over the observed time of the kept worlds."""

    worlds: int  # kept (safe start)
    collisions: int
    seconds: float  # observed in total
    without_moving: int  # collisions that involve no moving obstacle (self or static only)
    decisions: int = 0  # decision steps of the kept worlds
    adjusted: int = 0  # of them, those where the shield replaced the task action

    @property
    def adjustment_rate(self) -> float:
        return self.adjusted / self.decisions if self.decisions else 0.0

    @property
    def time_to_collision(self) -> float:
        return self.seconds / self.collisions if self.collisions else float("inf")

    def text(self) -> str:
        if not self.collisions:
            return f"> {self.seconds:.0f} s"
        return f"{self.time_to_collision:.1f} s"


def observed_as(agent: str) -> dict:
    """The backup-task environment fields a policy was trained to observe with: {"backup_observation": ...} from a
    "ppo:PATH" policy file's header ({} for the thesis' observation and for other agents)."""
    if not agent.startswith("ppo:"):
        return {}
    from benchmark.agents.ppo import policy_path
    from benchmark.training import policy_file

    _, meta = policy_file.load(policy_path(agent))
    how = meta.get("env", {}).get("backup_observation", "thesis")
    return {} if how == "thesis" else {"backup_observation": how}


def _agent(name: str, env, seed: int):
    from benchmark.agents import make_policy

    return make_policy(name, env, seed=seed)


def _safe_starts(scene: str, task: str, worlds: int, seconds: float, seed: int, device: str, env_fields: dict,
                 backup: Path) -> np.ndarray:
    """(W,) bool: the worlds where the backup policy, from the environment's first start, runs `seconds` without
    a collision (the twin environment: same seed, same starts, same obstacle futures)."""
    from benchmark.envs import make_env

    if task == "backup":
        env_fields = env_fields | observed_as(f"ppo:{backup}")
    twin = make_env(scene, task=task, shield="kinematic", num_worlds=worlds, seed=seed, device=device, **env_fields)
    policy = _agent(f"ppo:{backup}", twin, seed) if task == "backup" else None
    if policy is None:
        from benchmark.agents.backup import BackupPolicy

        inner = BackupPolicy(backup, twin.scene)
        moving = twin.scene.moving

        def policy(obs):
            s = twin.state
            return inner(s.q, s.qd, s.qdd, moving.observation())
    safe = np.ones(worlds, bool)
    for _ in range(int(round(seconds / twin.dt))):
        _, _, term, _, _ = twin.step(policy(twin.observe()))
        safe &= term.numpy() == 0
    return safe


def waiting_time(scene: str, agent: str, shield: str = "kinematic", shield_options: dict | None = None,
                 task: str = "reach", worlds: int = 64, seconds: float = 60.0, safe_for: float = 3.0, seed: int = 0,
                 device: str = "cpu", backup: Path | None = None, judge_samples: int = JUDGE_SAMPLES,
                 progress=None) -> Waiting:
    """The time until a collision of `agent` ("random" or "ppo:PATH") behind `shield` in `scene`, over one
    episode of up to `seconds` per world, from starts where the backup policy is safe for `safe_for` s."""
    from benchmark.envs import make_env

    backup = backup or backup_policy(scene)
    fields = {"episode_seconds": seconds, "judge_samples": judge_samples}
    keep = _safe_starts(scene, task, worlds, safe_for, seed, device, fields, backup)
    options = dict(shield_options or {})
    if shield == "learned_backup":
        options.setdefault("policy", str(backup))
    if task == "backup":
        fields |= observed_as(agent)
    env = make_env(scene, task=task, shield=shield, num_worlds=worlds, seed=seed, device=device,
                   shield_options=options or None, **fields)
    policy = _agent(agent, env, seed + 1)
    alive = np.ones(worlds, bool)
    seconds_seen = np.zeros(worlds)
    hit = np.zeros(worlds, bool)
    moving_hit = np.zeros(worlds, bool)
    decisions = np.zeros(worlds, np.int64)
    adjusted = np.zeros(worlds, np.int64)
    env.keep_finished = False
    steps = int(round(seconds / env.dt))
    obs = env.observe()
    for i in range(steps):
        obs, _, term, trunc, info = env.step(policy(obs))
        seconds_seen[alive] += env.dt
        decisions[alive] += 1
        adjusted[alive] += info["adjusted"].numpy()[alive]
        ended = info["episodes"]
        for k, w in enumerate(ended.world):
            if alive[w]:
                alive[w] = False
                hit[w] = bool(ended.collided[k].any())
                moving_hit[w] = bool(ended.collided[k][2])
        if progress is not None:
            progress(i + 1, steps)
        if not alive[keep].any():
            break
    kept = keep
    return Waiting(worlds=int(kept.sum()), collisions=int(hit[kept].sum()), seconds=float(seconds_seen[kept].sum()),
                   without_moving=int((hit & ~moving_hit)[kept].sum()), decisions=int(decisions[kept].sum()),
                   adjusted=int(adjusted[kept].sum()))


def collision_free_share(scene: str, agent: str, episodes: int = 1000, seed: int = 0, device: str = "cpu",
                         worlds: int = 500, judge_samples: int = JUDGE_SAMPLES) -> float:
    """Table 4.7 A: the share of backup-task episodes (2 s from a random state in motion) without a collision, over
    each world's first ceil(episodes / worlds) episodes. (Counting the first `episodes` to end, as this did before
    2026-12-20, favours collisions: a collided episode ends early, so the world's next one ends, and is counted,
    before the collision-free episodes of other worlds reach their 2 s.)"""
    from benchmark.envs import make_env
    from benchmark.envs.episodes import FirstEpisodes

    env = make_env(scene, task="backup", shield="kinematic", num_worlds=worlds, seed=seed, device=device,
                   episode_seconds=2.0, judge_samples=judge_samples, **observed_as(agent))
    policy = _agent(agent, env, seed + 1)
    first = FirstEpisodes(int(episodes), worlds)
    obs = env.observe()
    env.keep_finished = False
    while not first.done:
        obs, _, _, _, info = env.step(policy(obs))
        first.add(info["episodes"])
    return float(np.mean([not any(e.collision.values()) for e in first.episodes()]))


def hits_by_link(scene: str, agent: str, worlds: int = 250, steps: int = 60, seed: int = 5) -> dict:
    """Where the collisions of backup-task episodes (as Table 4.7 A) happen: per scene capsule, how often the moving
    obstacles hit it (the closest moving pair at the collision's worst sample), and how many collisions involve
    no moving obstacle. A diagnostic for backup policies: a hit on a capsule that no joint motion moves far
    (the iiwa's base links) cannot be evaded by any policy. `scripts/hits_by_link.py`."""
    import collections

    from benchmark.agents import make_policy
    from benchmark.envs import make_env

    env = make_env(scene, task="backup", shield="kinematic", num_worlds=worlds, seed=seed, device="cpu",
                   episode_seconds=2.0, judge_samples=JUDGE_SAMPLES, **observed_as(agent))
    policy = make_policy(agent, env, seed=seed + 1)
    names, pairs = env.scene.capsules.names, env.scene.pairs
    hits, other = collections.Counter(), collections.Counter()
    episodes = free = 0
    obs = env.observe()
    env.keep_finished = False
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(policy(obs))
        d = info["distances"].numpy()
        ended = np.nonzero(terminated.numpy())[0]
        worst = np.argmin(d["moving"][ended], axis=1)  # the sample where the moving obstacles came closest
        hit = d["moving"][ended, worst] < 0
        for k in d["moving_pair"][ended[hit], worst[hit]]:
            hits[" / ".join(names[c] for c in pairs.pair_capsules(int(k)))] += 1
        self_hit = d["self"][ended[~hit]].min(axis=1) < 0
        other.update({"self": int(self_hit.sum()), "static": int((~self_hit).sum())})
        episodes += len(info["episodes"])
        free += int((~info["episodes"].collided.any(axis=1)).sum())
    return {"episodes": episodes, "collision_free": free / max(episodes, 1), "moving_hits": dict(hits.most_common()),
            "other_collisions": dict(other)}


RANDOM_COLUMNS = ("scene", "thesis", "judge_samples", "free_random", "wait_random")  # Table 4.7's, per scene


def table_4_7(out: Path, device: str = "cpu", seconds: float = 60.0, worlds: int = 64, progress=None,
              scenes=SCENES) -> list[dict]:
    """The rows of `scenes` and those of the other scenes stored in OUT/table_4_7.json: per scene and collision
    checks (ours, then the thesis' where THESIS_CHECKS names the scene) the scene's backup, then its experiments.
    A stored row measured the same way (`_how`: settings and the backup's file) is kept, not measured again."""
    stored = _stored(out, "table_4_7.json", scenes)
    rows = [r for r in _read(out, "table_4_7.json") if r["scene"] not in scenes]
    for scene in scenes:
        for checks in _checks(scene):
            judged = {"judge_samples": checks, "device": device}

            def free(agent):
                return collision_free_share(scene, agent, **judged)

            def wait(agent, backup=None):
                w = waiting_time(scene, agent, task="backup", worlds=worlds, seconds=seconds, safe_for=2.0,
                                 progress=progress, backup=backup, **judged)  # safe starts: for this policy
                return dataclasses.asdict(w) | {"text": w.text()}

            base = None  # the random agent's columns, shared by the scene's rows: measured once, where needed
            for experiment, path in _backups(scene):
                # the random agent's columns: from starts safe for the scene's backup, so its file counts too
                how = _how(backup_policy(scene), path, worlds=worlds, seconds=seconds, device=device)
                row = stored.get(_key({"scene": scene, "judge_samples": checks} | experiment))
                if row is not None and row.get("how") == how:
                    base = base or {k: row[k] for k in RANDOM_COLUMNS}
                else:
                    base = base or {"scene": scene, "thesis": THESIS_4_7[scene], "judge_samples": checks,
                                    "free_random": free("random"), "wait_random": wait("random")}
                    row = base | experiment | {"free_trained": free(f"ppo:{path}"),
                                               "wait_trained": wait(f"ppo:{path}", path), "how": how}
                rows.append(row)
                _write(out, "table_4_7.json", rows + _unreached(stored, rows))
    _write(out, "table_4_7.json", rows)  # done: rows of experiments no longer committed go
    return rows


def table_4_8(out: Path, device: str = "cpu", seconds: float = 30.0, worlds: int = 64, horizons=HORIZONS,
              progress=None, scenes=SCENES) -> list[dict]:
    """The rows of `scenes` and those of the other scenes stored in OUT/table_4_8.json: per scene, collision
    checks of the judge (ours, then the thesis' where THESIS_CHECKS names the scene; the shield's own rollout
    checks alike in both), backup policy and forecast. A stored row measured the same way (`_how`) is kept."""
    stored = _stored(out, "table_4_8.json", scenes)
    rows = [r for r in _read(out, "table_4_8.json") if r["scene"] not in scenes]
    for scene in scenes:
        for checks in _checks(scene):
            for experiment, path in _backups(scene):
                for forecast in ("deterministic",) if scene == "space" else ("stochastic", "deterministic"):
                    how = _how(path, worlds=worlds, seconds=seconds, device=device, horizons=list(horizons))
                    row = {"scene": scene, "forecast": forecast, "thesis": THESIS_4_8[(scene, forecast)],
                           "thesis_4_9": THESIS_4_9[(scene, forecast)], "judge_samples": checks} | experiment
                    old = stored.get(_key(row))
                    if old is not None and old.get("how") == how:
                        rows.append(old)
                        continue
                    for n in horizons:
                        w = waiting_time(scene, "random", shield="learned_backup",
                                         shield_options={"horizon": n, "forecast": forecast},
                                         worlds=worlds, seconds=seconds, safe_for=3.0, device=device,
                                         progress=progress, backup=path, judge_samples=checks)
                        row[f"N={n}"] = dataclasses.asdict(w) | {"text": w.text()}
                    rows.append(row | {"how": how})
                    _write(out, "table_4_8.json", rows + _unreached(stored, rows))
    _write(out, "table_4_8.json", rows)  # done: rows of experiments no longer committed go
    return rows


def _how(*backups: Path, **settings) -> dict:
    """How a row was measured: the evaluation's settings and the backup policies' files (SHA-1). A stored row with
    the same `how` is kept by a rerun (an interrupted run, or one after a new experiment, loses no finished row)."""
    from benchmark.agents.ppo import file_digest

    return settings | {"backups_sha1": [file_digest(b) for b in backups]}


def _key(row: dict) -> tuple:
    return (row["scene"], row.get("forecast", ""), row.get("judge_samples", JUDGE_SAMPLES), row.get("policy", ""))


def _stored(out: Path, name: str, scenes) -> dict:
    """The stored rows of `scenes`, by `_key`."""
    return {_key(r): r for r in _read(out, name) if r["scene"] in scenes}


def _unreached(stored: dict, rows: list[dict]) -> list[dict]:
    """The stored rows that this run has not reached yet: written back with every row, so that an interrupted run
    leaves them in place."""
    done = {_key(r) for r in rows}
    return [r for k, r in stored.items() if k not in done]


def _checks(scene: str) -> tuple:
    """The judge's collision checks per decision step that `scene`'s rows are evaluated with: ours, then the
    thesis' where THESIS_CHECKS names the scene."""
    return (JUDGE_SAMPLES,) + ((THESIS_CHECKS[scene],) if scene in THESIS_CHECKS else ())


def _backups(scene: str):
    """({}, the scene's backup policy), then ({"variant": how, "policy": folder}, path) for each committed
    experiment of the scene (EXPERIMENTS)."""
    yield {}, backup_policy(scene)
    for experiment, folder, how in EXPERIMENTS:
        path = POLICIES / folder / "policy.pt"
        if experiment == scene and path.is_file():
            yield {"variant": how, "policy": folder}, path


def _read(out: Path, name: str) -> list[dict]:
    path = out / name
    return json.loads(path.read_text()) if path.is_file() else []


def _sorted(rows) -> list[dict]:
    """Rows in the tables' order: by scene, forecast, then the scene's backup before its experiments."""
    return sorted(rows, key=lambda r: (SCENES.index(r["scene"]), r.get("forecast", ""),
                                       -r.get("judge_samples", JUDGE_SAMPLES), r.get("variant", "")))


def _write(out: Path, name: str, rows):
    rows = _sorted(rows)
    out.mkdir(parents=True, exist_ok=True)
    (out / name).write_text(json.dumps(rows, indent=1, default=float) + "\n")


TABLES = ("4.7", "4.8")  # Table 4.9 comes with 4.8 (the same runs)


def evaluate(table: str, out: Path, device: str = "cpu", worlds: int | None = None, seconds: float | None = None,
             progress=None, scenes=SCENES) -> list[dict]:
    if table == "4.7":
        return _sorted(table_4_7(out, device=device, worlds=worlds or 256, seconds=seconds or 200.0,
                                 progress=progress, scenes=scenes))
    if table == "4.8":
        return _sorted(table_4_8(out, device=device, worlds=worlds or 64, seconds=seconds or 120.0,
                                 progress=progress, scenes=scenes))
    raise ValueError(f"backup study: no table {table!r}; tables: {', '.join(TABLES)}")


def markdown(table: str, rows: list[dict]) -> str:
    if table == "4.7":
        lines = ["# Thesis Table 4.7 beside shieldbench", "",
                 "Backup policies trained on the backup task (section 4.6.1, eq. 4.11; "
                 "`results/policies/<scene>-backup-s0/`). A: share of 1000 episodes of 20 steps from random states "
                 "in motion without a collision (each of 500 worlds' first 2 episodes). B: time until a collision "
                 "from starts where the backup policy is "
                 "safe for 2 s (a twin environment with the same seed and obstacle futures runs it first), one "
                 "episode per kept world, total observed time over collisions. Thesis / ours; regenerate with "
                 "`shieldbench thesis --table 4.7`. Collisions are checked 6 times per decision step; the rows "
                 "\"checked at t + 1\" check once per decision, the pose the action leads to, as the thesis' "
                 "training does (section 4.6.1): the ball moves 0.6 m in a step and can pass a link between two "
                 "checks unseen.", "",
                 "| scene | A: random agent | A: trained agent | B: random agent | B: trained agent | B: worlds kept, "
                 "time observed |", "| --- | --- | --- | --- | --- | --- |"]
        for r in rows:
            t = r["thesis"]
            label = r["scene"]
            if r.get("judge_samples", JUDGE_SAMPLES) != JUDGE_SAMPLES:
                label += ", checked at t + 1"
            if "variant" in r:  # an experiment of ours: the thesis' figures are those of the scene's backup
                label = f"{label}: `{r['policy']}`, {r['variant']} (not in the thesis)"
            lines.append(f"| {label} | {t[0]} / {100 * r['free_random']:.0f} % | {t[1]} / "
                         f"{100 * r['free_trained']:.0f} % | {t[2]} s / {r['wait_random']['text']} | {t[3]} s / "
                         f"{r['wait_trained']['text']} | {r['wait_trained']['worlds']}, "
                         f"{r['wait_trained']['seconds']:.0f} s |")
        return "\n".join(lines) + "\n"
    lines = ["# Thesis Tables 4.8 and 4.9 beside shieldbench", "",
             "A random task agent behind the learned-backup shield (`shields.learned_backup`, horizon N, the "
             "committed backup policy of each scene), from starts where the backup policy is safe for 3 s; time "
             "until a collision (total observed time over collisions, thesis / ours) and, in brackets, the share of "
             "collisions that involve no moving obstacle (Table 4.9, thesis / ours). Collisions are checked 6 times "
             "per step; the rows \"checked at t + 1\" check once per decision, as the thesis (section 4.6.1; "
             "Table 4.7's note). Regenerate with `shieldbench thesis --table 4.8`.", "",
             "| scene, forecast | " + " | ".join(f"N = {n}" for n in HORIZONS) + " |",
             "| --- | " + " | ".join("---" for _ in HORIZONS) + " |"]
    for r in rows:
        cells = []
        for i, n in enumerate(HORIZONS):
            w = r.get(f"N={n}")
            if w is None:
                cells.append("-")
                continue
            share = f"{100 * w['without_moving'] / w['collisions']:.0f} %" if w["collisions"] else "-"
            cells.append(f"{r['thesis'][i]} s / {w['text']} ({r['thesis_4_9'][i]} / {share})")
        label = f"{r['scene']}, {r['forecast']}"
        if r.get("judge_samples", JUDGE_SAMPLES) != JUDGE_SAMPLES:
            label += ", checked at t + 1"
        if "variant" in r:  # an experiment of ours (EXPERIMENTS): the thesis' figures are those of the scene's backup
            label += f", backup `{r['policy']}` ({r['variant']}; not in the thesis)"
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
