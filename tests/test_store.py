"""The results store: concurrent writers lose and duplicate nothing, a seed counts once, rows of other benchmark
versions are kept apart, the file's mode is kept, every field is validated; the leaderboard's intervals of rates
stay inside [0, 1]."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from benchmark import leaderboard, runner
from benchmark.cli import app
from benchmark.version import BENCHMARK_VERSION

REPO = Path(__file__).resolve().parents[1]
TINY = dict(scene="one_iiwa", shield="none", policy="random", episodes=2, worlds=2, episode_seconds=0.5)
TINY_CLI = ["--scene", "one_iiwa", "--shield", "none", "--policy", "random", "--episodes", "2", "--worlds", "2",
            "--episode-seconds", "0.5"]


def _cfg(**kw):
    return runner.RunConfig.make(**(TINY | kw))


def snapshot(folder: Path) -> dict:
    """Every file under folder (hidden ones too): its bytes and mode."""
    return {p.relative_to(folder): (p.read_bytes(), p.stat().st_mode) for p in sorted(Path(folder).rglob("*"))
            if p.is_file()}


@pytest.fixture(scope="module")
def good_csv(tmp_path_factory) -> str:
    """The text of a valid results CSV: seeds 0 and 1 of the tiny configuration."""
    out = tmp_path_factory.mktemp("good")
    runner.run(_cfg(), [0, 1], out)
    return (out / "one_iiwa.csv").read_text()


# ----------------------------------------------------------------------------------------------------------------
# Concurrency
# ----------------------------------------------------------------------------------------------------------------

def _start(code: str, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait(procs) -> list[str]:
    """Each process's last line of output (Warp prints its own lines before)."""
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err[-3000:]
        outs.append(out.strip().splitlines()[-1])
    return outs


RUNNER_WORKER = """
    import json, os, sys, time
    from pathlib import Path
    from benchmark import runner
    out, go, seeds, resume = Path(sys.argv[1]), Path(sys.argv[2]), json.loads(sys.argv[3]), sys.argv[4] == "1"
    cfgs = [runner.RunConfig.make(scene="one_iiwa", shield=s, policy="random", episodes=2, worlds=2,
                                  episode_seconds=0.5) for s in ("none", "kinematic")]
    runner.run_row(cfgs[0], 99)  # imports and kernels loaded before the start
    while not go.exists():
        time.sleep(0.01)
    written = [len(runner.run(cfg, seeds, out, resume=resume)) for cfg in cfgs]
    print(json.dumps(written))
"""


def test_concurrent_runs_write_every_row_exactly_once(tmp_path):
    """Three `runner.run` processes on one out dir, overlapping seeds in different orders, two configurations
    each, one of them with resume off (it replaces): every (configuration, seed) exactly once, nothing lost."""
    go = tmp_path / "go"
    out = tmp_path / "out"
    seeds = list(range(8))
    orders = [seeds, seeds[::-1], seeds[4:] + seeds[:4]]
    procs = [_start(RUNNER_WORKER, out, go, json.dumps(order), int(i != 2)) for i, order in enumerate(orders)]
    time.sleep(1.5)  # all three past their imports
    go.touch()
    outs = _wait(procs)
    rows = runner.read_rows(out / "one_iiwa.csv")  # read_rows itself refuses a key twice
    keys = [runner.row_key(r) for r in rows]
    hashes = {_cfg(shield=s).hash() for s in ("none", "kinematic")}
    assert sorted(keys) == sorted((h, BENCHMARK_VERSION, s) for h in hashes for s in seeds)
    assert sum(sum(json.loads(o)) for o in outs) >= len(keys)
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


STORE_WORKER = """
    import json, sys, time
    from pathlib import Path
    from benchmark import runner
    path, go, row, seeds = Path(sys.argv[1]), Path(sys.argv[2]), json.loads(sys.argv[3]), json.loads(sys.argv[4])
    while not go.exists():
        time.sleep(0.005)
    print(sum(runner.write_row_atomically(path, row | {"seed": s}) for s in seeds))
"""


def test_concurrent_writers_lose_nothing(tmp_path):
    """Four processes writing 30 rows each into one file as fast as they can (10 seeds of each shared with the
    others): all 100 distinct keys end up in the file once, and each shared key is reported written once."""
    row = runner.run_row(_cfg(), 0)
    go, path = tmp_path / "go", tmp_path / "one_iiwa.csv"
    seeds = [list(range(20 * i + 10, 20 * i + 30)) + list(range(10)) for i in range(4)]
    procs = [_start(STORE_WORKER, path, go, json.dumps(row), json.dumps(s[::(-1) ** i])) for i, s in
             enumerate(seeds)]
    time.sleep(1.5)
    go.touch()
    written = [int(o) for o in _wait(procs)]
    rows = runner.read_rows(path)
    assert sorted(r["seed"] for r in rows) == list(range(90))[:10] + list(range(10, 90))
    assert sum(written) == 90 == len(rows)


def test_resume_checks_again_under_the_lock(tmp_path, monkeypatch):
    """A seed written by another process while this one ran it: this result is discarded, with a note."""
    cfg = _cfg()
    real = runner.run_row

    def meanwhile(cfg, seed, progress=None):
        row = real(cfg, seed, progress)
        if seed == 1:
            runner.write_row_atomically(tmp_path / "one_iiwa.csv", row)  # "another process" finishes first
        return row

    monkeypatch.setattr(runner, "run_row", meanwhile)
    notes = []
    written = runner.run(cfg, [0, 1, 2], tmp_path, on_note=notes.append)
    assert [r["seed"] for r in written] == [0, 2]
    assert len(notes) == 1 and "seed 1: already written by another run" in notes[0]
    assert sorted(r["seed"] for r in runner.read_rows(tmp_path / "one_iiwa.csv")) == [0, 1, 2]


# ----------------------------------------------------------------------------------------------------------------
# A seed counts once; versions
# ----------------------------------------------------------------------------------------------------------------

def test_seed_given_twice_is_refused(tmp_path):
    result = CliRunner().invoke(app, ["run", *TINY_CLI, "--seeds", "0,0", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "seed 0 given twice" in result.output
    with pytest.raises(ValueError, match="seed 0 given twice"):
        runner.run(_cfg(), [0, 0], tmp_path)
    assert snapshot(tmp_path) == {}


def test_no_resume_replaces_the_row(tmp_path):
    path = tmp_path / "one_iiwa.csv"
    runner.run(_cfg(), [0, 1], tmp_path)
    before = runner.read_rows(path)
    result = CliRunner().invoke(app, ["run", *TINY_CLI, "--seeds", "0", "--no-resume", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    after = runner.read_rows(path)
    assert [r["seed"] for r in after] == [0, 1]  # replaced in place, not appended
    assert json.dumps(after[1]) == json.dumps(before[1])  # (NaN-aware)
    assert after[0]["collision_any"] == before[0]["collision_any"]  # the same seed computes the same row
    result = CliRunner().invoke(app, ["run", *TINY_CLI, "--seeds", "0,1", "--out", str(tmp_path)])
    assert result.exit_code == 0 and len(runner.read_rows(path)) == 2  # resume: nothing added
    table = leaderboard.aggregate(runner.load_all(tmp_path))
    assert table[0]["seeds"] == 2 and table[0]["episodes"] == 4


def _with_version(text: str, version: int, lines=None) -> str:
    """The CSV text with the benchmark_version field of the given data lines (all) set to `version`."""
    rows = text.splitlines(keepends=True)
    col = runner.FIELDS.index("benchmark_version")
    for i in range(1, len(rows)):
        if lines is None or i in lines:
            fields = rows[i].rstrip("\r\n").split(",")
            fields[col] = str(version)
            rows[i] = ",".join(fields) + "\r\n"
    return "".join(rows)


def test_rows_of_other_versions_are_ignored_by_resume_and_left_out_of_the_leaderboard(tmp_path, good_csv):
    path = tmp_path / "one_iiwa.csv"
    other = BENCHMARK_VERSION + 1
    path.write_text(_with_version(good_csv, other), newline="")  # seeds 0 and 1, written by another version
    assert runner.load_all(tmp_path) == [] and runner.load_all(tmp_path).left_out == {other: 2}
    result = CliRunner().invoke(app, ["leaderboard", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "no results in" in result.output and f"2 of version {other}" in result.output
    written = runner.run(_cfg(), [0, 1, 2], tmp_path)  # resume does not skip rows of another version
    assert [r["seed"] for r in written] == [0, 1, 2]
    rows = runner.read_rows(path)
    assert sorted((r["benchmark_version"], r["seed"]) for r in rows) == [(BENCHMARK_VERSION, 0), (BENCHMARK_VERSION, 1),
                                                                         (BENCHMARK_VERSION, 2), (other, 0), (other, 1)]
    table = leaderboard.aggregate(runner.load_all(tmp_path))
    assert len(table) == 1 and table[0]["seeds"] == 3 and table.left_out == {other: 2}
    result = CliRunner().invoke(app, ["leaderboard", "--out", str(tmp_path), "--markdown", str(tmp_path / "l.md")])
    assert result.exit_code == 0, result.output
    assert f"left out 2 rows of other benchmark versions (2 of version {other})" in " ".join(result.output.split())
    assert "left out 2 rows" in (tmp_path / "l.md").read_text()
    # aggregate drops them too when handed rows of several versions
    assert leaderboard.aggregate(runner.read_rows(path)).left_out == {other: 2}


def test_old_csv_is_a_clear_message(tmp_path, good_csv):
    """A CSV of an older shieldbench (no benchmark_version column) is named, with what to do, not mixed in."""
    col = runner.FIELDS.index("benchmark_version")
    old = "".join(",".join(f for i, f in enumerate(line.rstrip("\r\n").split(",")) if i != col) + "\n"
                  for line in good_csv.splitlines())
    (tmp_path / "one_iiwa.csv").write_text(old)
    before = snapshot(tmp_path)
    for args in (["leaderboard"], ["plot"], ["run", *TINY_CLI, "--seeds", "0"]):
        result = CliRunner().invoke(app, [*args, "--out", str(tmp_path)])
        assert result.exit_code == 2, result.output
        assert "one_iiwa.csv: written by an older shieldbench (benchmark version 1) (columns differ): " \
               "regenerate" in " ".join(result.output.split())
    assert snapshot(tmp_path) == before


def test_duplicate_rows_in_a_file_are_refused(tmp_path, good_csv):
    lines = good_csv.splitlines(keepends=True)
    (tmp_path / "one_iiwa.csv").write_text("".join(lines + lines[1:2]), newline="")
    with pytest.raises(ValueError, match=rf"line 4: seed 0 of configuration \w+ \(benchmark version {BENCHMARK_VERSION}\) is "
                                         r"already on line 2"):
        runner.read_rows(tmp_path / "one_iiwa.csv")
    result = CliRunner().invoke(app, ["leaderboard", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "a seed counts once" in result.output


def test_aggregate_refuses_a_seed_twice(good_csv, tmp_path):
    (tmp_path / "one_iiwa.csv").write_text(good_csv, newline="")
    rows = runner.read_rows(tmp_path / "one_iiwa.csv")
    with pytest.raises(ValueError, match="seed 0 of configuration .* appears twice"):
        leaderboard.aggregate(rows + rows[:1])


# ----------------------------------------------------------------------------------------------------------------
# File mode
# ----------------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", [0o644, 0o640, 0o600])
def test_the_files_mode_is_kept(tmp_path, mode):
    runner.run(_cfg(), [0], tmp_path)
    path = tmp_path / "one_iiwa.csv"
    path.chmod(mode)
    runner.run(_cfg(), [1], tmp_path)
    runner.run(_cfg(), [1], tmp_path, resume=False)
    assert path.stat().st_mode & 0o777 == mode and len(runner.read_rows(path)) == 2


def test_a_new_file_gets_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        runner.run(_cfg(), [0], tmp_path)
    finally:
        os.umask(old)
    assert (tmp_path / "one_iiwa.csv").stat().st_mode & 0o777 == 0o640
    runner.run(_cfg(), [1], tmp_path / "b")
    assert (tmp_path / "b" / "one_iiwa.csv").stat().st_mode & 0o777 == 0o666 & ~old


def test_configurations_that_would_show_alike_name_their_config_hash(good_csv, tmp_path):
    """Two configurations of one scene, shield and policy (an older default's hash beside a rerun, say) would read
    as one configuration measured twice: each shows its config hash, and a line under the table says why."""
    rows = _rows_with(good_csv, tmp_path, config_hash=["aaaaaaaaaaaa", "bbbbbbbbbbbb"])
    table = leaderboard.aggregate(rows)
    assert len(table) == 2 and table.alike == 2
    text = leaderboard.markdown(table)
    assert r"\[config aaaaaaaaaaaa\]" in text and r"\[config bbbbbbbbbbbb\]" in text  # brackets escaped
    assert "2 configurations share scene, shield and policy but differ in a setting the table does not show" in text
    one = leaderboard.aggregate(_rows_with(good_csv, tmp_path, config_hash=["aaaaaaaaaaaa"] * 2))
    assert len(one) == 1 and one.alike == 0 and "[config" not in leaderboard.markdown(one)
    assert "share scene" not in leaderboard.markdown(one)


# ----------------------------------------------------------------------------------------------------------------
# Intervals
# ----------------------------------------------------------------------------------------------------------------

def _rows_with(good_csv: str, tmp_path: Path, **columns) -> list[dict]:
    """The two rows of good_csv with the given columns set (one value per row), read back through read_rows."""
    lines = good_csv.splitlines()
    out = [lines[0]]
    for i, line in enumerate(lines[1:]):
        fields = line.split(",")
        for name, values in columns.items():
            fields[runner.FIELDS.index(name)] = str(values[i])
        out.append(",".join(fields))
    path = tmp_path / "one_iiwa.csv"
    path.write_text("\n".join(out) + "\n")
    return runner.read_rows(path)


def test_rate_intervals_stay_inside_0_1_with_two_seeds(good_csv, tmp_path):
    """Two seeds at 100 % and 75 % collisions: the old t-interval printed "88% +- 159%"."""
    rows = _rows_with(good_csv, tmp_path, episodes=[4, 4], collision_any=[1.0, 0.75], adjustment_rate=[0.0, 0.01],
                      kinematic_violation_rate=[1.0, 1.0], targets_per_second=[0.1, 0.3])
    (e,) = leaderboard.aggregate(rows)
    assert e["collision_any"] == pytest.approx(7 / 8)
    for m in leaderboard.EVENT_RATES + leaderboard.DECISION_RATES:
        if e[m + "_ci"] is not None:
            low, high = e[m + "_ci"]
            assert 0.0 <= low <= e[m] <= high <= 1.0, m
    assert e["collision_any_interval"] == "Wilson 95 % over 8 episodes"
    assert e["adjustment_rate_interval"] == "Wilson 95 % over 8 episodes (per-episode rates)"
    assert e["kinematic_violation_rate_ci"][1] == 1.0
    assert e["targets_per_second_interval"] == "t 95 % over 2 seeds"
    low, high = e["targets_per_second_ci"]
    assert low < 0.2 < high
    text = leaderboard.markdown([e])
    assert "88% [53%, 98%]" in text and "159" not in text
    assert "Wilson score over the pooled episodes" in text and "t over seeds" in text


def test_wilson_bounds():
    for n in (1, 2, 5, 30, 1000):
        for k in range(0, n + 1, max(1, n // 7)):
            low, high = leaderboard.wilson(k, n)
            assert 0.0 <= low <= k / n <= high <= 1.0
    assert leaderboard.wilson(0, 10)[0] == 0.0 and leaderboard.wilson(10, 10)[1] == 1.0
    assert leaderboard.wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)  # the textbook value
    assert all(math.isnan(x) for x in leaderboard.wilson(0, 0))


def test_one_seed_has_no_t_interval(good_csv, tmp_path):
    rows = _rows_with(good_csv, tmp_path)[:1]
    (e,) = leaderboard.aggregate(rows)
    assert e["targets_per_second_ci"] is None and e["targets_per_second_interval"] == "n/a (1 seed)"
    assert e["collision_any_interval"] == "Wilson 95 % over 2 episodes"
    assert "(n/a: 1 seed)" in leaderboard.markdown([e])


# ----------------------------------------------------------------------------------------------------------------
# Validation of every field
# ----------------------------------------------------------------------------------------------------------------

BAD_FIELDS = [  # (field, value, what the message says)
    ("scene", "moon", "unknown scene"), ("task", "fly", "unknown task"), ("targets", "many", "unknown target mode"),
    ("shield", "teleport", "unknown shield"), ("policy", "psychic", "unknown policy"),
    ("fidelity", "high", "unknown fidelity"), ("judged_on", "actual", "does not go with fidelity"),
    ("seed", "-1", "integer >= 0"), ("seed", "1.5", "integer >= 0"), ("seed", " 1", "integer >= 0"),
    ("episodes", "-3", "integer >= 1"), ("episodes", "0", "integer >= 1"), ("judge_samples", "0", "integer >= 1"),
    ("benchmark_version", "0", "integer >= 1"),
    ("targets_per_second", "inf", "non-negative number"), ("targets_per_second", "-1", "non-negative number"),
    ("targets_per_second", "nan", "non-negative number"), ("targets_per_second_per_arm", "0.1;x", "';'-separated"),
    ("closest_distance", "inf", "finite distance"), ("closest_self", "-inf", "finite distance"),
    ("collision_any", "1.5", "rate in [0, 1]"), ("collision_self", "nan", "rate in [0, 1]"),
    ("collision_static", "-0.1", "rate in [0, 1]"), ("collision_moving", "1e9", "rate in [0, 1]"),
    ("adjustment_rate", "inf", "rate in [0, 1]"), ("kinematic_violation_rate", "2", "rate in [0, 1]"),
    ("torque_violation", "1.01", "rate in [0, 1] or nan"),
    ("time_until_collision", "-0.5", "non-negative number of seconds"),
    ("real_time_ratio", "inf", "non-negative number"), ("qp_infeasible", "-1", "non-negative integer or nan"),
    ("version", "", "package version"), ("commit", "[bold red]x[/]", "git commit"),
    ("device", "\x1b[31mcpu", "Warp device"), ("config_hash", "abc", "12 hex digits"),
    ("date", "yesterday", "date and time"), ("date", "2026-12-13T21:09", "date and time"),
]


@pytest.mark.parametrize("field, value, message", BAD_FIELDS, ids=[f"{f}={v!r}" for f, v, _ in BAD_FIELDS])
def test_every_field_is_validated(good_csv, tmp_path, field, value, message):
    lines = good_csv.splitlines()
    fields = lines[2].split(",")
    fields[runner.FIELDS.index(field)] = value
    path = tmp_path / "one_iiwa.csv"
    path.write_text("\n".join([*lines[:2], ",".join(fields)]) + "\n")
    with pytest.raises(ValueError) as err:
        runner.read_rows(path)
    text = str(err.value)
    assert text.startswith(f"{path}, line 3, field {field}: ") and message in text, text
    assert "\x1b" not in text


def _last_line_cut(b: bytes) -> bytes:
    return b.rstrip(b"\r\n")[:-4]


DAMAGE = {  # how a file is damaged -> what the message says
    "no line end (truncated last field)": (_last_line_cut, "the last line is cut short (no line end)"),
    "truncated last field": (lambda b: _last_line_cut(b) + b"\n", "line 3, field date"),
    "truncated line": (lambda b: b.rstrip(b"\r\n").rsplit(b",", 3)[0] + b"\n", "line 3: wrong number of fields"),
    "extra field": (lambda b: b.rstrip(b"\r\n") + b",extra\n", "line 3: wrong number of fields"),
    "unclosed quote": (lambda b: b.rstrip(b"\r\n") + b',"x\n', "not a valid CSV line"),
    "NUL byte": (lambda b: b.replace(b"one_iiwa,", b"one_iiwa\0,", 2), "not a text CSV"),
    "not UTF-8": (lambda b: b.replace(b"random", b"rand\xff\xfe", 1), "not a text CSV"),
    "binary garbage": (lambda b: bytes(range(256)) * 4, "not a text CSV"),
    "empty": (lambda b: b"", "empty file"),
    "other header": (lambda b: b"a,b\n1,2\n", "not a shieldbench results file"),
}


@pytest.mark.parametrize("damage, message", DAMAGE.values(), ids=DAMAGE.keys())
def test_damaged_files_are_refused(good_csv, tmp_path, damage, message):
    path = tmp_path / "one_iiwa.csv"
    path.write_bytes(damage(good_csv.encode()))
    with pytest.raises(ValueError) as err:
        runner.read_rows(path)
    assert str(err.value).startswith(str(path)) and message in str(err.value), str(err.value)


def test_an_invalid_row_is_never_written(tmp_path):
    row = runner.run_row(_cfg(), 0)
    for key, value in (("collision_any", 2.0), ("episodes", -1), ("closest_distance", math.inf)):
        with pytest.raises(ValueError, match=f"new row, field {key}"):
            runner.write_row_atomically(tmp_path / "one_iiwa.csv", row | {key: value})
    assert snapshot(tmp_path) == {}


# ----------------------------------------------------------------------------------------------------------------
# Input files: a row names the weights it was measured with; the leaderboard leaves out rows whose files changed
# ----------------------------------------------------------------------------------------------------------------

AGENT = REPO / "results" / "policies" / "one_iiwa-single-braking-s0" / "policy.pt"


@pytest.fixture(scope="module")
def agent_rows(tmp_path_factory):
    """A copy of a committed agent outside the repository and a results folder with a row of it and a row of the
    random agent."""
    root = tmp_path_factory.mktemp("agent")
    agent = root / "agent.pt"
    agent.write_bytes(AGENT.read_bytes())
    out = root / "out"
    runner.run(_cfg(policy=f"ppo:{agent}"), [0], out)
    runner.run(_cfg(), [0], out)
    return agent, out


def test_rows_record_their_input_files(agent_rows):
    import hashlib

    agent, out = agent_rows
    rows = {r["policy"]: r for r in runner.read_rows(out / "one_iiwa.csv")}
    assert rows["random"]["input_files"] == "-"
    digest = hashlib.sha1(agent.read_bytes()).hexdigest()
    assert rows[f"ppo:{agent}"]["input_files"] == f"policy={agent.resolve()}@{digest}"
    assert runner.parse_input_files(rows[f"ppo:{agent}"]["input_files"]) == {"policy": (str(agent.resolve()),
                                                                                          digest)}
    # a file inside the repository is stored relative to it (a clone elsewhere checks its own copy)
    assert runner.input_files_text({"policy": AGENT}) == \
        f"policy=results/policies/one_iiwa-single-braking-s0/policy.pt@{hashlib.sha1(AGENT.read_bytes()).hexdigest()}"
    assert runner.changed_input_files(runner.input_files_text({"policy": AGENT})) == []


def test_a_trained_anew_policy_leaves_its_old_rows_out_of_the_leaderboard(agent_rows, tmp_path):
    agent, out = agent_rows
    before = leaderboard.aggregate(runner.load_all(out))
    assert sorted(e["policy"] for e in before) == sorted(["random", f"ppo:{agent}"]) and not before.changed
    original = agent.read_bytes()
    try:
        agent.write_bytes(original + b"\0")  # other weights under the same name
        after = leaderboard.aggregate(runner.load_all(out))
        assert [e["policy"] for e in after] == ["random"] and after.changed == {"policy": 1}
        assert "left out 1 row measured with files that have changed since (1 by their policy file" in after.note
        md = leaderboard.markdown(after)
        assert "files that have changed since" in md and "agent.pt" not in md
        from rich.console import Console

        console = Console(width=200, record=True)
        console.print(leaderboard.rich_table(after, "t"))
        shown = console.export_text()
        assert "files that have changed since" in shown and "\\x0a" not in shown  # a line of its own, not escaped
        agent.unlink()  # gone: left out too
        assert leaderboard.aggregate(runner.load_all(out)).changed == {"policy": 1}
    finally:
        agent.write_bytes(original)
    assert len(leaderboard.aggregate(runner.load_all(out))) == 2


def test_files_without_the_input_files_column_read_as_unrecorded_and_are_upgraded(agent_rows, tmp_path,
                                                                                  monkeypatch):
    from benchmark import results_upgrade

    agent, out = agent_rows
    text = (out / "one_iiwa.csv").read_text()
    col = runner.FIELDS.index("input_files")
    old = "".join(",".join(f for i, f in enumerate(line.split(",")) if i != col) + "\n"
                  for line in text.splitlines())
    path = tmp_path / "one_iiwa.csv"
    path.write_text(old)
    rows = runner.read_rows(path)
    assert [r["input_files"] for r in rows] == [runner.UNRECORDED] * 2
    assert len(leaderboard.aggregate(rows)) == 2  # unrecorded rows stay on the leaderboard
    # the upgrade proves the trained agent's row by its config hash (the grid holds the tiny config's values)
    monkeypatch.setattr(results_upgrade, "WORLDS", (1, TINY["worlds"]))
    monkeypatch.setattr(results_upgrade, "EPISODE_SECONDS", (TINY["episode_seconds"],))
    broken = path.read_text().splitlines()
    fields = broken[1].split(",")  # the trained agent's row, under a hash no configuration has, as seed 1
    assert fields[runner.FIELDS_BEFORE_INPUT_FILES.index("policy")] == f"ppo:{agent}"
    fields[runner.FIELDS_BEFORE_INPUT_FILES.index("config_hash")] = "0123456789ab"
    fields[runner.FIELDS_BEFORE_INPUT_FILES.index("seed")] = "1"
    path.write_text("\n".join([*broken, ",".join(fields)]) + "\n")
    assert results_upgrade.main([str(path)]) == 0
    assert path.read_text().splitlines()[0] == ",".join(runner.FIELDS)
    got = [r["input_files"] for r in runner.read_rows(path)]
    want = [r["input_files"] for r in runner.read_rows(out / "one_iiwa.csv")]
    assert got == [*want, runner.UNRECORDED]


def test_a_bad_input_files_value_is_refused(good_csv, tmp_path):
    lines = good_csv.splitlines()
    for value in ("policy=a b@00", "policy=x.pt@" + "0" * 39, "unknown", "policy=x.pt"):
        fields = lines[1].split(",")
        fields[runner.FIELDS.index("input_files")] = value
        path = tmp_path / "one_iiwa.csv"
        path.write_text("\n".join([lines[0], ",".join(fields)]) + "\n")
        with pytest.raises(ValueError, match="field input_files: expected -, unrecorded or role=path@sha1"):
            runner.read_rows(path)


def test_the_upgrade_names_a_missing_or_foreign_file_and_writes_nothing(tmp_path, capsys):
    from benchmark import results_upgrade

    assert results_upgrade.main([str(tmp_path / "missing.csv")]) == 2
    assert "missing.csv: no such results file" in capsys.readouterr().err
    foreign = tmp_path / "sweep.csv"
    foreign.write_text("damping,influence\n0.5,0.2\n")
    assert results_upgrade.main([str(foreign)]) == 2
    assert "sweep.csv: not a shieldbench results file" in capsys.readouterr().err
    assert foreign.read_text() == "damping,influence\n0.5,0.2\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".sweep.csv.lock", "sweep.csv"]
