"""Where do the ball scenes' throws start, and does it matter for a random agent? `ball` starts a throw anywhere on
the throw sphere above the table top, `ball_level` in the band of heights of the thesis' reference code (scenes.toml
`throw_heights`). Per scene: the start heights of 2000 throws, and Table 4.7 A's share of 1000 random-agent
backup-task episodes without a collision (checked 6 times per step, and once per step at t + 1 as the thesis does):

    python scripts/ball_throw_heights.py --out results/diagnostics/ball_throw_heights.txt
    python scripts/ball_dodge.py --scene SCENE --agent random     # the first throw of each episode
"""

from __future__ import annotations

import argparse

import numpy as np

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs

SCENES = ("ball", "ball_level")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="also write the report to this file")
    args = parser.parse_args()
    report = Report("ball_throw_heights.py")
    import scenes
    from benchmark import backup_study

    for name in SCENES:
        scene = scenes.make(name, num_worlds=2000, fidelity="kinematic", seed=0)
        scene.moving.reset()
        z = scene.moving.start.numpy()[:, 2]
        report(f"{name}: 2000 throws start at z (m) 5 / 50 / 95 %: "
               f"{' / '.join(f'{x:.2f}' for x in np.quantile(z, [.05, .5, .95]))}")
    report("Table 4.7 A, random agent, 1000 backup-task episodes of 2 s without a collision, checked 6 times per "
           "step / once per step at t + 1 (thesis 48 %):")
    for name in SCENES:
        dense = backup_study.collision_free_share(name, "random", episodes=1000, worlds=500)
        once = backup_study.collision_free_share(name, "random", episodes=1000, worlds=500, judge_samples=1)
        report(f"  {name}: {100 * dense:.1f} % / {100 * once:.1f} %")
    report.save(args.out)


if __name__ == "__main__":
    main()
