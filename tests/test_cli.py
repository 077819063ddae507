"""The command line runs end to end on tiny settings and prints real figures."""

import re

from typer.testing import CliRunner

from benchmark.cli import app

runner = CliRunner()


def test_perf_kinematic_small(tmp_path):
    out = tmp_path / "perf.json"
    result = runner.invoke(app, ["perf", "kinematic", "--worlds", "1,8", "--seconds", "0.05", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "joint-bounds/s" in result.output and "klimits" in result.output
    import json

    data = json.loads(out.read_text())
    assert [r["worlds"] for r in data["rows"]] == [1, 8]
    assert all(r["joint_bounds_per_s"] > 0 for r in data["rows"])
    assert data["klimits"] > 0


def test_velocity_max_small():
    result = runner.invoke(app, ["velocity-max", "--trajectories", "4", "--seconds", "1", "--rates", "20"])
    assert result.exit_code == 0, result.output
    row = next(line for line in result.output.splitlines() if "20 Hz" in line)
    numbers = [float(x) for x in re.findall(r"\d+\.\d+", row)]
    mean_v = numbers[0]
    assert 0.3 < mean_v < 1.0
    assert "0.0%" in row  # no violations


def test_bad_options_are_reported():
    result = runner.invoke(app, ["perf", "kinematic", "--worlds", "0,-3"])
    assert result.exit_code != 0
    assert "positive integers" in result.output
    result = runner.invoke(app, ["perf", "kinematic", "--dtype", "float16"])
    assert result.exit_code != 0 and "float32 or float64" in result.output


def test_thesis_scenes_are_checked(tmp_path):
    result = runner.invoke(app, ["thesis", "--table", "4.7", "--scene", "moon", "--out", str(tmp_path)])
    assert result.exit_code != 0 and "'moon'" in result.output and "space, ball, human" in result.output
    result = runner.invoke(app, ["thesis", "--table", "4.3", "--scene", "ball", "--out", str(tmp_path)])
    assert result.exit_code != 0 and "only Tables 4.7, 4.8" in result.output
    assert not list(tmp_path.iterdir())  # nothing evaluated, nothing written


def test_render_and_record(tmp_path):
    result = runner.invoke(app, ["render", "--scene", "one_iiwa", "--out", str(tmp_path / "s.png"), "--poses", "2"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "s.png").stat().st_size > 20_000
    result = runner.invoke(app, ["record", "--scene", "one_iiwa", "--out", str(tmp_path / "e.gif"),
                                 "--seconds", "0.5"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "e.gif").read_bytes()[:3] == b"GIF"


def test_default_suite_writes_a_new_folder_and_deletes_nothing(tmp_path, monkeypatch):
    from benchmark.cli import run as run_module

    calls = []
    monkeypatch.setattr(run_module, "SUITE_DIR", tmp_path / "suite")
    real_run_cmd = run_module.run_cmd
    monkeypatch.setattr(run_module, "run_cmd", lambda **kw: calls.append(kw))
    (tmp_path / "suite").mkdir()
    mine = tmp_path / "suite" / "one_iiwa.csv"
    mine.write_text("not written by the suite\n")
    for _ in range(2):
        result = runner.invoke(app, [])
        assert result.exit_code == 0, result.output
    first, second = (c["out"] for c in calls)
    assert first != second and first.parent == second.parent == tmp_path / "suite"
    assert re.fullmatch(r"\d{8}T\d{6}Z(-\d+)?", first.name) and calls[0]["resume"]
    # every option of `run` is given (a typer default left out would arrive as an OptionInfo object)
    import inspect

    assert set(calls[0]) == set(inspect.signature(real_run_cmd).parameters)
    assert mine.read_text() == "not written by the suite\n"
    assert "new folder results/suite/<UTC date and time>/ (nothing is deleted)" in " ".join(
        runner.invoke(app, ["--help"]).output.split())


def test_perf_braking_certified_and_sampled_small():
    for check in ("certified", "sampled"):
        result = runner.invoke(app, ["perf", "braking", "--scene", "one_iiwa", "--worlds", "1", "--seconds", "0.05",
                                     "--no-peer", f"--{check}"])
        assert result.exit_code == 0, result.output
        assert f"{check} check" in result.output and "decisions/s" in result.output


def test_braking_stats_with_an_adversary_and_a_dense_judge():
    result = runner.invoke(app, ["braking-stats", "--scenes", "two_iiwas", "--episodes", "2", "--worlds", "2",
                                 "--policy", "bang_bang", "--judge-samples", "48", "--sampled"])
    assert result.exit_code == 0, result.output
    assert "bang_bang agent" in result.output and "48 points per step" in result.output
    assert "certified" in result.output and "sampled" in result.output
    result = runner.invoke(app, ["braking-stats", "--policy", "genius"])
    assert result.exit_code == 2 and "random or bang_bang" in result.output


def test_shield_options_are_rows_of_their_own(tmp_path):
    args = ["run", "--scene", "one_iiwa", "--shield", "braking", "--policy", "random", "--episodes", "1",
            "--worlds", "1", "--seeds", "0", "--episode-seconds", "0.2", "--out", str(tmp_path)]
    for extra in ([], ["--shield-option", "certified=false", "--shield-option", "checks_per_step=4"]):
        result = runner.invoke(app, args + extra)
        assert result.exit_code == 0, result.output
    from benchmark import runner as store

    rows = store.read_rows(tmp_path / "one_iiwa.csv")
    assert sorted(r["shield_config"] for r in rows) == ["checks_per_step=4;certified=false", "default"]
    assert len({r["config_hash"] for r in rows}) == 2
    assert "braking (checks_per_step=4, certified=false)" in " ".join(result.output.split())
    for bad, message in ((["--shield-option", "certified"], "expected NAME=VALUE"),
                         (["--shield-option", "wings=2"], "has no option wings"),
                         (["--shield-option", "certified=1=2"], "certified: expected True or False")):
        result = runner.invoke(app, args + bad)
        assert result.exit_code == 2 and message in result.output, result.output
