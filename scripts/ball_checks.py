"""How many collision checks per decision step the thesis' Table 4.7 figures imply: a random agent's share of
collision-free backup-task episodes (Table 4.7 A) and, for the ball, its time until a collision (Table 4.7 B), judged
once per decision at t + 1 (the pose the action leads to, as section 4.6.1 describes the training) and at our
judge's 6 checks per step (benchmark.backup_study.JUDGE_SAMPLES). A fast obstacle (the ball: 0.6 m per step) can pass
a link between two checks unseen; the scenes' figures say which check rate the thesis' own figures were taken at.

    python scripts/ball_checks.py --out results/diagnostics/ball_checks.txt
"""

from __future__ import annotations

import argparse

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs


def checks(agent: str, scenes: list[str], wait_scenes: list[str], print=print) -> None:
    from benchmark import backup_study

    from benchmark.agents.ppo import policy_path

    own = policy_path(agent)  # a policy's safe starts are its own, as in Table 4.7 (None: the scene backup's)
    print(f"{agent}: Table 4.7 A, 1000 backup-task episodes of 2 s (each of 500 worlds' first 2, seed 0); B, one "
          f"episode of up to 60 s in each of 256 worlds from starts where {'it' if own else 'the scene backup'} "
          "is safe for 2 s")
    for scene in scenes:
        thesis = backup_study.THESIS_4_7[scene]
        ref_a, ref_b = (thesis[0], thesis[2]) if agent == "random" else (thesis[1], thesis[3])
        for samples in (1, backup_study.JUDGE_SAMPLES):
            a = backup_study.collision_free_share(scene, agent, judge_samples=samples)
            line = f"  {scene}, {samples} check(s) per decision: A {100 * a:.1f} % collision-free (thesis {ref_a} %)"
            if scene in wait_scenes:
                w = backup_study.waiting_time(scene, agent, task="backup", worlds=256, seconds=60.0, safe_for=2.0,
                                              judge_samples=samples, backup=own)
                line += f"; B {w.text()} until a collision ({w.collisions} in {w.seconds:.0f} s; thesis {ref_b} s)"
            print(line)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="random", help="random or ppo:PATH (a backup policy of the scenes)")
    parser.add_argument("--scenes", default="space,ball,human")
    parser.add_argument("--wait-scenes", default="ball", help="the scenes whose Table 4.7 B is measured too")
    parser.add_argument("--out", default=None, help="also append the report to this file (Warp's log stays out)")
    args = parser.parse_args()
    report = Report("ball_checks.py")
    checks(args.agent, args.scenes.split(","), args.wait_scenes.split(",") if args.wait_scenes else [],
           print=report)
    report.save(args.out, append=True)


if __name__ == "__main__":
    main()
