"""Where do the reach targets lie, and does it matter? Our targets are the tips of random collision-free poses over
the joints' whole range; the thesis' author's code (public repository translearn/safeMotions: a target is the tip
of a random collision-free pose too, accepted only where it lies in a Cartesian box, `target_point_cartesian_range`;
its ARMAR-6 agents use box 5: x in [-0.1, 0.8] m, y in [-0.9, 0.9] m, 0.3-1.45 m above the floor, the robot on the
floor at the origin). This script (1) counts how many of our targets lie in that box (for either facing of the
robot: x forward or x backward), and (2) evaluates a committed agent with simultaneous targets on the same episodes
with every target drawn inside the box (rejection sampling), beside the scene's own targets:

    python scripts/target_region_probe.py --out results/diagnostics/armar6_target_region.txt
"""

from __future__ import annotations

import argparse

import numpy as np

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs

FLOOR = -0.94  # our ARMAR-6 stands on the floor at z = -0.94 (scenes/scenes.toml)
BOX = np.array([[-0.1, 0.8], [-0.9, 0.9], [0.3 + FLOOR, 1.45 + FLOOR]])  # the reference's box 5, in our frame
# the reference's target boxes of its iiwa agents (target_point_cartesian_range_scene 0 / 1 / 2)
IIWA_BOXES = {"one_iiwa": [[-0.6, 0.6], [-0.8, 0.8], [0.1, 1.0]], "two_iiwas": [[-0.6, 0.6], [-0.3, 0.3], [0.1, 1.0]],
              "three_iiwas": [[-0.4, 0.4], [-0.4, 0.4], [0.1, 1.0]]}


def facing_box(facing: int) -> np.ndarray:
    """BOX for a robot facing +x (facing = 1) or, mirrored in x, -x (facing = -1)."""
    box = BOX.copy()
    if facing < 0:
        box[0] = -box[0][::-1]
    return box


def in_reference_box(points: np.ndarray, facing: int) -> np.ndarray:
    from scenes.catalog import in_box

    return in_box(points, facing_box(facing))


def evaluate(policy: str, targets: str, episodes: int, facing: int | None):
    """Target points/s, adjustment rate and collided share of `policy` on `episodes` episodes; with `facing`, every
    target drawn inside BOX (mirrored for facing = -1) through the scene's target box (scenes.toml `target_box`)."""
    import dataclasses

    from benchmark.agents import make_policy
    from benchmark.envs import make_env
    from benchmark.envs.episodes import FirstEpisodes

    env = make_env("armar6", task="reach", targets=targets, shield="braking", num_worlds=episodes, seed=0)
    if facing is not None:
        env.scene.spec = dataclasses.replace(env.scene.spec, target_box=tuple(map(tuple, facing_box(facing))))
        env.reset()  # the first targets from the box too
    act = make_policy(f"ppo:{policy}", env, seed=0)
    first = FirstEpisodes(episodes, episodes)
    obs = env.observe()
    while not first.done:
        obs, _, _, _, info = env.step(act(obs))
        first.add(info["episodes"])
    kept = first.episodes()
    return (float(np.mean([e.targets_per_second for e in kept])), float(np.mean([e.adjustment_rate for e in kept])),
            float(np.mean([any(e.collision.values()) for e in kept])))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", nargs="+", default=["single", "alternating", "simultaneous"],
                        choices=["single", "alternating", "simultaneous"],
                        help="the committed ARMAR-6 agents (results/policies/armar6-<targets>-braking-s0) to evaluate")
    parser.add_argument("--episodes", type=int, default=300, help="episodes of 8 s, one per world (default 300)")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    report = Report("target_region_probe.py")
    import scenes
    from scenes.catalog import in_box

    scene = scenes.make("armar6", num_worlds=1, fidelity="kinematic", seed=0)
    tips = scene.tip_positions(scene.sample_poses(count=4000, seed=3)).numpy()[:, 0]  # (N, arms, 3)
    report("ARMAR-6, 4000 targets as the scene draws them (tips of random collision-free poses), per arm:")
    for facing in (1, -1):
        report(f"  in the reference's box, robot facing {'+x' if facing > 0 else '-x'}: "
               f"{', '.join(f'{x:.3f}' for x in in_reference_box(tips, facing).mean(axis=0))}")
    step = np.linalg.norm(tips[1:] - tips[:-1], axis=-1).mean(axis=0)
    report(f"  mean distance between successive targets of an arm: {', '.join(f'{x:.2f} m' for x in step)}")
    for facing in (1, -1):
        inside = [tips[in_reference_box(tips[:, a], facing), a] for a in range(tips.shape[1])]
        report(f"  ... of those in the box (facing {'+x' if facing > 0 else '-x'}): "
               f"{', '.join(f'{np.linalg.norm(p[1:] - p[:-1], axis=-1).mean():.2f} m' for p in inside)}")
    for name, box in IIWA_BOXES.items():  # the reference's iiwa boxes (the table top at z = 0 there as here)
        iiwa = scenes.make(name, num_worlds=1, fidelity="kinematic", seed=0)
        at = iiwa.tip_positions(iiwa.sample_poses(count=3000, seed=3)).numpy()[:, 0]
        report(f"{name}, 3000 targets as the scene draws them: in the reference's box {box}: "
               f"{', '.join(f'{x:.3f}' for x in in_box(at, box).mean(axis=0))} per arm")
    for targets in args.targets:
        policy = f"results/policies/armar6-{targets}-braking-s0/policy.pt"
        report(f"{policy}, braking shield, {args.episodes} episodes of 8 s (seed 0):")
        for facing in (None, 1, -1):
            tps, adjusted, collided = evaluate(policy, targets, args.episodes, facing)
            where = "the scene's targets" if facing is None else \
                f"targets in the reference's box (facing {'+x' if facing > 0 else '-x'})"
            report(f"  {where}: {tps:.3f} target points/s, {100 * adjusted:.1f} % adjusted, "
                   f"{100 * collided:.1f} % of the episodes collided")
    report.save(args.out)


if __name__ == "__main__":
    main()
