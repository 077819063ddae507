"""How often the ball scene throws and how often a throw hits (Table 4.7 A: a random agent's collision-free 2-s
backup-task episodes, thesis 48 %): every world runs one episode of 2 s (20 decisions) behind the kinematic shield,
and the report gives the throws per episode (a new ball once the last has flown past, section 4.6), the flight
time, the share of episodes without a collision and the hits per throw; beside them what the thesis' 48 % would
need (48 % for a random agent, 91 % for the trained backup): fewer hits per throw at our throw rate, or fewer
throws at our hits per throw.

    python scripts/ball_throws.py --agent random --out results/diagnostics/ball_throws.txt
"""

from __future__ import annotations

import argparse

import numpy as np

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs


def throws(agent: str, worlds: int, seed: int, print=print) -> None:
    from benchmark.agents import make_policy
    from benchmark.envs import make_env

    env = make_env("ball", task="backup", shield="kinematic", num_worlds=worlds, seed=seed, device="cpu",
                   episode_seconds=2.0, judge_samples=6)
    act = make_policy(agent, env, seed=seed + 1)
    ball = env.scene.moving
    flights = [ball.flight.numpy().copy()]
    alive = np.ones(worlds, bool)  # in its first episode
    collided = np.zeros(worlds, bool)
    throws_seen = np.zeros(worlds)
    obs = env.observe()
    for _ in range(int(round(2.0 / env.dt))):
        before = ball.throw_counter.numpy().copy()
        obs, _, _, _, info = env.step(act(obs))
        after = ball.throw_counter.numpy()
        throws_seen[alive] += (after - before)[alive]
        ended = info["episodes"]
        for k, w in enumerate(ended.world):
            if alive[w]:
                alive[w] = False
                collided[w] = bool(ended.collided[k].any())
        flights.append(ball.flight.numpy().copy())
    # the throw under way at the start counts as one; the counter counts every throw drawn since (a throw drawn by
    # the reset of an ended world is not in its first episode: only worlds still in it are counted above)
    per_episode = 1 + throws_seen
    free = 1 - collided.mean()
    n = per_episode[~collided].mean()  # a whole episode's throws (a collided one stops counting at its collision)
    p_ours = collided.sum() / per_episode.sum()  # hits over the throws seen: the per-throw hazard, censoring kept
    # Table 4.7 A of the thesis: random agent 48 %, its trained backup 91 %
    ref, who = (0.48, "random agent") if agent == "random" else (0.91, "trained backup")
    p_thesis = 1 - ref ** (1 / n)
    print(f"ball, {agent}: {worlds} episodes of 2 s (backup task, random states in motion, seed {seed})")
    print(f"throws in an episode without a collision (the one under way at the start included): mean {n:.2f}, min "
          f"{per_episode[~collided].min():.0f}, max {per_episode[~collided].max():.0f}; planned flight time median "
          f"{np.median(np.concatenate(flights)):.2f} s")
    print(f"episodes without a collision: {free:.3f} (thesis Table 4.7 A, {who}: {ref})")
    print(f"hits per throw: {p_ours:.3f} ({collided.sum()} hits in {per_episode.sum():.0f} throws); the thesis' "
          f"{ref:.0%} at our {n:.2f} throws per episode would need {p_thesis:.3f}, or at our hits per throw "
          f"{np.log(ref) / np.log(1 - p_ours):.2f} throws per episode")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="random", help="random or ppo:PATH (e.g. a ball backup policy)")
    parser.add_argument("--worlds", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="also append the report to this file (Warp's log stays out)")
    args = parser.parse_args()
    report = Report("ball_throws.py")
    throws(args.agent, args.worlds, args.seed, print=report)
    report.save(args.out, append=True)


if __name__ == "__main__":
    main()
