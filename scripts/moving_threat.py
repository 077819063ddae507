"""How often the moving obstacles hit, per second, in Table 4.8's short horizons, ours beside the thesis'.

At N = 0 the learned-backup shield checks only the candidate step and at N = 1 one backup step more, so a moving
obstacle that hits there could be dodged in at most one or two steps: these rows say more about how threatening
a scene's obstacles are than about the backup policy (which decides the long horizons). Each row of the committed
`results/thesis/table_4_8.json` (`shieldbench thesis --table 4.8`) gives the collisions, the observed time and the
collisions without a moving obstacle (Table 4.9); the thesis gives the time until a collision and the share
without a moving obstacle, so both split into collisions per second with and without a moving obstacle. Reads only
committed results (no simulation):

    python scripts/moving_threat.py --out results/diagnostics/moving_threat.txt
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs

HORIZONS = ("N=0", "N=1", "N=5")
THESIS_COLUMNS = {"N=0": 0, "N=1": 1, "N=5": 2}


def _backup_names(policies: Path) -> dict[str, str]:
    """sha1 of each committed policy file -> its directory's name (the table rows name their backup by sha1)."""
    return {hashlib.sha1(p.read_bytes()).hexdigest(): p.parent.name for p in sorted(policies.glob("*/policy.pt"))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--table", default="results/thesis/table_4_8.json")
    parser.add_argument("--policies", default="results/policies")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    report = Report("moving_threat.py")
    names = _backup_names(Path(args.policies))
    report("collisions per second with a moving obstacle / without one (static or self), ours vs thesis; "
           "ratio = ours / thesis of the moving ones; n = our collisions behind the figure")
    for row in json.loads(Path(args.table).read_text()):
        shas = row.get("how", {}).get("backups_sha1")
        backup = names.get(shas[0], f"sha1 {shas[0][:10]}, no committed policy file") if shas else "not recorded"
        samples = row.get("judge_samples")
        checks = {None: "", 1: ", checked at t + 1"}.get(samples, f", {samples} checks per step")
        report(f"{row['scene']}, {row['forecast']}{checks}, backup {backup}")
        for horizon in HORIZONS:
            ours = row[horizon]
            if not ours["seconds"]:
                continue
            static = ours["without_moving"] / ours["seconds"]
            moving = ours["collisions"] / ours["seconds"] - static
            k = THESIS_COLUMNS[horizon]
            time = float(str(row["thesis"][k]).lstrip(">"))
            share = row["thesis_4_9"][k] / 100.0
            t_moving, t_static = (1.0 - share) / time, share / time
            ratio = f"{moving / t_moving:.1f}x" if t_moving > 0 else "-"
            report(f"  {horizon}: ours {moving:.3f} / {static:.3f} per s (n = {ours['collisions']}), "
                   f"thesis {t_moving:.3f} / {t_static:.3f} per s, moving ratio {ratio}")
    report.save(args.out)


if __name__ == "__main__":
    main()
