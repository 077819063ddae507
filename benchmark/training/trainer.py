"""`train`: PPO (rsl-rl's `OnPolicyRunner`) on a batched environment behind a shield, into a run directory:

    RUN/config.json        the TrainConfig, and provenance (commit, versions, device, seed, start time)
    RUN/tensorboard/       rsl-rl's TensorBoard writer (losses, /episode/... metrics, steps/s); its text log in
    RUN/train.log          (rsl-rl prints a block per iteration; the console shows a progress bar instead)
    RUN/checkpoints/       model_<it>.pt every `save_every` iterations and at the end (the latest 3 kept): the
                           runner's state (actor,
                           critic, optimiser, iteration) plus the environment's snapshot and the random generators,
                           so that `resume` continues exactly (static scenes, kinematic fidelity; elsewhere the
                           episodes restart from new starts)
    RUN/policy.pt          the exported policy (benchmark.training.policy_file), rewritten at every checkpoint
    RUN/progress.json      per iteration: env steps, wall-clock, mean reward and episode metrics (a published
                           agent's copy is gzipped, progress.json.gz: `read_curve` reads either)
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import json
import random
import time
from pathlib import Path

import numpy as np
import torch

from benchmark.training.config import TrainConfig


KEEP_CHECKPOINTS = 3  # the latest checkpoints kept in RUN/checkpoints


@dataclasses.dataclass
class TrainResult:
    run_dir: Path
    policy: Path
    iterations: int  # completed iterations in total (including those before a resume)
    env_steps: int
    wall_clock_s: float  # training time in total (including before a resume)
    last: dict  # the last iteration's record (progress.json)


def _seed_everything(seed: int):
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _rng_states() -> dict:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None}


def _set_rng_states(states: dict):
    # RNG states are CPU byte tensors; a checkpoint loaded with map_location="cuda" moved them to the GPU.
    torch.set_rng_state(states["torch"].cpu())
    np.random.set_state(states["numpy"])
    random.setstate(states["python"])
    if states.get("cuda") is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all([s.cpu() for s in states["cuda"]])


def _provenance(cfg: TrainConfig) -> dict:
    from benchmark import machine, runner

    from importlib.metadata import version

    prov = runner.provenance()

    return prov | {"device": cfg.env.device, "machine": machine.describe(cfg.env.device),
                   "torch": torch.__version__, "rsl_rl": version("rsl-rl-lib"), "warp": version("warp-lang"),
                   "seed": cfg.env.seed,
                   "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def latest_checkpoint(run_dir: Path) -> Path | None:
    ckpts = sorted(Path(run_dir, "checkpoints").glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    return ckpts[-1] if ckpts else None


class _OutOfTime(Exception):
    """Raised from the iteration callback when the wall-clock budget is spent (after a checkpoint)."""


def train(cfg: TrainConfig | None, run_dir: Path, resume: bool = False, progress=None,
          iterations: int | None = None, max_seconds: float | None = None) -> TrainResult:
    """Train (or, with `resume`, continue the run in `run_dir` from its latest checkpoint, with the config saved
    there) until `cfg.iterations` iterations are done in total (or `iterations` more, if given), or until this
    call has trained `max_seconds` (then it checkpoints and returns early: resume to go on).

    progress(done, total, record): called after every iteration with the iteration's record."""
    from benchmark.envs import make_env
    from benchmark.envs.rsl import RslVecEnv
    from benchmark.training import policy_file

    run_dir = Path(run_dir)
    config_path = run_dir / "config.json"
    checkpoint = None
    initial = None  # --init-from of a fresh run: (TorchScript actor, its header)
    if resume:
        if not config_path.is_file():
            raise ValueError(f"--resume: {run_dir} holds no training run (no config.json)")
        saved = json.loads(config_path.read_text())
        saved_cfg = TrainConfig.from_dict(saved["config"])
        if cfg is not None:
            mine, theirs = _comparable(cfg), _comparable(saved_cfg)
            changed = sorted(k for k in mine if k != "iterations" and mine[k] != theirs[k])
            if changed:
                raise ValueError(f"--resume: {run_dir} was trained with another {', '.join(changed)}; resume it "
                                 "with its options (only the number of iterations may grow) or train into a new --out")
            # where the bookkeeping runs may change (e.g. a run begun before device bookkeeping existed)
            saved_cfg = dataclasses.replace(saved_cfg, iterations=cfg.iterations,
                                            env=saved_cfg.env.replace(bookkeeping=cfg.env.bookkeeping))
        cfg = saved_cfg
        provenance = saved["provenance"]
        checkpoint = latest_checkpoint(run_dir)
        if checkpoint is None:
            raise ValueError(f"--resume: {run_dir} has no checkpoint yet")
    else:
        if config_path.exists():
            raise ValueError(f"{run_dir} already holds a training run: --resume it or choose a new --out")
        provenance = _provenance(cfg)
        if cfg.init_from:
            initial = policy_file.load(Path(cfg.init_from))
            provenance["init_from"] = initial_policy(cfg, initial[1])

    _seed_everything(cfg.env.seed)
    env = make_env(cfg.env)
    if not resume:  # the run folder is written only once the run can start: a wrong --init-from leaves none
        if initial is not None:
            policy_file.check_layout(initial[1], env.observation_layout, f"--init-from {cfg.init_from}")
        run_dir.mkdir(parents=True, exist_ok=True)
        _write_json(config_path, {"config": cfg.to_dict(), "provenance": provenance})
    env.keep_finished = False
    venv = RslVecEnv(env)
    _Runner = runner_class()
    log = open(run_dir / "train.log", "a")
    with contextlib.redirect_stdout(log):
        runner = _Runner(venv, cfg.ppo(), log_dir=str(run_dir / "tensorboard"), device=venv.device)
    records = _read_records(run_dir)
    # a run started from another's policy counts its env steps and wall-clock on from that policy's
    before = provenance.get("init_from") or {}
    steps_before = int(before.get("env_steps", 0))
    wall_before = float(before.get("wall_clock_s", 0.0))
    if initial is not None:
        copy_actor(runner.alg.get_policy(), initial[0], f"--init-from {cfg.init_from}")
    if checkpoint is not None:
        infos = runner.load(str(checkpoint), map_location=venv.device)
        exact = infos.get("env") is not None
        if exact:
            venv.restored(env.restore(infos["env"]))
        _set_rng_states(infos["rng"])
        wall_before = float(infos["wall_clock_s"])
        done_before = runner.current_learning_iteration + 1
        records = [r for r in records if r["iteration"] < done_before]
    else:
        done_before = 0
    target = cfg.iterations if iterations is None else done_before + int(iterations)
    if target <= done_before:
        raise ValueError(f"{run_dir}: {done_before} iterations done already (target {target})")

    header = {"observation_layout": env.observation_layout, "env": cfg.to_dict()["env"], "train": cfg.to_dict(),
              "provenance": provenance, "obs_size": env.observation_size, "num_actions": env.num_actions,
              "dt": env.dt}
    started = time.perf_counter()
    state = {"last": None}

    def snapshot():
        try:
            return env.snapshot()
        except ValueError:
            return None  # moving obstacles or dynamic fidelity: a resume restarts the episodes

    def save(it: int, wall: float):
        path = run_dir / "checkpoints" / f"model_{it}.pt"
        path.parent.mkdir(exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        runner.save(str(tmp), infos={"env": snapshot(), "rng": _rng_states(), "wall_clock_s": wall,
                                     "env_steps": steps_before + (it + 1) * cfg.env_steps_per_iteration})
        tmp.replace(path)
        for old in sorted(path.parent.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))[:-KEEP_CHECKPOINTS]:
            old.unlink()  # the latest few are enough to resume; a long run would otherwise fill the disk
        meta = header | {"iterations": it + 1, "env_steps": steps_before + (it + 1) * cfg.env_steps_per_iteration,
                         "wall_clock_s": wall}
        policy_file.export(runner.alg.get_policy(), run_dir / "policy.pt", meta)

    def on_iteration(r, it, loss_dict, stats_dict):
        wall = wall_before + time.perf_counter() - started
        if env.books is not None:  # device bookkeeping: the episode means are read once per iteration
            venv.refresh_episode_stats()
            writer = getattr(r.logger, "writer", None)
            if writer is not None:
                for key, value in venv.episode_stats.items():
                    writer.add_scalar(key, value, it)
        record = {"iteration": it, "env_steps": steps_before + (it + 1) * cfg.env_steps_per_iteration,
                  "wall_clock_s": wall,
                  # this process's rate: env_steps / wall_clock_s would average in a resumed or --init-from run's
                  # history (another machine's, perhaps)
                  "steps_per_second": (it + 1 - done_before) * cfg.env_steps_per_iteration
                  / max(wall - wall_before, 1e-9),
                  "mean_reward": venv.pop_mean_reward(), "episodes_ended": venv.episodes_ended,
                  # the actor's noise (mean std): with actions clipped to [-1, 1] it can grow unchecked (max_std)
                  "action_std": stats_dict.get("Model/mean_policy_std"),
                  **{k.removeprefix("/episode/"): v for k, v in venv.episode_stats.items()}}
        records.append(record)
        state["last"] = record
        out_of_time = max_seconds is not None and time.perf_counter() - started >= max_seconds
        if (it + 1) % cfg.save_every == 0 or it + 1 == target or out_of_time:
            save(it, wall)
            _write_json(run_dir / "progress.json", records)
        if progress is not None:
            progress(it + 1, target, record)
        if out_of_time and it + 1 < target:
            raise _OutOfTime

    runner.iteration_callbacks.append(on_iteration)
    with contextlib.redirect_stdout(log):
        try:
            runner.learn(target - done_before)
        except _OutOfTime:
            pass
        finally:
            writer = getattr(runner.logger, "writer", None)
            if writer is not None and hasattr(writer, "close"):
                writer.close()  # TensorBoard's SummaryWriter flushes in a thread of its own: done before returning
            log.flush()
    log.close()
    last = state["last"]
    done = last["iteration"] + 1
    return TrainResult(run_dir=run_dir, policy=run_dir / "policy.pt", iterations=done,
                       env_steps=last["env_steps"], wall_clock_s=last["wall_clock_s"], last=last)


def initial_policy(cfg: TrainConfig, meta: dict) -> dict:
    """What `cfg.init_from` names (a policy file whose header is `meta`: benchmark.training.policy_file), checked
    against `cfg`: the same actor widths (scene, task, targets and the observation layout are compared with the
    environment's, policy_file.check_layout). Its env steps and wall-clock, so that the new run counts on from them,
    and its SHA-1, so that the run says exactly which weights it began with."""
    from benchmark.agents.ppo import file_digest

    path = Path(cfg.init_from)
    theirs = meta.get("train", {})
    if tuple(theirs.get("hidden", ())) != tuple(cfg.hidden):
        raise ValueError(f"--init-from {path}: its actor has hidden widths {theirs.get('hidden')}, this run "
                         f"{list(cfg.hidden)}")
    return {"policy": str(path), "sha1": file_digest(path), "iterations": int(meta["iterations"]),
            "env_steps": int(meta["env_steps"]), "wall_clock_s": float(meta["wall_clock_s"]),
            "device": meta["provenance"]["device"], "shield": meta["env"]["shield"]}


def copy_actor(actor, exported_module, where: str) -> None:
    """Copy an exported actor (policy_file's TorchScript module: observation normaliser and MLP) into rsl-rl's
    actor; the action noise keeps the run's init_std. Every exported tensor must land on one of the same name and
    shape, and every tensor of the actor but its noise must be given."""
    exported = exported_module.state_dict()
    own = actor.state_dict()
    wrong = [k for k, v in exported.items() if k not in own or own[k].shape != v.shape]
    if wrong:
        raise ValueError(f"{where}: tensors {wrong} have no counterpart in this run's actor")
    missing = [k for k in own if k not in exported and not k.startswith("distribution")]
    if missing:
        raise ValueError(f"{where}: the file lacks the actor's {missing}")
    actor.load_state_dict({k: v.to(own[k].device) for k, v in exported.items()}, strict=False)


def _comparable(cfg: TrainConfig) -> dict:
    """A TrainConfig as a resume compares it: its environment by `EnvConfig.resume_identity` (the same rules as a
    result's identity, so what changes no result, like the human's policy in a scene without one, or where the
    bookkeeping runs, may differ)."""
    return cfg.to_dict() | {"env": cfg.env.resume_identity()}


def runner_class():
    from rsl_rl.runners import OnPolicyRunner

    class Runner(OnPolicyRunner):
        """rsl-rl's runner; its own model saves (at iteration 0 and at the end, without the environment's state)
        are left out: `train` writes the checkpoints."""

        def save(self, path: str, infos: dict | None = None) -> None:
            if infos is not None:
                super().save(path, infos)

    return Runner


def _read_records(run_dir: Path) -> list:
    path = run_dir / "progress.json"
    return json.loads(path.read_text()) if path.is_file() else []


# A published agent's learning curve (results/policies/<row>/): the run's progress.json gzipped, a tenth of its size
# (the plain files were half of the repository, which travels with every lent-GPU call: 64 MiB in all)
PUBLISHED_CURVE = "progress.json.gz"


def publish_curve(run_dir: Path, dest: Path) -> Path:
    """Write RUN/progress.json to DEST/progress.json.gz (no timestamp in the header: the same curve, the same
    bytes)."""
    import gzip

    out = Path(dest) / PUBLISHED_CURVE
    out.write_bytes(gzip.compress((Path(run_dir) / "progress.json").read_bytes(), mtime=0))
    return out


def read_curve(folder: Path) -> list:
    """The per-iteration records of a run directory (progress.json) or a published agent (progress.json.gz)."""
    import gzip

    folder = Path(folder)
    if (folder / PUBLISHED_CURVE).is_file():
        return json.loads(gzip.decompress((folder / PUBLISHED_CURVE).read_bytes()))
    if (folder / "progress.json").is_file():
        return json.loads((folder / "progress.json").read_text())
    raise ValueError(f"{folder}: no learning curve (progress.json or {PUBLISHED_CURVE})")


def _write_json(path: Path, data):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, default=_jsonable) + "\n")
    tmp.replace(path)


def _jsonable(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
