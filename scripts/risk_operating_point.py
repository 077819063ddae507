"""Table 5.1's measures at an operating point of our own: a trained agent (and the random agent) behind the risk
shield of a stack (one of our own, benchmark.risk.study.STACKS, or a scene's committed one) at a given q_Th,
measured as `benchmark.risk.study.table_5_1` measures its rows (900 reaching episodes of 8 s over 300 worlds:
target points/s, adjustment rate, episodes with a collision; the time until a collision over one episode of up to
120 s in 64 worlds from starts where the backup is safe for 3 s). Table 5.1 keeps the thesis' operating points
(initial adjustment rates); this one takes q_Th itself (and any agent, e.g. one not yet published):

    python scripts/risk_operating_point.py --stack bounded --variant A --threshold 0.03 \
        --agent results/policies/human-single-risk-A-qth0.03-bounded-s0/policy.pt \
        --out results/diagnostics/human_bounded_operating_point.txt
"""

from __future__ import annotations

import argparse

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs


def main() -> None:
    from benchmark.backup_study import waiting_time
    from benchmark.risk import study

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    scenes = sorted({scene for scene, _ in study.THESIS_5_1})
    p.add_argument("--stack", required=True, choices=[st.label for st in study.STACKS] + scenes,
                   help="a stack of our own (benchmark.risk.study.STACKS) or a scene (its committed stack)")
    p.add_argument("--variant", default="A")
    p.add_argument("--threshold", type=float, required=True, help="q_Th")
    p.add_argument("--agent", required=True, help="the trained task policy (policy.pt)")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    stack = study.Stack(args.stack) if args.stack in scenes else study.stack_named(args.stack, args.variant)
    options = {"variant": args.variant, "threshold": args.threshold} | stack.options(args.variant)
    report = Report("risk_operating_point.py")
    report(f"# {stack.scene}, stack {stack.label or 'committed'} (on {stack.policy_file().parent.name}), "
           f"variant {args.variant}, q_Th {args.threshold:g}")
    for agent in ("random", f"ppo:{args.agent}"):
        e = study.evaluate_agent(stack.scene, agent, args.variant, args.threshold, options=stack.options(args.variant))
        w = waiting_time(stack.scene, agent, shield="risk", shield_options=options, task="reach", worlds=64,
                         seconds=120.0, safe_for=3.0, backup=stack.policy_file())
        report(f"{agent}: {e['targets_per_second']:.3f} target points/s, adjustment rate {e['adjustment_rate']:.3f}, "
               f"{e['collision_share']:.3f} of {e['episodes']} episodes collide; time until collision {w.text()}")
    report.save(args.out, append=True)


if __name__ == "__main__":
    main()
