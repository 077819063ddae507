"""Which robot links the moving obstacles hit in backup-task episodes (2 s from random states in motion, as
Table 4.7 A), per agent: a diagnostic for the backup policies. A hit on a link that no joint motion moves far
(the iiwa's base links 0-1) cannot be evaded by any policy.

    python scripts/hits_by_link.py --scene ball --agent random
    python scripts/hits_by_link.py --scene ball --agent ppo:results/policies/ball-backup-s0/policy.pt
"""

from __future__ import annotations

import argparse
import collections

import numpy as np
import warp as wp


def hits_by_link(scene: str, agent: str, worlds: int = 250, steps: int = 60, seed: int = 5) -> dict:
    from benchmark.backup_study import _agent
    from benchmark.envs import make_env

    env = make_env(scene, task="backup", shield="kinematic", num_worlds=worlds, seed=seed, episode_seconds=2.0,
                   judge_samples=6)
    policy = _agent(agent, env, seed + 1)
    names, pairs = env.scene.capsules.names, env.scene.pairs.capsule_moving
    links, other = collections.Counter(), collections.Counter()
    episodes = free = 0
    obs = env.observe()
    env.keep_finished = False
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(policy(obs))
        d = info["distances"].numpy()
        for w in np.nonzero(terminated.numpy())[0]:
            moving = d["moving"][w]
            if moving.min() < 0 and len(pairs):
                links[names[pairs[d["moving_pair"][w][np.argmin(moving)], 0]]] += 1
            else:
                other["self" if d["self"][w].min() < 0 else "static or human"] += 1
        ended = info["episodes"]
        episodes += len(ended)
        free += int((~ended.collided.any(axis=1)).sum())
    return {"episodes": episodes, "collision_free": free / max(episodes, 1), "moving_hits": dict(links.most_common()),
            "other_collisions": dict(other)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="ball")
    parser.add_argument("--agent", default="random")
    parser.add_argument("--worlds", type=int, default=250)
    parser.add_argument("--steps", type=int, default=60)
    args = parser.parse_args()
    wp.config.quiet = True
    r = hits_by_link(args.scene, args.agent, args.worlds, args.steps)
    print(f"{args.scene}, {args.agent}: {r['episodes']} episodes, {100 * r['collision_free']:.1f} % without a collision")
    for link, n in r["moving_hits"].items():
        print(f"  moving obstacle hits {link}: {n}")
    for kind, n in r["other_collisions"].items():
        print(f"  {kind} collisions: {n}")


if __name__ == "__main__":
    main()
