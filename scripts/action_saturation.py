"""How often a trained policy's deterministic action sits at a corner of [-1, 1]: the share of action components with
|a| > 0.99 over backup-task episodes (2 s from random states in motion, each policy in its own scene and
observation). A policy whose Gaussian mean has drifted past +-1 outputs the same clipped corner for most samples
PPO draws, so the outcome tells it little about which way to move.

    python scripts/action_saturation.py --out results/diagnostics/action_saturation.txt \\
        results/policies/{space,ball,human}-backup-s0 results/policies/human-backup-continue-s0
"""

from __future__ import annotations

import argparse

import numpy as np

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs


def saturation(folder: str, worlds: int, seed: int) -> tuple[str, float, np.ndarray, float]:
    """(scene, share of components at a corner, per joint, mean a^2) over one 20-step episode per world."""
    from benchmark import backup_study
    from benchmark.agents import make_policy
    from benchmark.envs import make_env
    from benchmark.training import policy_file

    agent = f"ppo:{folder}/policy.pt"
    _, meta = policy_file.load(f"{folder}/policy.pt")
    scene = meta["env"]["scene"]
    env = make_env(scene, task="backup", shield="kinematic", num_worlds=worlds, seed=seed, device="cpu",
                   episode_seconds=2.0, judge_samples=1, **backup_study.observed_as(agent))
    policy = make_policy(agent, env, seed=seed + 1)
    obs, actions = env.observe(), []
    for _ in range(int(round(2.0 / env.dt))):
        a = policy(obs)
        actions.append(a.numpy().copy())
        obs, *_ = env.step(a)
    a = np.concatenate(actions)
    corner = np.abs(a) > 0.99
    return scene, float(corner.mean()), corner.mean(axis=0), float((a ** 2).mean())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", help="policy folders (results/policies/<name>)")
    parser.add_argument("--worlds", type=int, default=200)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--out", default=None, help="also append the report to this file (Warp's log stays out)")
    args = parser.parse_args()
    report = Report("action_saturation.py")
    report(f"share of action components with |a| > 0.99, {args.worlds} backup-task episodes of 20 steps (seed "
           f"{args.seed})")
    for folder in args.folders:
        scene, share, per_joint, square = saturation(folder.rstrip("/"), args.worlds, args.seed)
        report(f"  {folder} ({scene}): {100 * share:.1f} % at a corner (per joint "
               f"{' '.join(f'{100 * x:.0f}' for x in per_joint)} %), mean a^2 {square:.3f}")
    report.save(args.out, append=True)


if __name__ == "__main__":
    main()
