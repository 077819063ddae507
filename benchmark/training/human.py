"""The trained human (section 4.6): PPO (rsl-rl's `OnPolicyRunner`) on `benchmark.envs.human_reach`, the human alone
reaching random target points through its kinematic mapping; and the evaluation that compares it with the scripted
controller and a random policy.

    python -m benchmark.training.human train --worlds 512 --minutes 20 --seed 0 --out runs/human
    python -m benchmark.training.human evaluate --policy runs/human/policy.pt   # or scripted, random
    python -m benchmark.training.human publish runs/human results/policies/human-reach-s0

A run directory holds config.json (the `HumanTrainConfig` and provenance), progress.json (per iteration: env
steps, wall-clock, mean reward, targets reached per second, mean time to a target), train.log (rsl-rl's log),
checkpoint.pt (the runner's state at the end) and policy.pt, the exported policy (`benchmark.training.policy_file`,
its header with the observation layout, config, seed, device, env steps and wall-clock), which
`benchmark.agents.human.HumanReachAgent` loads. `publish` copies the small files to a folder of results/policies/
and writes its summary.json (the evaluation figures beside the training's).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import datetime
import json
import math
import random
import shutil
import sys
import time
from pathlib import Path

import numpy as np

EVAL_WORLDS = 256
EVAL_SECONDS = 40.0  # per world: 5 episodes of 8 s, each from rest (as the human scene resets the human)
EVAL_EPISODE_SECONDS = 8.0  # the robots' episodes (EnvConfig.episode_seconds)
EVAL_SEED = 1000  # targets other than the training's


@dataclasses.dataclass(frozen=True)
class HumanTrainConfig:
    """The human's training run: its environment, PPO (the fields and layout of `TrainConfig`), the budget."""

    num_worlds: int = 512
    device: str = "cpu"
    seed: int = 0
    dt: float = 0.1
    episode_seconds: float = 6.0
    random_start: float = 0.5
    iterations: int = 1000
    steps_per_iteration: int = 24
    hidden: tuple = (128, 128)
    learning_rate: float = 1e-3
    entropy_coef: float = 0.005
    init_std: float = 0.8
    min_std: float | None = None  # bounds of the action noise (TrainConfig.min_std / max_std)
    max_std: float | None = None
    learning_epochs: int = 5
    mini_batches: int = 4
    gamma: float = 0.99
    lam: float = 0.95  # GAE's lambda (TrainConfig.lam)
    desired_kl: float = 0.01

    def __post_init__(self):
        for name in ("num_worlds", "iterations", "steps_per_iteration", "learning_epochs", "mini_batches"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        for name in ("dt", "episode_seconds", "learning_rate", "init_std", "desired_kl"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        from benchmark.training.config import check_lam, check_std_bounds

        check_std_bounds(self.min_std, self.init_std, self.max_std)
        check_lam(self.lam)

    @property
    def env_steps_per_iteration(self) -> int:
        return self.steps_per_iteration * self.num_worlds

    def ppo(self) -> dict:
        """The OnPolicyRunner configuration: `TrainConfig.ppo`'s, which reads only the PPO fields shared here."""
        from benchmark.training.config import TrainConfig

        return TrainConfig.ppo(self)

    def make_env(self):
        from benchmark.envs.human_reach import HumanReachEnv

        return HumanReachEnv(self.num_worlds, device=self.device, seed=self.seed, dt=self.dt,
                             episode_seconds=self.episode_seconds, random_start=self.random_start)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self) | {"hidden": list(self.hidden)}


def _provenance(cfg: HumanTrainConfig) -> dict:
    from importlib.metadata import version

    import torch

    from benchmark import machine, runner

    return runner.provenance() | {
        "device": cfg.device, "machine": machine.describe(cfg.device), "torch": torch.__version__,
        "rsl_rl": version("rsl-rl-lib"), "warp": version("warp-lang"), "seed": cfg.seed,
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


class _OutOfTime(Exception):
    pass


def train(cfg: HumanTrainConfig, run_dir: Path, max_seconds: float | None = None, progress=None) -> dict:
    """Train into `run_dir` (new) for `cfg.iterations` iterations or until `max_seconds` of training have passed;
    returns the last iteration's record. progress(record) is called after every iteration."""
    import torch
    from rsl_rl.runners import OnPolicyRunner

    from benchmark.envs.human_reach import HumanVecEnv
    from benchmark.training import policy_file

    run_dir = Path(run_dir)
    if (run_dir / "config.json").exists():
        raise ValueError(f"{run_dir} already holds a training run: choose a new --out")
    run_dir.mkdir(parents=True, exist_ok=True)
    provenance = _provenance(cfg)
    _write_json(run_dir / "config.json", {"config": cfg.to_dict(), "provenance": provenance})
    random.seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    env = cfg.make_env()
    venv = HumanVecEnv(env)
    log = open(run_dir / "train.log", "a")
    with contextlib.redirect_stdout(log):
        runner = OnPolicyRunner(venv, cfg.ppo(), log_dir=None, device=venv.device)
    header = {"observation_layout": env.observation_layout, "env": {k: v for k, v in cfg.to_dict().items() if k in (
        "num_worlds", "device", "seed", "dt", "episode_seconds", "random_start")}, "train": cfg.to_dict(),
              "provenance": provenance, "obs_size": env.observation_size, "num_actions": env.num_actions,
              "dt": env.dt}
    records: list = []
    started = time.perf_counter()
    last = {"counters": env.task.counters()}

    def export(it: int, wall: float):
        env_steps = (it + 1) * cfg.env_steps_per_iteration
        policy_file.export(runner.alg.get_policy(), run_dir / "policy.pt",
                           header | {"iterations": it + 1, "env_steps": env_steps, "wall_clock_s": wall})
        runner.save(str(run_dir / "checkpoint.pt"), infos={"iterations": it + 1, "env_steps": env_steps,
                                                           "wall_clock_s": wall})
        _write_json(run_dir / "progress.json", records)

    def on_iteration(r, it, loss_dict, stats_dict):
        wall = time.perf_counter() - started
        now = env.task.counters()
        before = last["counters"]
        reached = now["reached"] - before["reached"]
        seconds = cfg.num_worlds * cfg.steps_per_iteration * cfg.dt
        record = {"iteration": it, "env_steps": (it + 1) * cfg.env_steps_per_iteration, "wall_clock_s": wall,
                  "mean_reward": venv.pop_mean_reward(), "targets_per_second": reached / seconds,
                  "mean_time_to_target_s": (now["reach_time_s"] - before["reach_time_s"]) / max(reached, 1),
                  "timeouts_per_second": (now["timed_out"] - before["timed_out"]) / seconds,
                  "action_std": stats_dict.get("Model/mean_policy_std")}
        last["counters"] = now
        records.append(record)
        last["record"] = record
        out_of_time = max_seconds is not None and wall >= max_seconds
        if (it + 1) % 25 == 0 or it + 1 == cfg.iterations or out_of_time:
            export(it, wall)
        if progress is not None:
            progress(record)
        if out_of_time and it + 1 < cfg.iterations:
            raise _OutOfTime

    runner.iteration_callbacks.append(on_iteration)
    with contextlib.redirect_stdout(log):
        try:
            runner.learn(cfg.iterations)
        except _OutOfTime:
            pass
    log.close()
    return last["record"]


def _policy_action(policy: str, env):
    """A function () -> action (W, 8) for the environment's current state: "random", "scripted" or a policy file."""
    import warp as wp

    if policy == "random":
        rng = np.random.default_rng(env.seed)
        return lambda: wp.array(rng.uniform(-1, 1, (env.num_worlds, env.num_actions)).astype(np.float32),
                                device=env.device)
    if policy == "scripted":
        from benchmark.agents.human import scripted_action

        return lambda: scripted_action(env.kinematic, env.q, env.qd, env.qdd, env.task.goal_q)
    import torch

    from benchmark.training import policy_file

    module, meta = policy_file.load(Path(policy), "cpu" if not env.device.is_cuda else f"cuda:{env.device.ordinal}")
    policy_file.check_layout(meta, env.observation_layout, f"human policy file {policy}")

    def act():
        with torch.inference_mode():
            return wp.from_torch(module(wp.to_torch(env.observe())).clamp(-1.0, 1.0).contiguous())

    return act


def evaluate(policy: str, worlds: int = EVAL_WORLDS, seconds: float = EVAL_SECONDS, seed: int = EVAL_SEED,
             device: str = "cpu", dt: float = 0.1, episode_seconds: float = EVAL_EPISODE_SECONDS) -> dict:
    """Targets reached per second (per world), the mean time to reach one, timed-out targets per second, and the
    joint-limit check, for `policy` ("random", "scripted" or a policy file) in `worlds` worlds of `seconds` each,
    episodes of `episode_seconds` from rest, targets as the human scene's (the same seed gives every policy the
    same first target in every world)."""
    from benchmark.envs.human_reach import HumanReachEnv

    env = HumanReachEnv(worlds, device=device, seed=seed, dt=dt, episode_seconds=episode_seconds, random_start=0.0)
    act = _policy_action(policy, env)
    env.reset()
    lim = env.limits
    worst = 0.0
    steps = int(round(seconds / dt))
    started = time.perf_counter()
    for _ in range(steps):
        env.step(act())
        q, qd = env.q.numpy(), env.qd.numpy()
        worst = max(worst, float(np.max(q - lim.position_max)), float(np.max(lim.position_min - q)),
                    float(np.max(np.abs(qd) - lim.velocity_max)))
    c = env.task.counters()
    total = worlds * steps * dt
    return {"policy": policy if policy in ("random", "scripted") else "trained", "worlds": worlds,
            "seconds_per_world": steps * dt, "episode_seconds": episode_seconds, "seed": seed,
            "targets_per_second": c["reached"] / total,
            "mean_time_to_target_s": c["reach_time_s"] / c["reached"] if c["reached"] else None,
            "timeouts_per_second": c["timed_out"] / total, "targets_reached": c["reached"],
            "max_limit_excess": worst, "wall_clock_s": time.perf_counter() - started}


def publish(run_dir: Path, dest: Path, command: str | None = None) -> Path:
    """Copy a run's policy.pt, config.json and learning curve (progress.json.gz) to `dest` and write summary.json:
    the config, seed, device, env steps, wall-clock, the command, and the evaluation of the trained policy, the
    scripted controller and a random policy."""
    from benchmark.training import policy_file
    from benchmark.training.trainer import publish_curve

    run_dir, dest = Path(run_dir), Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("policy.pt", "config.json"):
        shutil.copy2(run_dir / name, dest / name)
    publish_curve(run_dir, dest)
    _, meta = policy_file.load(dest / "policy.pt")
    evaluations = {name: evaluate(str(dest / "policy.pt") if name == "trained" else name)
                   for name in ("trained", "scripted", "random")}
    summary = {"config": meta["train"], "seed": meta["train"]["seed"], "device": meta["provenance"]["device"],
               "machine": meta["provenance"]["machine"], "commit": meta["provenance"]["commit"],
               "iterations": meta["iterations"], "env_steps": meta["env_steps"],
               "wall_clock_s": meta["wall_clock_s"], "command": command, "evaluation": evaluations}
    _write_json(dest / "summary.json", summary)
    return dest


def _write_json(path: Path, data):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    tmp.replace(path)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmark.training.human")
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train the human's reaching policy")
    t.add_argument("--worlds", type=int, default=512)
    t.add_argument("--device", default="cpu")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--iterations", type=int, default=1000)
    t.add_argument("--minutes", type=float, default=None, help="wall-clock budget")
    t.add_argument("--episode-seconds", type=float, default=6.0)
    t.add_argument("--out", type=Path, required=True)
    e = sub.add_parser("evaluate", help="targets per second of a policy file, the scripted controller or random")
    e.add_argument("--policy", required=True, help="a policy file, scripted or random")
    e.add_argument("--worlds", type=int, default=EVAL_WORLDS)
    e.add_argument("--seconds", type=float, default=EVAL_SECONDS)
    u = sub.add_parser("publish", help="copy a run to results/policies/<name>/ with its summary.json")
    u.add_argument("run", type=Path)
    u.add_argument("dest", type=Path)
    u.add_argument("--train-command", default=None, help="the command that trained the run (for summary.json)")
    args = p.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    if args.command == "train":
        cfg = HumanTrainConfig(num_worlds=args.worlds, device=args.device, seed=args.seed,
                               iterations=args.iterations, episode_seconds=args.episode_seconds)

        def progress(r):
            print(f"it {r['iteration'] + 1}/{cfg.iterations} steps {r['env_steps']:.3e} wall {r['wall_clock_s']:.0f} s "
                  f"{r['env_steps'] / max(r['wall_clock_s'], 1e-9):.3e} steps/s reward {r['mean_reward']:+.4f} "
                  f"targets/s {r['targets_per_second']:.3f} time to target {r['mean_time_to_target_s']:.2f} s "
                  f"timeouts/s {r['timeouts_per_second']:.3f} std {r['action_std'] or float('nan'):.3f}",
                  file=sys.stderr, flush=True)

        r = train(cfg, args.out, max_seconds=None if args.minutes is None else 60 * args.minutes, progress=progress)
        print(f"{r['iteration'] + 1} iterations, {r['env_steps']:.3e} env steps, {r['wall_clock_s']:.0f} s: "
              f"{args.out / 'policy.pt'}", file=sys.stderr)
    elif args.command == "evaluate":
        print(json.dumps(evaluate(args.policy, worlds=args.worlds, seconds=args.seconds), indent=1))
    else:
        dest = publish(args.run, args.dest, command=args.train_command)
        print(json.dumps(json.loads((dest / "summary.json").read_text())["evaluation"], indent=1))


if __name__ == "__main__":
    main()
