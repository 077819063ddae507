"""Behaviour is kept across refactors: `shieldbench run` rows (all metrics but timing and provenance) for a fixed
set of configurations and one seed equal the rows recorded in tests/data/golden_rows.json.

The file was recorded on main at c850bfa, before the layout change (issue "One layer per concept"). When results
are *meant* to change (a new judge, a new reward), regenerate it in the same commit and say why in its message:
`python tests/test_golden_rows.py --write`."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

from benchmark import runner

GOLDEN = Path(__file__).parent / "data" / "golden_rows.json"
SEED = 5
BASE = dict(episodes=6, worlds=3, episode_seconds=2.0)
SKIP = ("real_time_ratio", "version", "commit", "date", "config_hash", "input_files", "device", "benchmark_version")
# In the human scene distances (m) may differ by float32 rounding from CPU to CPU: its human is a torch network
# whose CPU kernels round differently on another processor (an AMD EPYC gave the moving obstacles' closest
# distances 1e-8 to 6e-8 m off the rows recorded on an Intel Xeon, everything else equal). A micrometre still
# catches any change of behaviour; every other scene and figure stays as strict as before.
HUMAN_DISTANCE_TOLERANCE = 1e-6


def row_of(config: dict) -> dict:
    cfg = runner.RunConfig.make(**(BASE | config))
    row = runner.run_row(cfg, seed=SEED)
    keep = {k: row[k] for k in runner.FIELDS if k not in SKIP}
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in keep.items()}


CASES = json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("case", CASES, ids=["-".join(str(v) for v in c["config"].values()) for c in CASES])
def test_rows_equal_the_recorded_ones(case):
    got = row_of(case["config"])
    want = case["row"]
    assert set(got) == set(want)
    for key, value in want.items():
        if isinstance(value, float) and key.startswith("closest") and case["config"]["scene"] == "human":
            assert got[key] == pytest.approx(value, rel=1e-6, abs=HUMAN_DISTANCE_TOLERANCE), key
        elif isinstance(value, float):
            assert got[key] == pytest.approx(value, rel=1e-6, abs=1e-9), key
        else:
            assert got[key] == value, key


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    GOLDEN.write_text(json.dumps([{"config": c["config"], "row": row_of(c["config"])} for c in CASES], indent=1))
    print(f"wrote {GOLDEN}")
