"""The benchmark runner: rows, resume, atomic writes, leaderboard, plots, bad input."""

import csv
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from benchmark import leaderboard, runner
from benchmark.cli import app


def _cfg(**kw):
    base = dict(scene="one_iiwa", shield="braking", policy="random", episodes=4, worlds=4, episode_seconds=1.0)
    return runner.RunConfig.make(**(base | kw))


def test_rows_are_reproducible_and_carry_provenance(tmp_path):
    a = runner.run_row(_cfg(), seed=3)
    b = runner.run_row(_cfg(), seed=3)
    for key in runner.METRICS:
        if key != "real_time_ratio":
            assert (a[key] == b[key]) or (np.isnan(a[key]) and np.isnan(b[key])), key
    assert a["episodes"] == 4 and a["collision_any"] == 0.0
    assert a["config_hash"] == _cfg().hash() != _cfg(shield="kinematic").hash()
    assert a["commit"] and a["version"] and a["date"] and a["device"] == "cpu"


def test_resume_skips_finished_rows_and_interruption_keeps_them(tmp_path, monkeypatch):
    cfg = _cfg()
    runner.run(cfg, [0], tmp_path)
    calls = []
    real = runner.run_row

    def failing(cfg, seed, progress=None):
        calls.append(seed)
        if seed == 2:
            raise KeyboardInterrupt  # interrupted in the middle of the run
        return real(cfg, seed, progress)

    monkeypatch.setattr(runner, "run_row", failing)
    with pytest.raises(KeyboardInterrupt):
        runner.run(cfg, [0, 1, 2], tmp_path)
    assert calls == [1, 2]  # seed 0 was skipped
    rows = runner.read_rows(tmp_path / "one_iiwa.csv")
    assert [r["seed"] for r in rows] == [0, 1]  # every finished row kept, nothing half-written
    assert not list(tmp_path.glob("*.tmp"))


def test_leaderboard_confidence_intervals(tmp_path):
    cfg = _cfg(shield="kinematic")
    runner.run(cfg, [0, 1, 2], tmp_path)
    table = leaderboard.aggregate(runner.load_all(tmp_path))
    assert len(table) == 1 and table[0]["seeds"] == 3 and table[0]["episodes"] == 12
    rows = runner.read_rows(tmp_path / "one_iiwa.csv")
    values = [r["collision_any"] for r in rows]
    assert table[0]["collision_any"] == pytest.approx(np.mean(values))
    from benchmark import plots

    (path,) = plots.plot_leaderboard(table, tmp_path / "plots")
    assert path.stat().st_size > 10_000


def test_malformed_csv_is_a_clear_error(tmp_path):
    path = tmp_path / "one_iiwa.csv"
    path.write_text("scene,shield\none_iiwa,braking\n")
    with pytest.raises(ValueError, match="not a shieldbench results file"):
        runner.read_rows(path)
    runner.run(_cfg(), [0], tmp_path / "ok")
    good = tmp_path / "ok" / "one_iiwa.csv"
    text = good.read_text().splitlines()
    text.append(text[-1].rsplit(",", 3)[0])  # a truncated line
    good.write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match=r"line 3: wrong number of fields"):
        runner.read_rows(good)
    result = CliRunner().invoke(app, ["leaderboard", "--out", str(tmp_path / "ok")])
    assert result.exit_code == 2 and "wrong number of fields" in result.output


def test_cli_run_and_unknown_names(tmp_path):
    result = CliRunner().invoke(app, ["run", "--scene", "one_iiwa", "--shield", "kinematic", "--policy",
                                      "scripted_reach", "--episodes", "2", "--seeds", "0", "--worlds", "2",
                                      "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    with (tmp_path / "one_iiwa.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 1
    assert "Leaderboard" in result.output
    result = CliRunner().invoke(app, ["run", "--shield", "teleport"])
    assert result.exit_code == 2 and "unknown shield 'teleport'" in result.output
    result = CliRunner().invoke(app, ["run", "--scene", "moon"])
    assert result.exit_code == 2 and "unknown scene 'moon'" in result.output


def test_cli_run_says_what_the_braking_shield_covers_on_actual_values(tmp_path):
    """Under dynamic fidelity the braking shield without its torque check covers the setpoints only: `run` says so
    before it runs, and not once the torque check is on (nor under kinematic fidelity)."""
    base = ["run", "--scene", "one_iiwa", "--shield", "braking", "--policy", "random", "--episodes", "1",
            "--seeds", "0", "--worlds", "1", "--episode-seconds", "0.2", "--out", str(tmp_path)]
    note = "a saturated drive can carry the actual robot past its safety distance"
    result = CliRunner().invoke(app, base + ["--fidelity", "dynamic"])
    assert result.exit_code == 0, result.output
    assert note in " ".join(result.output.split())
    checked = CliRunner().invoke(app, base + ["--fidelity", "dynamic", "--shield-option", "torque_check=true"])
    assert checked.exit_code == 0, checked.output
    assert note not in " ".join(checked.output.split())
    assert note not in " ".join(CliRunner().invoke(app, base).output.split())


def test_ab_worktrees_are_named_by_the_commit_they_hold(tmp_path):
    """`benchmark.perf.ab`: HEAD~1 today is another commit than HEAD~1 after the next commit, so a worktree is
    found again by its resolved hash, never by the name it was asked for."""
    import subprocess

    from benchmark.perf import ab

    root = Path(__file__).resolve().parents[1]
    sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                         check=True).stdout.strip()
    path = ab.worktree("HEAD", tmp_path)
    try:
        assert path.name == sha[:12]
        here = subprocess.run(["git", "-C", str(path), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
        assert here.strip() == sha and ab.worktree(sha, tmp_path) == path
    finally:
        subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force", str(path)], capture_output=True)


def test_ab_says_why_when_the_command_fails(tmp_path):
    """A failed run measures nothing: `benchmark.perf.ab` stops with the command's error instead of printing an
    empty comparison (a scene list given to --scene once produced an A/B with no rows and no error)."""
    import subprocess

    from benchmark.perf import ab

    root = Path(__file__).resolve().parents[1]
    try:
        with pytest.raises(SystemExit) as stop:
            ab.main(["--a", "HEAD", "--b", "HEAD", "--reps", "1", "--workdir", str(tmp_path), "--",
                     "perf", "braking", "--scene", "no_such_scene"])
        assert "failed at A" in str(stop.value) and "unknown scene 'no_such_scene'" in str(stop.value)
    finally:
        for tree in tmp_path.iterdir():
            if tree.is_dir():
                subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force", str(tree)],
                               capture_output=True)
