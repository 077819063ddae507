"""Fill the input_files column (benchmark.runner) of results rows stored before it existed, where the versions of
the files they were measured with can be proven; every other such row stays "unrecorded".

    python -m benchmark.results_upgrade results/*.csv results/thesis/*.csv [--dry-run]

A row's proof, per input file (RunConfig.input_files):
- the trained task policy, the backup policy and the risk network are in the row's config hash by their digests:
  the row's configuration is rebuilt from its columns (scene, task, targets, shield and its options, policy,
  episodes, fidelity, judge samples, device) with each of the few values the columns do not hold (worlds, episode
  length, torque measurement and limit scale, the human's policy) tried in turn, and each file's digest taken from
  the file as it is now or from any version of it in git's history; a combination whose hash equals the row's
  proves which versions the row was measured with (an older one: the leaderboard then leaves the row out);
- the trained human's policy is not in the hash: its version at the row's git commit (the `commit` column) is
  recorded (a human trained anew and evaluated before it was committed would escape this; the committed human,
  results/policies/human-reach-s0, has one version in git's history).
Rows are rewritten under the results store's lock (runner.rewrite_rows), nothing else in them changes.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import hashlib
import itertools
import subprocess
import sys
from pathlib import Path

from benchmark import registry, runner
from benchmark.agents.ppo import file_digest
from benchmark.options import parse_options
from scenes.catalog import scene_spec

WORLDS = (32, 50, 64, 100, 128, 150, 200, 256, 300, 450, 512, 900)
EPISODE_SECONDS = (8.0, 2.0, 4.0, 16.0)
MEASURE_TORQUE = (None, True, False)
TORQUE_SCALE = (1.0, 0.6)
HUMAN = ("trained", "scripted")
HASHED = ("policy", "backup", "network")  # the roles whose digests are in the config hash


def shield_options(shield: str, text: str) -> dict:
    """The shield's options from a row's shield_config text (runner.shield_config_text), typed as the fields."""
    if text == "default":
        return {}
    default = registry.SHIELDS[shield].default_config
    types = {f.name: type(getattr(default, f.name)) for f in dataclasses.fields(default)}
    options = parse_options(text.split(";"), "shield_config")
    out = {}
    for name, value in options.items():
        if isinstance(value, str) and len(value) >= 2 and value[0] == value[-1] == "'":
            value = value[1:-1]
        kind = types.get(name)
        out[name] = kind(value) if kind in (float, int) and not isinstance(value, bool) else value
    return out


def candidates(row: dict):
    """Configurations rebuilt from the row's columns, one per combination of the values they do not hold."""
    options = shield_options(row["shield"], row["shield_config"])
    config = registry.shield_config(row["shield"], **options) if options else None
    for worlds, seconds, torque, scale, human in itertools.product(WORLDS, EPISODE_SECONDS, MEASURE_TORQUE,
                                                                   TORQUE_SCALE, HUMAN):
        try:
            yield runner.RunConfig.make(scene=row["scene"], shield=row["shield"], policy=row["policy"],
                                        task=row["task"], targets=row["targets"], episodes=row["episodes"],
                                        worlds=worlds, device=row["device"], fidelity=row["fidelity"],
                                        judge_samples=row["judge_samples"], episode_seconds=seconds,
                                        shield_config=config, measure_torque=torque, torque_limit_scale=scale,
                                        human_policy=human)
        except (ValueError, FileNotFoundError):
            continue


def _git(*args) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], capture_output=True, cwd=runner.REPOSITORY)


@functools.cache
def versions(path: Path) -> tuple[str, ...]:
    """The SHA-1 digests of the file `path`: as it is now, then every version git's history holds (newest first)."""
    path = Path(path).resolve()
    found = [file_digest(path)] if path.is_file() else []
    if path.is_relative_to(runner.REPOSITORY):
        rel = str(path.relative_to(runner.REPOSITORY))
        for commit in _git("log", "--format=%H", "--", rel).stdout.decode().split():
            shown = _git("show", f"{commit}:{rel}")
            if shown.returncode == 0:
                found.append(hashlib.sha1(shown.stdout).hexdigest())
    return tuple(dict.fromkeys(found))


def matching_config(row: dict) -> tuple[runner.RunConfig, dict] | None:
    """The configuration rebuilt from the row and the digests {role: sha1} of its hashed files (any version git
    holds) whose hash is the row's; None where none is."""
    for cfg in candidates(row):
        hashed = {role: path for role, path in cfg.input_files().items() if role in HASHED}
        for combo in itertools.product(*(versions(path) for path in hashed.values())):
            digests = dict(zip(hashed, combo))
            if cfg.hash(digests) == row["config_hash"]:
                return cfg, digests
    return None


def at_commit(path: Path, commit: str) -> str | None:
    """The SHA-1 digest of the file `path` (in the repository) at git commit `commit`; None where it had none."""
    rel = Path(path).resolve().relative_to(runner.REPOSITORY)
    shown = _git("show", f"{commit}:{rel}")
    return hashlib.sha1(shown.stdout).hexdigest() if shown.returncode == 0 else None


def proven_input_files(row: dict) -> str:
    if row["policy"] in registry.POLICIES and row["shield"] not in ("learned_backup", "risk") and \
            scene_spec(row["scene"]).moving != "human":
        return "-"  # nothing besides the code decides such a row
    found = matching_config(row)
    if found is None:
        return runner.UNRECORDED
    cfg, digests = found
    files = cfg.input_files()
    if "human" in files:
        digests["human"] = at_commit(files["human"], row["commit"])
        if digests["human"] is None:
            return runner.UNRECORDED
    return runner.input_files_text(files, digests)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", type=Path)
    parser.add_argument("--dry-run", action="store_true", help="count what would be filled, write nothing")
    args = parser.parse_args(argv)
    for path in args.paths:
        if not path.is_file():  # a mistyped name: no lock file, no new CSV beside it
            print(f"error: {path}: no such results file", file=sys.stderr)
            return 2
        counts = {"filled": 0, "left": 0}

        def fill(raw: dict, parsed: dict) -> dict:
            if raw["input_files"] != runner.UNRECORDED:
                return raw
            text = proven_input_files(parsed)
            counts["left" if text == runner.UNRECORDED else "filled"] += 1
            return dict(raw, input_files=text)

        try:
            rows = runner.rewrite_rows(path, fill, write=not args.dry_run)
        except ValueError as err:  # a malformed or foreign CSV: named, nothing written
            print(f"error: {err}", file=sys.stderr)
            return 2
        print(f"{path}: {counts['filled']} rows filled, {counts['left']} left unrecorded, "
              f"{len(rows) - counts['filled'] - counts['left']} had the column")
    return 0


if __name__ == "__main__":
    sys.exit(main())
