"""A trained Table 5.1 agent behind another stack's risk network (the same backup policy): does a network trained
on other data keep the same agent out of collisions longer? The agent's own network and the other stack's, each at
its q_Th for the agent's initial adjustment rate (results/thesis/risk_thresholds.json), judged as Table 5.1 judges
(`benchmark.risk.study.evaluate_agent`: 900 episodes of 8 s; `benchmark.backup_study.waiting_time`: the time until
a collision from starts where the backup is safe for 3 s, 64 worlds x 120 s).

    python scripts/risk_network_swap.py --agent human-single-risk-A-6.5pct-continue-s0 --variant A --rate 6.5 \
        --own continue --other agentdata --out results/diagnostics/human_risk_network_swap.txt
"""

from __future__ import annotations

import argparse
import json

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="human")
    parser.add_argument("--agent", required=True, help="a folder of results/policies/")
    parser.add_argument("--variant", required=True, help="A or B2b")
    parser.add_argument("--rate", type=float, required=True, help="the initial adjustment rate (%%) of its row")
    parser.add_argument("--own", default="", help="the label of the agent's own stack ('' the scene's committed)")
    parser.add_argument("--other", required=True, help="the label of the stack whose network it is put behind")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    report = Report("risk_network_swap.py")

    from benchmark.backup_study import waiting_time
    from benchmark.risk import study

    stacks = {st.label: st for st in study.STACKS} | {"": study.Stack(args.scene)}
    thresholds = json.loads((study.ROOT / "results" / "thesis" / "risk_thresholds.json").read_text())
    policy = study.POLICIES / args.agent / "policy.pt"
    # everything checked before the first (minutes-long) evaluation
    if not policy.is_file():
        raise SystemExit(f"no agent {policy} (a folder of results/policies/)")
    for label in (args.own, args.other):
        if label not in stacks:
            raise SystemExit(f"unknown stack {label!r}; valid: {', '.join(repr(k) for k in stacks)}")
        if stacks[label].policy_file() != stacks[args.own].policy_file():
            raise SystemExit(f"stack '{label}' stands on another backup policy than '{args.own}'")
        key = f"{stacks[label].key}/{args.variant}/{args.rate:g}"
        if key not in thresholds:
            raise SystemExit(f"no q_Th for {key} in results/thesis/risk_thresholds.json (shieldbench thesis "
                             "--table 5.1 calibrates every stack's)")
    report(f"{args.scene}: ppo:{policy.relative_to(study.ROOT)} (trained behind stack '{args.own}'), variant "
           f"{args.variant}, initial rate {args.rate:g} %")
    for label in (args.own, args.other):
        st = stacks[label]
        threshold = thresholds[f"{st.key}/{args.variant}/{args.rate:g}"]["threshold"]
        options = st.options(args.variant)
        e = study.evaluate_agent(args.scene, f"ppo:{policy}", args.variant, threshold, options=options)
        w = waiting_time(args.scene, f"ppo:{policy}", shield="risk",
                         shield_options={"variant": args.variant, "threshold": threshold} | options, task="reach",
                         worlds=64, seconds=120.0, safe_for=3.0, backup=st.policy_file())
        report(f"  behind stack '{label}' ({st.network_file(args.variant).relative_to(study.ROOT)}, q_Th "
               f"{threshold:.4f}): {e['targets_per_second']:.2f} target points/s, adjustment "
               f"{100 * e['adjustment_rate']:.1f} %, {100 * e['collision_share']:.1f} % of {e['episodes']} episodes "
               f"collide; {w.text()} until a collision ({w.collisions} in {w.seconds:.0f} s, {w.worlds} worlds)")
    report.save(args.out, append=True)


if __name__ == "__main__":
    main()
