"""`shieldbench play`: an episode recorded headless through Newton's viewers (issue "training")."""

import json

import pytest
from typer.testing import CliRunner

from benchmark import play
from benchmark.cli import app


def test_play_records_every_judged_pose(tmp_path):
    out = tmp_path / "episode.json"
    result = play.play("two_iiwas", "braking", "bang_bang", "file", out, seconds=0.5, judge_samples=12)
    assert result.steps == 5 and result.frames == 5 * 12 and not result.collided
    assert 0 < result.closest["self"] < 1.0 and result.adjusted_steps >= 0
    recording = json.loads(out.read_text())["items"]
    assert len(recording["states"]["items"]) == result.frames


def test_play_usd_when_usd_core_is_installed(tmp_path):
    pytest.importorskip("pxr")
    out = tmp_path / "episode.usda"
    result = play.play("one_iiwa", "braking", "random", "usd", out, seconds=0.2, judge_samples=6)
    assert result.frames == 12 and out.stat().st_size > 0
    assert "def " in out.read_text()[:100000]  # a USD text layer with prims


def test_play_bad_input_is_a_clear_error(tmp_path):
    runner = CliRunner()
    for args, message in ((["--viewer", "file", "--out", str(tmp_path / "x.txt")], "FILE.json or FILE.bin"),
                          (["--viewer", "vr"], "unknown viewer 'vr'"),
                          (["--policy", "genius"], "unknown policy 'genius'")):
        result = runner.invoke(app, ["play", "--seconds", "0.1", *args])
        assert result.exit_code == 2 and message in result.output, result.output
