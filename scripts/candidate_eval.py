"""A committed Table 4.3 agent, or a candidate training run in its place, on the same episodes, before a candidate
replaces the committed agent:

    python scripts/candidate_eval.py committed [NAME]     # results/policies/NAME as committed
    python scripts/candidate_eval.py RUN_DIR [NAME]       # a finished training run, published as NAME

NAME: a Table 4.3 row's agent (default armar6-single-braking-s0). 300 episodes of 8 s on 300 worlds on the CPU, in
a scratch root, so that nothing under results/ changes. Used for
results/diagnostics/armar6_single_s17_recipe_check.txt."""

import shutil
import sys
import tempfile
from pathlib import Path

from benchmark import thesis

source = sys.argv[1]
name = sys.argv[2] if len(sys.argv) > 2 else "armar6-single-braking-s0"
rows = [row.name for row in thesis.TABLES["4.3"]]
if name not in rows:
    sys.exit(f"candidate_eval: {name!r} is not a Table 4.3 agent (one of: {', '.join(rows)})")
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
    for entry in thesis.evaluate("4.3", out=out, root=root, episodes=300, worlds=300):
        if entry["ours"]:
            row = entry["ours"]
            print(source, name, {k: row.get(k) for k in ("targets_per_second", "adjustment_rate", "episodes")})
