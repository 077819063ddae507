"""Where an environment step's time goes: the step's named phases (benchmark.envs.core) timed one by one, with the
device synchronised around each, plus one PPO update of rsl-rl at the same world count.

python -m benchmark.perf.env_phases --device cuda --worlds 4096 [--scene one_iiwa] [--bookkeeping device]
    [--sampled] [--steps 48] [--out FILE.json]

The synchronisation costs the overlap that a real step has, so the phases add up to a little more than a step
measured whole (`seconds_per_step`, also reported). Prints one line per phase: ms per step and share.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import warp as wp

PHASES = ("_shield", "_simulate", "_get_dones", "_get_rewards", "_get_observations", "_place_targets",
          "_reset_idx", "_episodes")


def _timed(env, name, totals, device):
    inner = getattr(env, name)

    def wrapper(*args, **kwargs):
        wp.synchronize_device(device)
        start = time.perf_counter()
        out = inner(*args, **kwargs)
        wp.synchronize_device(device)
        totals[name] += time.perf_counter() - start
        return out

    setattr(env, name, wrapper)


def run(scene: str, worlds: int, device: str, bookkeeping: str, certified: bool, steps: int) -> dict:
    import torch

    from benchmark import machine, registry
    from benchmark.envs import EnvConfig, make_env

    cfg = EnvConfig(scene=scene, shield="braking", num_worlds=worlds, device=device, bookkeeping=bookkeeping,
                    shield_config=registry.shield_config("braking", certified=certified))
    env = make_env(cfg)
    env.keep_finished = False
    torch_device = "cuda" if wp.get_device(device).is_cuda else "cpu"
    gen = torch.Generator(device=torch_device).manual_seed(0)
    actions = [torch.rand((worlds, env.num_actions), generator=gen, device=torch_device) * 2 - 1 for _ in range(8)]
    for a in actions:  # warm-up: compiling, allocating, the first episodes' resets
        env.step(a)
    wp.synchronize_device(device)
    start = time.perf_counter()
    for i in range(steps):
        env.step(actions[i % len(actions)])
    wp.synchronize_device(device)
    whole = (time.perf_counter() - start) / steps
    totals = defaultdict(float)
    for name in PHASES:
        _timed(env, name, totals, device)
    books = getattr(env, "books", None)
    if books is not None:
        _timed(books, "step", totals, device)
    for i in range(steps):
        env.step(actions[i % len(actions)])
    phases = {name.strip("_") if name != "step" else "device_books": t / steps * 1e3 for name, t in totals.items()}
    return {"scene": scene, "worlds": worlds, "bookkeeping": bookkeeping, "certified": certified,
            "machine": machine.describe(device), "seconds_per_step": whole, "env_steps_per_s": worlds / whole,
            "ms_per_step": phases, "ppo_update_s": _ppo_update_seconds(env, torch_device)}


def _ppo_update_seconds(env, torch_device: str) -> float:
    """One PPO update (5 epochs x 4 mini-batches of the default TrainConfig) on a rollout of 24 steps."""
    import torch

    from benchmark.envs.rsl import RslVecEnv
    from benchmark.training import TrainConfig
    from benchmark.training.trainer import runner_class

    cfg = TrainConfig(env=env.config)
    venv = RslVecEnv(env)
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints the networks
        runner = runner_class()(venv, cfg.ppo(), log_dir=None, device=venv.device)
    obs = venv.get_observations().to(venv.device)
    with torch.inference_mode():
        for _ in range(cfg.steps_per_iteration):
            actions = runner.alg.act(obs)
            obs, rewards, dones, extras = venv.step(actions)
            runner.alg.process_env_step(obs, rewards, dones, extras)
        runner.alg.compute_returns(obs)
    if torch_device == "cuda":
        torch.cuda.synchronize()
    start = time.perf_counter()
    runner.alg.update()
    if torch_device == "cuda":
        torch.cuda.synchronize()
    return time.perf_counter() - start


def main():
    p = argparse.ArgumentParser(prog="python -m benchmark.perf.env_phases")
    p.add_argument("--scene", default="one_iiwa")
    p.add_argument("--worlds", type=int, default=4096)
    p.add_argument("--device", default="cuda")
    p.add_argument("--bookkeeping", default="device", choices=("host", "device"))
    p.add_argument("--sampled", action="store_true", help="the sampled braking check instead of the certified one")
    p.add_argument("--steps", type=int, default=48)
    p.add_argument("--kernel-cache", type=Path, default=None)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    wp.config.quiet = True
    if args.kernel_cache is not None:
        wp.config.kernel_cache_dir = str(args.kernel_cache)
        wp.config.cuda_output = "cubin"
    r = run(args.scene, args.worlds, args.device, args.bookkeeping, not args.sampled, args.steps)
    print(f"{r['machine']}\n{args.scene} W={args.worlds} {args.bookkeeping} bookkeeping, "
          f"{'certified' if r['certified'] else 'sampled'} check: {r['seconds_per_step'] * 1e3:.2f} ms per step "
          f"({r['env_steps_per_s']:.3e} env steps/s without updates); one PPO update {r['ppo_update_s']:.3f} s")
    total = sum(r["ms_per_step"].values())
    for name, ms in sorted(r["ms_per_step"].items(), key=lambda kv: -kv[1]):
        print(f"  {name:<18} {ms:8.3f} ms  {ms / total:6.1%}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(r, indent=1, default=lambda x: float(np.asarray(x))) + "\n")


if __name__ == "__main__":
    main()
