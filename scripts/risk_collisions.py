"""Where a trained agent behind the risk shield collides (Table 5.1): in many worlds of reaching episodes (an ended
world starts afresh at once) it records, for every collision, who chose the decisions before it: the backup policy
(the shield adjusted: q_hat > q_Th, eq. 5.2) or the task agent (its action executed because the network rated it
safe, q_hat <= q_Th), and how the network rated the last executed task action. Collisions after task actions rated
safe are the estimator's misses; collisions while the backup acts are the backup's.

    python scripts/risk_collisions.py --agent ppo:results/policies/human-single-risk-B2b-6.5pct-continue-s0/policy.pt \
        --variant B2b --threshold 0.36370447278022766 --network results/risk/human-continue-state/network.pt \
        --backup results/policies/human-backup-continue-s0/policy.pt --out results/diagnostics/...txt
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs

LOOKBACK = 10  # decisions before a collision that are classified (1 s)


def risk_collisions(scene: str, agent: str, options: dict, worlds: int, seconds: float, seed: int,
                    print=print) -> None:
    from benchmark.agents import make_policy
    from benchmark.envs import make_env

    env = make_env(scene, task="reach", shield="risk", num_worlds=worlds, seed=seed, device="cpu",
                   shield_options=options, judge_samples=6)
    act = make_policy(agent, env, seed=seed + 1)
    env.keep_finished = False  # an ended world restarts at once; its next collision is counted too
    threshold = float(options["threshold"])
    adjusted_hist = np.zeros((worlds, LOOKBACK), bool)  # newest last
    risk_hist = np.full((worlds, LOOKBACK), np.nan)
    filled = np.zeros(worlds, int)  # decisions of the current episode in the history
    kinds = collections.Counter()
    last_by_backup, backup_share, last_task_risk = [], [], []
    decisions = adjusted = 0
    obs = env.observe()
    steps = int(round(seconds / env.dt))
    for _ in range(steps):
        obs, _, _, _, info = env.step(act(obs))
        adj = info["adjusted"].numpy().astype(bool)
        risk = info["shield_info"]["risk"].numpy().astype(float)
        decisions += worlds
        adjusted += int(adj.sum())
        adjusted_hist = np.roll(adjusted_hist, -1, axis=1)
        risk_hist = np.roll(risk_hist, -1, axis=1)
        adjusted_hist[:, -1], risk_hist[:, -1] = adj, risk
        filled = np.minimum(filled + 1, LOOKBACK)
        ended = info["episodes"]
        for k, w in enumerate(ended.world):
            collided = ended.collided[k]
            if collided.any():
                kinds[" + ".join(n for n, c in zip(("self", "static", "moving"), collided) if c)] += 1
                n = filled[w]
                a, r = adjusted_hist[w, -n:], risk_hist[w, -n:]
                last_by_backup.append(bool(a[-1]))
                backup_share.append(float(a.mean()))
                task = np.nonzero(~a)[0]
                last_task_risk.append(float(r[task[-1]]) if task.size else np.nan)
            filled[w] = 0
    collisions = len(last_by_backup)
    seconds_seen = decisions * env.dt
    print(f"{scene}, {agent}, risk shield {options}: {worlds} worlds x {seconds:g} s ({seconds_seen:.0f} s of robot "
          f"time), {collisions} collisions ({seconds_seen / max(collisions, 1):.1f} s per collision), adjustment "
          f"rate {adjusted / decisions:.3f}")
    print("collisions by kind: " + ", ".join(f"{k} {v}" for k, v in kinds.most_common()))
    if not collisions:
        return
    by_backup = np.array(last_by_backup)
    share = np.array(backup_share)
    rated = np.array(last_task_risk)
    print(f"the decision just before the collision was the backup's (q_hat > q_Th): {by_backup.sum()} of "
          f"{collisions} ({by_backup.mean():.2f}); the task agent's, rated safe: {(~by_backup).sum()}")
    print(f"share of backup decisions among the last {LOOKBACK} before a collision: mean {share.mean():.2f}, "
          f"none of them in {(share == 0).mean():.2f} of the collisions")
    ok = np.isfinite(rated)
    if ok.any():
        q = np.quantile(rated[ok], (0.1, 0.5, 0.9))
        print(f"q_hat of the last executed task action before a collision (q_Th {threshold:.4f}): 10 / 50 / 90 % "
              f"quantiles {q[0]:.4f} / {q[1]:.4f} / {q[2]:.4f}; below q_Th / 2 in "
              f"{(rated[ok] < threshold / 2).mean():.2f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="human", choices=("space", "ball", "human"))
    parser.add_argument("--agent", required=True, help="ppo:PATH of a task agent (or random)")
    parser.add_argument("--variant", default="A")
    parser.add_argument("--threshold", type=float, required=True)
    parser.add_argument("--network", default="", help="default: the scene's committed network of the variant")
    parser.add_argument("--backup", default="", help="default: results/policies/<scene>-backup-s0/policy.pt")
    parser.add_argument("--worlds", type=int, default=128)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="also append the report to this file (Warp's log stays out)")
    args = parser.parse_args()
    report = Report("risk_collisions.py")
    options = {"variant": args.variant, "threshold": args.threshold, "network": args.network, "policy": args.backup}
    risk_collisions(args.scene, args.agent, options, args.worlds, args.seconds, args.seed, print=report)
    report.save(args.out, append=True)


if __name__ == "__main__":
    main()
