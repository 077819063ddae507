"""Which robot links the moving obstacles hit in backup-task episodes (2 s from random states in motion, as
Table 4.7 A), per agent (`benchmark.backup_study.hits_by_link`). --aim-links re-aims the ball scene's throws
(scenes.obstacles.ball.EVADING_LINKS) for an experiment on the scene itself.

    python scripts/hits_by_link.py --scene ball --agent random
    python scripts/hits_by_link.py --scene ball --agent ppo:results/policies/ball-backup-s0/policy.pt
    python scripts/hits_by_link.py --scene ball --agent random --aim-links link_7
"""

from __future__ import annotations

import argparse

import warp as wp


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="ball")
    parser.add_argument("--agent", default="random")
    parser.add_argument("--worlds", type=int, default=250)
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--aim-links", default=None, help="ball only: comma-separated link name endings to aim at")
    args = parser.parse_args()
    wp.config.quiet = True
    if args.aim_links:
        if args.scene != "ball":
            parser.error("--aim-links: only the ball scene aims its throws")
        from scenes.obstacles import ball

        ball.EVADING_LINKS = tuple(x.strip() for x in args.aim_links.split(",") if x.strip())
    from benchmark.backup_study import hits_by_link

    r = hits_by_link(args.scene, args.agent, args.worlds, args.steps)
    print(f"{args.scene}, {args.agent}" + (f", aimed at {args.aim_links}" if args.aim_links else "") +
          f": {r['episodes']} episodes, {100 * r['collision_free']:.1f} % without a collision")
    for capsules, n in r["moving_hits"].items():
        print(f"  moving obstacle hits {capsules}: {n}")
    for kind, n in r["other_collisions"].items():
        print(f"  {kind} collisions: {n}")


if __name__ == "__main__":
    main()
