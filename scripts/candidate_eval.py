"""A committed agent of Tables 4.3-4.5, or a candidate training run in its place, on the same episodes, before a
candidate replaces the committed agent:

    python scripts/candidate_eval.py committed [NAME]     # results/policies/NAME as committed
    python scripts/candidate_eval.py RUN_DIR [NAME]       # a finished training run, published as NAME

NAME: the agent of a row of Table 4.3, 4.4 or 4.5 (default armar6-single-braking-s0); an agent of several rows
(Table 4.4's unshielded agents are evaluated without and with the braking shield) prints each of its rows. 300
episodes of 8 s on 300 worlds on the CPU, in a scratch root, so that nothing under results/ changes. Used for
results/diagnostics/armar6_single_s17_recipe_check.txt and reach_shaping_gpu_s18.txt."""

import shutil
import sys
import tempfile
from pathlib import Path

from benchmark import thesis

source = sys.argv[1]
name = sys.argv[2] if len(sys.argv) > 2 else "armar6-single-braking-s0"
agents = {"4.3": [row.name for row in thesis.TABLES["4.3"]]} | {
    table: [row.agent for row in thesis.TABLES[table] if row.agent not in (None, "random")] for table in ("4.4", "4.5")}
tables = [table for table, names in agents.items() if name in names]
if not tables:
    sys.exit(f"candidate_eval: {name!r} is not an agent of Tables 4.3-4.5 (one of: "
             f"{', '.join(sorted({n for names in agents.values() for n in names}))})")
if source != "committed" and not (Path(source) / "policy.pt").is_file():
    sys.exit(f"candidate_eval: no policy.pt under {source} (a finished training run's folder, or 'committed')")
with tempfile.TemporaryDirectory() as scratch:
    root, out = Path(scratch) / "policies", Path(scratch) / "thesis"
    root.mkdir()
    out.mkdir()
    if source == "committed":
        shutil.copytree(thesis.POLICIES_DIR / name, root / name)
    else:
        thesis.publish(Path(source), root=root, name=name)
    for table in tables:
        for entry in thesis.evaluate(table, out=out, root=root, episodes=300, worlds=300):
            if entry["ours"] and getattr(entry["row"], "agent", name) == name:  # not Table 4.4's random row
                row, label = entry["ours"], getattr(entry["row"], "label", "")
                print(source, name, label, {k: row.get(k) for k in ("targets_per_second", "adjustment_rate",
                                                                     "collision_any", "episodes")})
