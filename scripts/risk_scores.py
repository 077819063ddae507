"""Held-out scores of risk networks on datasets they were or were not trained on (`benchmark.risk.training.scores`
on each dataset's held-out chunks, `training.split`): e.g. how a network trained on random actions rates the
tuples of trained agents (`shieldbench risk data --agent`) beside a network trained on both.

    python scripts/risk_scores.py --scene human --network results/risk/human-continue-action/network.pt \
        --network results/risk/human-agentdata-action/network.pt --data runs/risk-data/human-continue-agent-A-6.5 \
        --out results/diagnostics/human_agentdata_scores.txt
"""

from __future__ import annotations

import argparse

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", required=True)
    parser.add_argument("--network", action="append", required=True, help="a network.pt (repeatable)")
    parser.add_argument("--data", action="append", required=True, help="a dataset folder (repeatable)")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    report = Report("risk_scores.py")

    from benchmark.risk import dataset, network, training
    from benchmark.risk.features import NETWORK_OF, VARIANTS, dataset_inputs
    from scenes import make

    limits = make(args.scene, num_worlds=1).limits
    for folder in args.data:
        data, meta = dataset.load(folder), dataset.read_meta(folder)
        _, held = training.split(meta, len(data["label"]))
        source = f"agent {meta['agent']} + noise {meta['agent_noise']}" if meta.get("agent") else "random actions"
        report(f"{folder} ({source}): {len(held)} held-out tuples, {100 * data['label'][held].mean():.1f} % q = 1")
        for path in args.network:
            model, header = network.load(path)
            for variant in VARIANTS:
                if NETWORK_OF[variant] != header["network"]:
                    continue
                s = training.scores(data["label"][held], network.predict(model,
                                                                         dataset_inputs(variant, data, limits)[held]))
                report(f"  {path} {variant}: AUC {s['auc']:.3f}, at 0.5 recall {s['recall']:.3f} precision "
                       f"{s['precision']:.3f}")
    report.save(args.out)


if __name__ == "__main__":
    main()
