"""Bad input, through the command line and the Python API: one clear message (CLI: one line "error: ...", exit
code 2), and no file changed; text from a CSV is never printed unescaped."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from rich.console import Console
from typer.testing import CliRunner

from benchmark import leaderboard, runner
from benchmark.cli import app, common

TINY = dict(scene="one_iiwa", shield="none", policy="random", episodes=2, worlds=2, episode_seconds=0.5)
RUN = {"--scene": "one_iiwa", "--shield": "none", "--policy": "random", "--episodes": "2", "--worlds": "2",
       "--seeds": "0", "--episode-seconds": "0.5"}


def snapshot(folder: Path) -> dict:
    """Every file under folder (hidden ones too): its bytes and mode."""
    return {p.relative_to(folder): (p.read_bytes(), p.stat().st_mode) for p in sorted(Path(folder).rglob("*"))
            if p.is_file()}


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A results folder with one valid CSV (seeds 0 and 1 of the tiny configuration)."""
    out = tmp_path_factory.mktemp("good")
    runner.run(runner.RunConfig.make(**TINY), [0, 1], out)
    return out


@pytest.fixture
def out(tmp_path, good) -> Path:
    """A copy of `good` to run against (each case gets its own)."""
    folder = tmp_path / "out"
    shutil.copytree(good, folder)
    return folder


def _invoke(args: list[str], folder: Path, message: str, exit_code: int = 2) -> str:
    before = snapshot(folder)
    result = CliRunner().invoke(app, args)
    text = " ".join(result.output.split())  # (Rich boxes wrap lines)
    assert result.exit_code == exit_code, result.output
    assert message in text, result.output
    assert "Traceback" not in result.output
    if exit_code == 2 and "Usage:" not in result.output:
        errors = [line for line in result.output.splitlines() if line.startswith("error: ")]
        assert len(errors) == 1, result.output  # one line saying what is wrong
    assert snapshot(folder) == before  # nothing written, nothing changed
    return result.output


# ----------------------------------------------------------------------------------------------------------------
# The command line
# ----------------------------------------------------------------------------------------------------------------

RUN_CASES = {  # option -> value, what the message says
    "seeds abc": ("--seeds", "abc", "--seeds: 'abc' is not a non-negative integer"),
    "seeds 1.5": ("--seeds", "1.5", "--seeds: '1.5' is not a non-negative integer"),
    "seeds -1": ("--seeds", "-1", "--seeds: '-1' is not a non-negative integer"),
    "seeds empty": ("--seeds", "", "--seeds: no seed given"),
    "seeds comma": ("--seeds", ",", "--seeds: no seed given"),
    "seeds 0,0": ("--seeds", "0,0", "seed 0 given twice"),
    "scene empty": ("--scene", "", "--scene: no scene given"),
    "scene unknown": ("--scene", "moon", "unknown scene 'moon'"),
    "shield empty": ("--shield", "", "--shield: no shield given"),
    "shield unknown": ("--shield", "teleport", "unknown shield 'teleport'"),
    "shield twice": ("--shield", "none,none", "shield 'none' given twice"),
    "policy empty": ("--policy", ",", "--policy: no policy given"),
    "task": ("--task", "fly", "unknown task 'fly'; valid tasks: reach, velocity"),
    "targets": ("--targets", "many", "unknown targets 'many'; valid target modes"),
    "fidelity": ("--fidelity", "high", "unknown fidelity 'high'; valid fidelities: kinematic, dynamic"),
    "device cuda:7": ("--device", "cuda:7", "--device: unknown or unavailable Warp device 'cuda:7'"),
    "device gpu": ("--device", "gpu", "--device: unknown or unavailable Warp device 'gpu'"),
    "episode seconds 0": ("--episode-seconds", "0", "episode_seconds must be a positive number of seconds"),
    "episode seconds inf": ("--episode-seconds", "inf", "episode_seconds must be a positive number of seconds"),
    "judge samples 0": ("--judge-samples", "0", "judge_samples must be a positive integer"),
    "episodes 0": ("--episodes", "0", "Invalid value for '--episodes'"),
    "worlds -1": ("--worlds", "-1", "Invalid value for '--worlds'"),
}


@pytest.mark.parametrize("option, value, message", RUN_CASES.values(), ids=RUN_CASES.keys())
def test_run_refuses_bad_options(out, option, value, message):
    args = RUN | {option: value, "--out": str(out)}
    _invoke(["run", *[x for kv in args.items() for x in kv]], out, message)


def _run_args(folder) -> list[str]:
    return ["run", *[x for kv in (RUN | {"--out": str(folder)}).items() for x in kv]]


def test_out_is_a_file(out):
    _invoke(_run_args(out / "one_iiwa.csv"), out, "one_iiwa.csv: not a directory")
    _invoke(_run_args(out / "one_iiwa.csv" / "sub"), out, "cannot be created")


def test_out_is_read_only(out, monkeypatch):
    if os.geteuid() == 0:  # root may write anywhere: judge by the mode bits, as for any other user
        monkeypatch.setattr(common.os, "access", lambda p, mode: not (mode & os.W_OK) or bool(os.stat(p).st_mode
                                                                                              & 0o200))
    out.chmod(0o555)
    try:
        _invoke(_run_args(out), out, "directory not writable")
        _invoke(_run_args(out / "new"), out, "is not writable")
        _invoke(["plot", "--out", str(out)], out, "plots: cannot be created")
    finally:
        out.chmod(0o755)


BAD_FILES = {  # bytes of OUT/one_iiwa.csv -> what the message says (after the file's name)
    "malformed": (lambda b: b.rstrip(b"\r\n").rsplit(b",", 3)[0] + b"\n", "one_iiwa.csv, line 3: wrong number"),
    "inf metric": (lambda b: b.replace(b",0.0,", b",inf,", 1), "one_iiwa.csv, line 2, field"),
    "binary garbage": (lambda b: bytes(range(256)) * 8, "one_iiwa.csv: not a text CSV"),
    "NUL": (lambda b: b[:100] + b"\0" + b[100:], "one_iiwa.csv: not a text CSV"),
    "truncated": (lambda b: b[:-7], "one_iiwa.csv: the last line is cut short"),
    "not ours": (lambda b: b"scene,shield\none_iiwa,braking\n", "one_iiwa.csv: not a shieldbench results file"),
}


@pytest.mark.parametrize("command", ["run", "leaderboard", "plot"])
@pytest.mark.parametrize("damage, message", BAD_FILES.values(), ids=BAD_FILES.keys())
def test_a_bad_csv_is_named(out, command, damage, message):
    path = out / "one_iiwa.csv"
    path.write_bytes(damage(path.read_bytes()))
    args = _run_args(out) if command == "run" else [command, "--out", str(out)]
    _invoke(args, out, message)


@pytest.mark.parametrize("command", ["plot", "leaderboard"])
def test_no_results(tmp_path, command):
    _invoke([command, "--out", str(tmp_path / "missing")], tmp_path, "no results in")
    (tmp_path / "empty").mkdir()
    _invoke([command, "--out", str(tmp_path / "empty")], tmp_path, "no results in")
    assert not (tmp_path / "missing").exists() and not list((tmp_path / "empty").iterdir())


def test_leaderboard_bad_scene_and_markdown(out):
    _invoke(["leaderboard", "--out", str(out), "--scene", "moon"], out, "unknown scene 'moon'")
    _invoke(["leaderboard", "--out", str(out), "--markdown", str(out / "no" / "l.md")], out,
            "not a file in an existing directory")


def test_other_commands_refuse_bad_names(tmp_path):
    _invoke(["perf", "env", "--scene", "moon"], tmp_path, "unknown scene 'moon'")
    _invoke(["perf", "kinematic", "--worlds", "0"], tmp_path, "expected positive integers")


# ----------------------------------------------------------------------------------------------------------------
# The Python API
# ----------------------------------------------------------------------------------------------------------------

CONFIG_CASES = {
    "scene": (dict(scene="moon"), "unknown scene 'moon'"),
    "shield": (dict(shield="teleport"), "unknown shield 'teleport'"),
    "policy": (dict(policy="psychic"), "unknown policy 'psychic'"),
    "task": (dict(task="fly"), "unknown task 'fly'"),
    "targets": (dict(targets="many"), "unknown targets 'many'"),
    "fidelity": (dict(fidelity="high"), "unknown fidelity 'high'"),
    "episodes": (dict(episodes=0), "episodes must be a positive integer"),
    "worlds": (dict(worlds=0), "num_worlds must be a positive integer"),
    "episode_seconds": (dict(episode_seconds=float("nan")), "episode_seconds must be a positive number"),
    "judge_samples": (dict(judge_samples=0), "judge_samples must be a positive integer"),
    "unknown field": (dict(episode_length=3), "unknown configuration field episode_length"),
}


@pytest.mark.parametrize("fields, message", CONFIG_CASES.values(), ids=CONFIG_CASES.keys())
def test_run_config_refuses_bad_fields(fields, message):
    with pytest.raises(ValueError, match=message):
        runner.RunConfig.make(**(TINY | fields))


SEED_CASES = {"twice": ([0, 1, 0], "seed 0 given twice"), "negative": ([-1], "non-negative integers"),
              "float": ([1.5], "non-negative integers"), "bool": ([True], "non-negative integers"),
              "none": ([], "no seeds given")}


@pytest.mark.parametrize("seeds, message", SEED_CASES.values(), ids=SEED_CASES.keys())
def test_run_refuses_bad_seeds(out, seeds, message):
    before = snapshot(out)
    with pytest.raises(ValueError, match=message):
        runner.run(runner.RunConfig.make(**TINY), seeds, out)
    assert snapshot(out) == before


@pytest.mark.parametrize("damage, message", BAD_FILES.values(), ids=BAD_FILES.keys())
def test_read_rows_and_run_refuse_a_bad_csv(out, damage, message):
    path = out / "one_iiwa.csv"
    path.write_bytes(damage(path.read_bytes()))
    before = snapshot(out)
    for call in (lambda: runner.read_rows(path), lambda: runner.load_all(out),
                 lambda: runner.run(runner.RunConfig.make(**TINY), [5], out)):
        with pytest.raises(ValueError) as err:
            call()
        assert str(err.value).startswith(str(path)) and message in str(err.value)
    assert snapshot(out) == before


# ----------------------------------------------------------------------------------------------------------------
# Text from a CSV is shown escaped
# ----------------------------------------------------------------------------------------------------------------

HOSTILE = "[bold red]x[/]\x1b[31m|`<b>\n"


def test_hostile_text_in_a_csv_is_refused_and_shown_escaped(out):
    path = out / "one_iiwa.csv"
    text = path.read_bytes().decode()
    commit = text.splitlines()[1].split(",")[runner.FIELDS.index("commit")]
    path.write_bytes(text.replace(f",{commit},", ',"[bold red]x[/]\x1b[31m",', 1).encode())
    output = _invoke(["leaderboard", "--out", str(out)], out, "field commit: expected a git commit")
    assert "\x1b" not in output and "\\x1b[31m" in output and "[bold red]x[/]" in output  # shown, not rendered


def test_rendering_escapes_every_text_cell():
    entry = {"scene": HOSTILE, "shield": HOSTILE, "policy": HOSTILE, "seeds": 1, "episodes": 2}
    for m in runner.METRICS:
        entry |= {m: 0.5, m + "_ci": (0.25, 0.75), m + "_interval": "Wilson 95 % over 2 episodes"}
    console = Console(record=True, width=300, force_terminal=True, color_system="truecolor")
    console.print(leaderboard.rich_table([entry], title=f"out {HOSTILE}"))
    plain = console.export_text(styles=False)
    assert plain.count("[bold red]x[/]") == 4  # title and three cells, as text
    assert "\\x1b[31m" in plain and "\\x0a" in plain and "\x1b" not in plain
    md = leaderboard.markdown([entry])
    row = md.splitlines()[2]
    assert row.count("|") - row.count("\\|") == 14  # the cells' pipes escaped: still 13 columns
    assert "\\[bold red\\]x\\[/\\]\\\\x1b\\[31m\\|\\`\\<b\\>\\\\x0a" in row
    assert "\x1b" not in md and "<b>" not in md
    assert leaderboard.clean("\x9b\u202e\t") == "\\x9b\\u202e\\x09"  # C1, bidi override, tab


def test_train_init_from_a_missing_or_mismatched_policy_is_one_clear_error(tmp_path):
    """`shieldbench train --init-from`: a file that is not there, or an agent of another scene, is refused before
    a run folder exists."""
    out = tmp_path / "run"
    base = ["train", "--scene", "one_iiwa", "--worlds", "2", "--iterations", "1", "--out", str(out)]
    _invoke([*base, "--init-from", str(tmp_path / "missing.pt")], tmp_path, "no such file")
    other = Path(__file__).resolve().parents[1] / "results/policies/two_iiwas-alternating-braking-s0/policy.pt"
    _invoke([*base, "--init-from", str(other)], tmp_path,
            "trained on scene 'two_iiwas', but the environment has 'one_iiwa'")
    assert not out.exists()
