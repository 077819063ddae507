"""Why a backup policy collides in long runs (Table 4.7 B): it runs the committed backup policy of a scene for a
long episode in many worlds (an ended world starts afresh at once) and reports which pairs the collisions
involve (self, static or moving, with the scene capsules), the robots' joint speed after each step and the
moving obstacles' distance; for the
human scene also how close the human can come to each robot pose at all (random collision-free robot poses
against random human poses within its joint limits: a pose no human pose touches is a place to hide), with the
human where the scene stands it and, for comparison, farther off (--human-x).

    python scripts/backup_long_run.py --scene human --out results/diagnostics/human_backup_long_run.txt
"""

from __future__ import annotations

import argparse
import collections

import numpy as np
import warp as wp

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs


def long_run(scene: str, policy: str, worlds: int, seconds: float, seed: int, print=print) -> None:
    from benchmark.agents import make_policy
    from benchmark.envs import make_env

    env = make_env(scene, task="backup", shield="kinematic", num_worlds=worlds, seed=seed, device="cpu",
                   episode_seconds=seconds, judge_samples=6)
    act = make_policy(policy, env, seed=seed + 1)
    names, pairs = env.scene.capsules.names, env.scene.pairs
    env.keep_finished = False  # an ended world restarts at once; its next collision is counted too
    hits = collections.Counter()
    speed, moving_d = [], []
    obs = env.observe()
    steps = int(round(seconds / env.dt))
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(act(obs))
        d = info["distances"].numpy()
        speed.append(np.median(np.abs(env.state.qd.numpy()).max(axis=1)))  # after the step (and any restart)
        moving_d.append(np.median(d["moving"][:, -1]))
        for w in np.nonzero(terminated.numpy())[0]:
            for category in ("self", "static", "moving"):
                k = int(np.argmin(d[category][w]))
                if d[category][w, k] < 0:
                    pair = " / ".join(names[c] for c in pairs.pair_capsules(int(d[f"{category}_pair"][w, k])))
                    hits[f"{category}: {pair}"] += 1
    total = sum(hits.values())
    print(f"{scene}, {policy}: {worlds} worlds x {seconds:.0f} s, {total} collisions "
          f"({worlds * seconds / max(total, 1):.1f} s of robot time per collision)")
    for what, n in hits.most_common():
        print(f"  {n:5d}  {what}")
    print(f"median over worlds of the largest |joint velocity| (rad/s), first / last decision step: "
          f"{speed[0]:.2f} / {speed[-1]:.2f}; median over the run: {np.median(speed):.2f}")
    print(f"median distance to the moving obstacles (m), over the run: {np.median(moving_d):.3f}")


def human_reach(robot_poses: int, human_poses: int, seed: int, print=print, human_x: float | None = None) -> None:
    """How close the human comes to random robot poses; human_x: stand it there instead (an experiment on the
    scene, not the scene: its placement is replaced for this call only)."""
    import dataclasses
    import math

    import scenes.scene
    from benchmark.envs import make_env
    from scenes.kinematics import Placement

    catalog_spec = scenes.scene.scene_spec
    if human_x is not None:
        def moved(name):
            spec = catalog_spec(name)
            if name != "human":
                return spec
            z = spec.human.position[2]
            return dataclasses.replace(spec, human=Placement((human_x, 0.0, z), math.pi))
        scenes.scene.scene_spec = moved
        scenes.scene.geometry.cache_clear()
    try:
        _human_reach(make_env, robot_poses, human_poses, seed, print, human_x)
    finally:
        scenes.scene.scene_spec = catalog_spec
        scenes.scene.geometry.cache_clear()


def _human_reach(make_env, robot_poses, human_poses, seed, print, human_x) -> None:
    env = make_env("human", task="backup", shield="kinematic", num_worlds=robot_poses, seed=seed, device="cpu")
    scene = env.scene
    q = scene.sample_poses(count=robot_poses, seed=seed + 3).numpy()
    limits = scene.human.robot.limits
    rng = np.random.default_rng(seed)
    human_q = rng.uniform(limits.position_min, limits.position_max, size=(human_poses, len(limits.names)))
    poses = np.repeat(q[:, None, :], human_poses, axis=1).astype(np.float32)
    humans = np.repeat(human_q[None].astype(np.float32), robot_poses, axis=0)
    d = scene.distances(wp.array(poses, dtype=wp.float32), human_q=wp.array(humans, dtype=wp.float32)).numpy()
    closest = d["moving"].min(axis=1)  # per robot pose, the human's closest approach over all its poses
    where = "as the scene stands it" if human_x is None else f"stood at x = {human_x} m instead (an experiment)"
    print(f"human scene, the human {where}: {robot_poses} random collision-free robot poses against {human_poses} "
          "random human poses")
    for t in (0.0, 0.05, 0.1, 0.3, 0.6):
        print(f"  share of robot poses the human never comes closer to than {t:.2f} m: {(closest > t).mean():.3f}")
    print(f"  the farthest any robot pose stays from every human pose: {closest.max():.3f} m")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="human", choices=("space", "ball", "human"))
    parser.add_argument("--policy", default=None, help="default: ppo:results/policies/<scene>-backup-s0/policy.pt")
    parser.add_argument("--worlds", type=int, default=128)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--human-x", default="0.9,1.1", help="human scene: further x positions to stand the human at")
    parser.add_argument("--out", default=None, help="also write the report to this file (Warp's log stays out)")
    args = parser.parse_args()
    report = Report("backup_long_run.py")
    long_run(args.scene, args.policy or f"ppo:results/policies/{args.scene}-backup-s0/policy.pt", args.worlds,
             args.seconds, args.seed, print=report)
    if args.scene == "human":
        human_reach(500, 256, args.seed, print=report)
        for x in (float(v) for v in args.human_x.split(",") if v.strip()):
            human_reach(500, 256, args.seed, print=report, human_x=x)
    report.save(args.out)


if __name__ == "__main__":
    main()
