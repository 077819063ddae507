"""The GPU job lists (scripts/gpu_jobs/*.txt, run by scripts/gpu_train_jobs.sh): device time is scarce, so what a
list asks for is checked here, on the CPU, before it travels."""

import json
import re
from pathlib import Path

import pytest

from benchmark.risk import study
from benchmark.training import jobs
from benchmark.training.__main__ import build_parser

ROOT = Path(__file__).resolve().parents[1]
JOB_LISTS = sorted((ROOT / "scripts" / "gpu_jobs").glob("*.txt"))
THRESHOLDS = json.loads((ROOT / "results" / "thesis" / "risk_thresholds.json").read_text())


@pytest.mark.parametrize("path", JOB_LISTS, ids=lambda p: p.name)
def test_every_job_parses_and_risk_jobs_use_the_calibrated_threshold(path):
    listed = jobs.read(path)
    assert listed and len({name for name, _ in listed}) == len(listed), "run names must be unique"
    for name, words in listed:
        args = build_parser().parse_args([*words, "--out", f"runs/gpu/{name}"])
        assert f"-s{args.seed}" in name, f"{name}: the run name states another seed than --seed {args.seed}"
        options = dict(o.split("=", 1) for o in args.shield_option)
        row = re.search(r"-([\d.]+)pct-(?:([a-z]+)-)?s\d", name)  # agent_name: ...-<rate>pct-[<stack label>-]s<seed>
        if args.shield == "risk" and row:  # a Table 5.1 row: q_Th calibrated for its stack, variant and rate
            rate, label = row.groups()
            key = f"{args.scene}+{label}" if label else args.scene
            entry = THRESHOLDS[f"{key}/{options['variant']}/{rate}"]
            assert float(options["threshold"]) == pytest.approx(entry["threshold"]), name
            # a stack of our own (committed, or stack_named refuses): its own network and backup policy, as Table
            # 5.1 evaluates the row
            stack = study.stack_named(label, options["variant"]) if label else study.Stack(args.scene)
            for option, path in stack.options(options["variant"]).items():
                assert (ROOT / options.get(option, "")).resolve() == Path(path).resolve(), f"{name}: {option}"


def test_a_line_without_training_arguments_is_refused(tmp_path):
    bad = tmp_path / "jobs.txt"
    bad.write_text("# a comment\nok-run --scene one_iiwa\nforgot-the-arguments\n")
    with pytest.raises(ValueError, match=r"jobs.txt:3: expected a run name and then training arguments"):
        jobs.read(bad)
    bad.write_text("# only a comment\nrun --scene ball --shield-option 'variant=A'  # trailing comment\n")
    assert jobs.read(bad) == [("run", ["--scene", "ball", "--shield-option", "variant=A"])]
    assert jobs.read(bad, only=["run"]) == jobs.read(bad)
    with pytest.raises(ValueError, match="no job named typo"):
        jobs.read(bad, only=["typo"])


@pytest.mark.parametrize("args, message", [
    (["committed", "no-such-agent"], "not an agent of Tables 4.3-4.5"),
    (["runs/no-such-run", "armar6-single-braking-s0"], "no policy.pt under runs/no-such-run"),
])
def test_candidate_eval_refuses_an_unknown_agent_or_a_run_without_a_policy(args, message):
    """scripts/candidate_eval.py (the 300-episode comparison before a GPU run replaces a committed agent): a wrong
    name or an unfinished run is one clear line and exit code 1, before anything is evaluated."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "candidate_eval.py"), *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and message in done.stderr, done.stderr
    assert "Traceback" not in done.stderr
