"""Training data for the risk estimators (thesis section 5.3.1): tuples (s_t, a_t, s_{t+1}, q), q = 1 where
executing the random action a_t and then N steps of the backup policy collides.

For all worlds at once: the backup task's environment (section 4.6.1: random collision-free poses with random
feasible velocities and accelerations, episodes of 2 s) starts every world; in each step a random action a_t is
drawn for every world, the learned-backup shield's background rollout (`shields.learned_backup`: the candidate
step, then N backup steps, distances of every checked pose in one launch) labels it with the obstacles' true
future (the deterministic forecast: their own random streams), and then the environment executes a_t. So the
states are the backup task's starts and the states that random motion leads to from there (a world that collides
starts afresh). A collision is any checked distance below zero (self, static or moving), `samples` checks per
step (3 per 0.1 s: 30 Hz, where the thesis checks at 100 Hz, section 4.5.3).

With `agent` (a trained task policy's file; ours, not the thesis'): the states are that agent's instead, in its
own environment (its reaching task behind its own shield, as it is evaluated), and a_t is its action plus Gaussian
noise of std `agent_noise` (clipped to [-1, 1]), labelled the same way; the environment then executes a_t through
the agent's shield. A network trained on random actions alone misses many dangerous actions of trained agents
(`results/diagnostics/human_risk_collisions.txt`: most of their collisions follow a task action it rated safe);
such tuples, added to the random ones (`benchmark.risk.training.train` takes several folders), show it those.

On disk, a folder:

    meta.json          provenance: scene, horizon N, samples, seed, worlds, steps per chunk, the backup policy's
                       file and SHA-1, the environment's configuration hash, benchmark version, device, and per
                       chunk its points, positives and seconds
    chunk_00000.npz    float32 (P, J) q qd qdd action q1 qd1 qdd1, (P, M) moving moving1 (the obstacles'
                       observation at t and t+1), (P,) closest (the rollout's closest distance, m), uint8 label

Chunk k comes from its own environment seeded from (seed, k), so any chunk can be made again alone: an
interrupted generation resumes with the chunks it lacks, and every chunk is written whole (a temporary file
renamed) or not at all.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

FIELDS = ("q", "qd", "qdd", "moving", "action", "q1", "qd1", "qdd1", "moving1", "closest", "label")
HORIZONS = {"space": 20, "ball": 20, "human": 30}  # N of the thesis' datasets (FACTS: 20 for space, ball; 30 human)
FORMAT = 1


def chunk_seed(seed: int, chunk: int) -> int:
    return (int(seed) * 1_000_003 + int(chunk)) % (2**31 - 1)


def _chunk_path(out: Path, k: int) -> Path:
    return out / f"chunk_{k:05d}.npz"


def generate(scene: str, out: Path, points: int, horizon: int | None = None, seed: int = 0, device: str = "cpu",
             worlds: int = 1024, steps_per_chunk: int = 16, samples: int = 3, backup: Path | None = None,
             agent: Path | None = None, agent_noise: float = 0.3, progress=None) -> dict:
    """Generate (or complete) the dataset in `out` to at least `points` tuples; returns its meta. A folder made
    with other settings is a ValueError (a dataset is one distribution)."""
    from benchmark.agents.backup import BackupPolicy, default_policy
    from benchmark.agents.ppo import file_digest
    from benchmark.envs.forecast import make_forecast
    from benchmark.version import BENCHMARK_VERSION
    from scenes.catalog import scene_spec
    from shields.learned_backup import LearnedBackupConfig, LearnedBackupShield

    if not scene_spec(scene).moving:
        raise ValueError(f"risk data: scene {scene!r} has no moving obstacles (the risk estimators are for space, "
                         "ball, human)")
    horizon = HORIZONS.get(scene, 20) if horizon is None else int(horizon)
    if horizon < 1:
        raise ValueError(f"risk data: horizon must be >= 1 backup step, got {horizon}")
    if points < 1 or worlds < 1 or steps_per_chunk < 1 or samples < 1:
        raise ValueError("risk data: points, worlds, steps_per_chunk and samples must be positive")
    backup = Path(backup) if backup else default_policy(scene)
    if agent is not None:
        agent = Path(agent)
        if not agent.is_file():
            raise ValueError(f"risk data: agent {agent} is not a file (a trained task policy's policy.pt)")
        if not 0 <= agent_noise <= 2:
            raise ValueError(f"risk data: agent_noise must be in [0, 2] (the std of the noise on actions in [-1, 1]), "
                             f"got {agent_noise}")
    out = Path(out)
    settings = {"format": FORMAT, "scene": scene, "horizon": horizon, "samples": samples, "seed": int(seed),
                "worlds": int(worlds), "steps_per_chunk": int(steps_per_chunk), "backup_policy": str(backup),
                "backup_sha1": file_digest(backup), "benchmark_version": BENCHMARK_VERSION}
    if agent is not None:  # absent for random actions, so that the datasets made before agents keep their meta
        settings |= {"agent": str(agent), "agent_sha1": file_digest(agent), "agent_noise": float(agent_noise)}
    meta = read_meta(out) if (out / "meta.json").is_file() else None
    if meta is not None:
        changed = sorted(k for k, v in settings.items() if meta.get(k) != v)
        if changed:
            raise ValueError(f"risk data: {out} was generated with other {', '.join(changed)} "
                             f"({', '.join(f'{k}={meta.get(k)!r}' for k in changed)}); use another folder")
    else:
        meta = settings | {"device": device, "fields": list(FIELDS), "chunks": {}}
    out.mkdir(parents=True, exist_ok=True)
    per_chunk = worlds * steps_per_chunk
    chunks = -(-int(points) // per_chunk)
    todo = [k for k in range(chunks) if not _chunk_path(out, k).is_file()]
    done = chunks - len(todo)
    if progress is not None:
        progress(done, chunks)
    for k in todo:
        start = time.perf_counter()
        env, policy = _environment(scene, chunk_seed(seed, k), worlds, device, samples, agent)
        meta["env_hash"] = env.config.hash()
        labeler = LearnedBackupShield(env.scene, env.dt, LearnedBackupConfig(
            policy=str(backup), horizon=horizon, samples=samples, safety_distance=0.0, forecast="deterministic"),
            backup=BackupPolicy(backup, env.scene))
        rng = np.random.default_rng(chunk_seed(seed, k) + 7)
        rows = {name: [] for name in FIELDS}
        import warp as wp

        obs = env.observe() if policy is not None else None
        for _ in range(steps_per_chunk):
            s = env.state
            if policy is None:
                a = rng.uniform(-1, 1, (worlds, env.num_actions))
            else:
                a = np.clip(policy(obs).numpy() + agent_noise * rng.standard_normal((worlds, env.num_actions)), -1, 1)
            action = wp.array(a.astype(np.float32), device=env.device)
            forecast = make_forecast(env, horizon + 1, samples, True)
            labeler.forecast = forecast
            roll = labeler.rollout((s.q, s.qd, s.qdd), action)
            q1, qd1, qdd1 = labeler.kinematic.step(s.q, s.qd, s.qdd, roll["qdd_task"])
            for name, value in (("q", s.q), ("qd", s.qd), ("qdd", s.qdd), ("moving", forecast.observations[0]),
                                ("action", action), ("q1", q1), ("qd1", qd1), ("qdd1", qdd1),
                                ("moving1", forecast.observations[1]), ("closest", roll["closest"])):
                rows[name].append(value.numpy().astype(np.float32))
            rows["label"].append(roll["unsafe"].numpy().astype(np.uint8))
            obs = env.step(action)[0]
        arrays = {name: np.concatenate(v) for name, v in rows.items()}
        tmp = out / f".chunk_{k:05d}.tmp.npz"
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, _chunk_path(out, k))
        meta["chunks"][str(k)] = {"points": int(arrays["label"].size), "positives": int(arrays["label"].sum()),
                                  "seconds": round(time.perf_counter() - start, 2)}
        _write_meta(out, meta)
        done += 1
        if progress is not None:
            progress(done, chunks)
    _write_meta(out, meta)
    return meta


def _environment(scene: str, seed: int, worlds: int, device: str, samples: int, agent: Path | None):
    """(environment, task policy or None) of one chunk: the backup task's starts for random actions; the agent's
    own environment (its configuration from its policy file, with this chunk's worlds, seed and device) for an
    agent's."""
    from benchmark.envs import make_env

    if agent is None:
        return make_env(scene, task="backup", shield="kinematic", num_worlds=worlds, seed=seed, device=device,
                        episode_seconds=2.0, judge_samples=samples), None
    from benchmark.agents.ppo import PPOPolicy
    from benchmark.training import policy_file
    from benchmark.training.config import TrainConfig

    _, meta = policy_file.load(agent)
    config = TrainConfig.from_dict(meta["train"]).env.replace(num_worlds=worlds, seed=seed, device=device)
    if config.scene != scene:
        raise ValueError(f"risk data: agent {agent} was trained in scene {config.scene!r}, not {scene!r}")
    env = make_env(config)
    env.keep_finished = False  # no episode records are needed, and a long generation would pile them up
    return env, PPOPolicy(agent, env)


def _write_meta(out: Path, meta: dict):
    tmp = out / ".meta.json.tmp"
    tmp.write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, out / "meta.json")


def read_meta(out: Path) -> dict:
    path = Path(out) / "meta.json"
    if not path.is_file():
        raise ValueError(f"risk data: {out} holds no dataset (no meta.json; make one with `shieldbench risk data`)")
    return json.loads(path.read_text())


def load(out: Path, chunks=None) -> dict:
    """The dataset's arrays, chunks concatenated in order (`chunks`: a subset of chunk numbers)."""
    out = Path(out)
    meta = read_meta(out)
    numbers = sorted(int(k) for k in meta["chunks"]) if chunks is None else sorted(chunks)
    if not numbers:
        raise ValueError(f"risk data: {out} has no finished chunk")
    parts = {name: [] for name in FIELDS}
    for k in numbers:
        with np.load(_chunk_path(out, k)) as z:
            for name in FIELDS:
                parts[name].append(z[name])
    return {name: np.concatenate(v) for name, v in parts.items()}
