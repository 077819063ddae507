"""Can the ball scene's first throw be dodged at all? (Table 4.7 A: 2-s backup-task episodes from random states in
motion; the thesis' trained backup keeps 91 % free of collisions.) Every world's episode starts with a throw that
lands within about 0.4 s; this diagnostic counts, per world, whether some of K open-loop action sequences (constant
corners of [-1, 1]^J, the hardest pushes the mapping allows, and zero) gets through that first throw without a
collision, from the very state and ball the episode starts with (copied into K twins), beside the share a given
agent (the committed backup) and a random agent get through. An open-loop sequence that gets through is a lower
bound of what a backup policy could do there.

    python scripts/ball_dodge.py --worlds 500 --sequences 64 --out results/diagnostics/ball_dodge.txt
"""

from __future__ import annotations

import argparse

import numpy as np

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs

EPISODE = dict(task="backup", shield="kinematic", device="cpu", episode_seconds=2.0, judge_samples=6)


def first_throw_ends(ball) -> np.ndarray:
    """When the first throw counts as missed (its planned hit time plus the scene's margin), s."""
    from scenes.obstacles.ball import MISS_MARGIN_TIME

    return ball.flight.numpy() + MISS_MARGIN_TIME


def through_first_throw(env, act, ends: np.ndarray) -> np.ndarray:
    """Per world: no collision before the first throw ended, `act(obs)` choosing the actions."""
    worlds = env.num_worlds
    hit = np.zeros(worlds, bool)
    alive = np.ones(worlds, bool)
    obs = env.observe()
    for k in range(int(np.ceil(ends.max() / env.dt)) + 1):
        obs, _, _, _, info = env.step(act(obs))
        e = info["episodes"]
        for j, w in enumerate(e.world):
            if alive[w]:
                alive[w] = False
                hit[w] = bool(e.collided[j].any()) and k * env.dt <= ends[w]
    return ~hit


def twins(env, k: int, seed: int):
    """An environment of W*K worlds, world w*K+i a copy of `env`'s world w: its setpoints and its ball."""
    import warp as wp

    from benchmark.envs import make_env

    big = make_env(env.scene.name, num_worlds=env.num_worlds * k, seed=seed + 1, **EPISODE)
    for name in ("q", "qd", "qdd"):
        getattr(big.state, name).assign(np.repeat(getattr(env.state, name).numpy(), k, axis=0))
    src, dst = env.scene.moving, big.scene.moving
    for name in ("start", "velocity", "aim", "flight", "time", "need"):
        getattr(dst, name).assign(np.repeat(getattr(src, name).numpy(), k, axis=0))
    big.scene.reset_robots(big.state.q)
    big.shield.reset(big.state.q, big.state.qd, big.state.qdd, worlds=np.arange(big.num_worlds))
    wp.synchronize()
    return big


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="ball", help="a ball scene (ball, or ball_level: throws from a band of "
                        "heights)")
    parser.add_argument("--worlds", type=int, default=500)
    parser.add_argument("--sequences", type=int, default=64, help="open-loop action sequences per world (K)")
    parser.add_argument("--agent", action="append", default=None,
                        help="the agents compared (repeatable; default the committed ball backup)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="also write the report to this file")
    args = parser.parse_args()
    report = Report("ball_dodge.py")

    import warp as wp

    from benchmark.agents import make_policy
    from benchmark.backup_study import observed_as
    from benchmark.envs import make_env

    w, k = args.worlds, args.sequences
    runs = {}
    for name in (args.agent or ["ppo:results/policies/ball-backup-s0/policy.pt"]) + ["random"]:
        # each agent observes as it was trained (the same starts and throws whatever it observes)
        env = make_env(args.scene, num_worlds=w, seed=args.seed, **EPISODE, **observed_as(name))
        ends = first_throw_ends(env.scene.moving)
        runs[name] = through_first_throw(env, make_policy(name, env, seed=args.seed + 1), ends)
    env = make_env(args.scene, num_worlds=w, seed=args.seed, **EPISODE)
    ends = first_throw_ends(env.scene.moving)
    big = twins(env, k, args.seed)
    rng = np.random.default_rng(args.seed + 2)
    actions = rng.choice([-1.0, 1.0], size=(w, k, big.num_actions))
    actions[:, 0] = 0.0
    fixed = wp.array(actions.reshape(w * k, -1).astype(np.float32), device=big.device)
    free = through_first_throw(big, lambda obs: fixed, np.repeat(ends, k)).reshape(w, k)
    # the twins are exact copies: the zero action in the original worlds gives what their first twins got
    alone = make_env(args.scene, num_worlds=w, seed=args.seed, **EPISODE)
    zero = wp.zeros((w, alone.num_actions), dtype=wp.float32, device=alone.device)
    assert (through_first_throw(alone, lambda obs: zero, ends) == free[:, 0]).all(), "twins differ from originals"
    flight = env.scene.moving.flight.numpy()
    report(f"{args.scene}, {w} backup-task episodes (seed {args.seed}), the first throw (planned flight median "
           f"{np.median(flight):.2f} s, missed {np.median(ends - flight):.1f} s after its planned hit)")
    for name, ok in runs.items():
        report(f"  {name}: {ok.mean():.3f} of the worlds get through it without a collision")
    report(f"  some of {k} constant corner actions (zero among them): {free.any(axis=1).mean():.3f}; "
           f"zero action alone {free[:, 0].mean():.3f}; a corner on average {free[:, 1:].mean():.3f}")
    report.save(args.out)


if __name__ == "__main__":
    main()
