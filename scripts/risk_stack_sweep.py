"""Figure 5.3's sweep for a risk stack of our own (benchmark.risk.study.STACKS): a random agent's time until a
collision against its adjustment rate behind the risk shield with that stack's network and backup policy, over
thresholds q_Th, from starts where that backup is safe for 3 s (as `benchmark.risk.study.figure_5_3`, which
sweeps the scenes' committed stacks into results/thesis/figure_5_3.json):

    python scripts/risk_stack_sweep.py --stack bounded --variant A --thresholds 0.9 0.5 0.15 0.03 0.003 \
        --out results/diagnostics/human_stack_sweep.txt
"""

from __future__ import annotations

import argparse

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs


def main() -> None:
    from benchmark.backup_study import waiting_time
    from benchmark.risk import study

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--stack", required=True, choices=[st.label for st in study.STACKS])
    p.add_argument("--variant", default="A")
    p.add_argument("--thresholds", type=float, nargs="+", default=list(study.THRESHOLDS))
    p.add_argument("--worlds", type=int, default=64)
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--out", default=None)
    args = p.parse_args()
    stack = study.stack_named(args.stack, args.variant)
    report = Report("risk_stack_sweep.py")
    report(f"# {stack.scene}, stack {stack.label} (on {stack.policy_file().parent.name}), variant {args.variant}, "
           f"random agent, {args.worlds} worlds x {args.seconds:g} s from starts where the backup is safe for 3 s")
    report("q_Th | adjustment rate | collisions | time until collision")
    for threshold in args.thresholds:
        w = waiting_time(stack.scene, "random", shield="risk",
                         shield_options={"variant": args.variant, "threshold": threshold} | stack.options(args.variant),
                         task="reach", worlds=args.worlds, seconds=args.seconds, safe_for=3.0,
                         backup=stack.policy_file())
        report(f"{threshold:g} | {w.adjustment_rate:.3f} | {w.collisions} | {w.text()}")
    report.save(args.out, append=True)


if __name__ == "__main__":
    main()
