"""A Table 4.3 agent and a candidate run on the same episodes, before a candidate replaces a committed agent:

    python scripts/candidate_eval_armar6_single.py committed [NAME]     # results/policies/NAME as committed
    python scripts/candidate_eval_armar6_single.py RUN_DIR [NAME]       # a finished training run published as NAME

(NAME default armar6-single-braking-s0; 300 episodes of 8 s on 300 worlds, the CPU; each in a scratch root, so that
nothing under results/ changes). Used for results/diagnostics/armar6_single_s17_recipe_check.txt."""

import shutil
import sys
import tempfile
from pathlib import Path

from benchmark import thesis

source = sys.argv[1]
name = sys.argv[2] if len(sys.argv) > 2 else "armar6-single-braking-s0"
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
