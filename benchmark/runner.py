"""The benchmark runner: episodes per (scene, task, targets, shield, policy, seed) -> one CSV row.

Each row is the mean over its episodes of the per-episode metrics (benchmark.envs.Episode), with its provenance
(shieldbench version, benchmark version, git commit, device, config hash, date). Identical seed and configuration
give identical metrics.

The results store, OUT/<scene>.csv: a row's key is (config_hash, benchmark_version, seed), and a file holds each
key at most once. Rows are written as soon as their episodes finish, under an exclusive lock on the sidecar file
OUT/.<scene>.csv.lock (`fcntl.flock`, so Linux/POSIX): the file is reread, the key looked up, and the whole file
written anew to a temporary file, fsynced and renamed over the old one with the old file's mode. So concurrent
runs on one OUT lose and duplicate nothing, an interrupted run keeps every finished row, and resume (which looks
the key up again before each seed and once more under the lock) never runs or counts a seed twice. Every field is
validated on read (`read_rows`): a malformed file is a ValueError naming the file, the line and the field.

Episodes are not biased towards short ones: every world contributes the same number of episodes (its first
ones), however often it resets.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import datetime
import fcntl
import functools
import hashlib
import io
import json
import math
import os
import re
import stat
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from benchmark import registry
from benchmark.envs.config import EnvConfig
from benchmark.envs.episodes import FirstEpisodes
from benchmark.version import BENCHMARK_VERSION

FIELDS = ("scene", "task", "targets", "shield", "shield_config", "policy", "seed", "episodes", "fidelity",
          "judged_on", "judge_samples", "targets_per_second", "targets_per_second_per_arm", "closest_distance",
          "closest_distance_min", "closest_self", "closest_static", "closest_moving", "tracking_deviation",
          "adjustment_rate", "collision_self", "collision_static",
          "collision_moving", "collision_any", "torque_violation", "torque_saturation", "kinematic_violation_rate",
          "time_until_collision", "real_time_ratio", "qp_infeasible", "version", "benchmark_version", "commit",
          "device", "config_hash", "input_files", "date")
# the columns of results files written before the input_files column existed (read as "unrecorded")
FIELDS_BEFORE_INPUT_FILES = tuple(f for f in FIELDS if f != "input_files")
METRICS = ("targets_per_second", "closest_distance", "closest_distance_min", "closest_self", "closest_static",
           "closest_moving", "tracking_deviation",
           "adjustment_rate", "collision_self", "collision_static", "collision_moving", "collision_any",
           "torque_violation", "torque_saturation", "kinematic_violation_rate", "time_until_collision",
           "real_time_ratio")
NO_PAIRS = 1.0e3  # the distance the scene reports for a category without pairs (scenes.collision.FAR)


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One leaderboard row's configuration: the environment (its `num_worlds` run in parallel; its seed is set per
    row), the task policy, and how many episodes a row averages."""

    env: EnvConfig
    policy: str
    episodes: int = 100

    def __post_init__(self):
        registry.check_policy(self.policy)
        if isinstance(self.episodes, bool) or not (isinstance(self.episodes, int) and self.episodes >= 1):
            raise ValueError(f"episodes must be a positive integer, got {self.episodes!r}")

    @classmethod
    def make(cls, scene: str, shield: str, policy: str, episodes: int = 100, worlds: int = 50,
             **env_fields) -> RunConfig:
        """From a scene, shield and policy name and `EnvConfig` fields (`worlds`: its num_worlds)."""
        valid = {f.name for f in dataclasses.fields(EnvConfig)} - {"scene", "shield", "num_worlds"}
        unknown = sorted(set(env_fields) - valid)
        if unknown:
            raise ValueError(f"unknown configuration field {', '.join(unknown)}; valid fields: "
                             f"{', '.join(sorted(valid))}")
        return cls(EnvConfig(scene=scene, shield=shield, num_worlds=worlds, **env_fields), policy, episodes)

    # the row's columns
    scene = property(lambda self: self.env.scene)
    shield = property(lambda self: self.env.shield)
    task = property(lambda self: self.env.task)
    targets = property(lambda self: self.env.targets)
    worlds = property(lambda self: self.env.num_worlds)
    device = property(lambda self: self.env.device)

    def hash(self, digests: dict | None = None) -> str:
        """Everything that decides the metrics except the seed. `digests` {role: sha1} stand in for the input
        files' own (`input_files`' roles; EnvConfig.identity)."""
        digests = digests or {}
        identity = {"env": self.env.identity(digests), "policy": self.policy, "episodes": self.episodes}
        if self.policy.startswith(registry.TRAINED_POLICY_PREFIX):  # the trained weights, not only the file name
            from benchmark.agents.ppo import file_digest, policy_path

            identity["policy_file_sha1"] = digests.get("policy") or file_digest(policy_path(self.policy))
        return hashlib.sha1(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:12]

    def input_files(self) -> dict:
        """The files besides the code that decide this row's metrics, by role: the trained task policy ("policy")
        and the environment's (`EnvConfig.input_files`: backup policy, risk network, trained human)."""
        from benchmark.agents.ppo import policy_path

        path = policy_path(self.policy)
        return ({} if path is None else {"policy": path}) | self.env.input_files()


# ----------------------------------------------------------------------------------------------------------------
# Input files: which weights a row was measured with (its input_files column)
# ----------------------------------------------------------------------------------------------------------------

REPOSITORY = Path(__file__).resolve().parents[1]
UNRECORDED = "unrecorded"  # a row stored before the column existed, whose files could not be proven (see below)
_INPUT_PATH = r"[0-9A-Za-z._/+-]{1,300}"
_INPUT = rf"[a-z]+={_INPUT_PATH}@[0-9a-f]{{40}}"
_INPUT_FILES = re.compile(rf"-|{UNRECORDED}|{_INPUT}(?:;{_INPUT})*")


def _stored_path(path: Path) -> str:
    """A file's path as a row stores it: relative to the repository where it lies inside it (so that a clone
    elsewhere checks the same file), else absolute."""
    path = Path(path).resolve()
    return str(path.relative_to(REPOSITORY)) if path.is_relative_to(REPOSITORY) else str(path)


def input_files_text(files: dict, digests: dict | None = None) -> str:
    """role=path@sha1;... (sorted by role) of the files `files` {role: path}, with the digests of the files as they
    are now or, per role, `digests`' (benchmark.results_upgrade: an older version proven); "-" for none."""
    from benchmark.agents.ppo import file_digest

    digests = digests or {}
    return ";".join(f"{role}={_stored_path(p)}@{digests.get(role) or file_digest(p)}"
                    for role, p in sorted(files.items())) or "-"


def parse_input_files(text: str) -> dict | None:
    """{role: (path, sha1)} of an input_files value; None where it is unrecorded."""
    if text == UNRECORDED:
        return None
    if text == "-":
        return {}
    out = {}
    for item in text.split(";"):
        role, rest = item.split("=", 1)
        path, sha1 = rest.rsplit("@", 1)
        out[role] = (path, sha1)
    return out


def changed_input_files(text: str) -> list[str]:
    """The roles of an input_files value whose file is missing now or holds other bytes than when the row was
    measured (a policy or network trained anew since): such a row no longer describes what the file gives."""
    files = parse_input_files(text) or {}
    return [role for role, (path, sha1) in sorted(files.items()) if _current_digest(path) != sha1]


def _current_digest(stored: str) -> str | None:
    path = Path(stored) if Path(stored).is_absolute() else REPOSITORY / stored
    try:
        st = path.stat()
    except OSError:
        return None
    return _digest(str(path), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=256)
def _digest(path: str, mtime_ns: int, size: int) -> str:  # keyed by the file's state: a file trained anew is reread
    from benchmark.agents.ppo import file_digest

    return file_digest(Path(path))


def provenance() -> dict:
    """The shieldbench version and git commit of the code that runs (each row carries them)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("shieldbench")
    except PackageNotFoundError:
        ver = "unknown"
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).resolve().parent, check=False).stdout.strip() or "unknown"
    except OSError:
        commit = "unknown"
    return {"version": ver, "commit": commit}


def shield_config_text(env: EnvConfig) -> str:
    """The shield config's fields that differ from the shield's default, as "name=value;..." ("default" if none),
    so that rows of one shield with other options are told apart in a CSV and on the leaderboard."""
    default = registry.SHIELDS[env.shield].default_config
    config = env.resolved_shield_config
    changed = [f"{f.name}={_option_text(getattr(config, f.name))}" for f in dataclasses.fields(config)
               if getattr(config, f.name) != getattr(default, f.name)]
    return ";".join(changed) or "default"


def _option_text(value) -> str:
    return str(value).lower() if isinstance(value, bool) else repr(value) if isinstance(value, str) else str(value)


def run_row(cfg: RunConfig, seed: int, progress=None) -> dict:
    """Run cfg.episodes episodes (cfg.worlds at a time) and return the row."""
    import warp as wp

    from benchmark.agents import make_policy
    from benchmark.envs import make_env

    env = make_env(cfg.env.replace(seed=seed))
    policy = make_policy(cfg.policy, env, seed=seed)
    first = FirstEpisodes(cfg.episodes, cfg.worlds)
    obs = env.reset()
    while not first.done:
        obs, _, _, _, info = env.step(policy(obs))
        first.add(info["episodes"])
        if progress is not None:
            progress(first.kept, cfg.worlds * first.quota)
    episodes = first.episodes()
    wp.synchronize()
    collided = [e for e in episodes if any(e.collision.values())]
    mean = lambda xs: float(np.mean(xs)) if len(xs) else math.nan  # noqa: E731
    row = {
        "scene": cfg.scene, "task": cfg.task, "targets": cfg.targets, "shield": cfg.shield, "policy": cfg.policy,
        "shield_config": shield_config_text(cfg.env),
        "seed": seed, "episodes": len(episodes), "fidelity": cfg.env.fidelity, "judged_on": cfg.env.judged_on,
        "judge_samples": cfg.env.judge_samples,
        "targets_per_second": mean([e.targets_per_second for e in episodes]),
        "targets_per_second_per_arm": ";".join(f"{x:.4f}" for x in
                                               np.mean([e.targets_per_second_per_arm for e in episodes], axis=0)),
        "closest_distance": mean([e.closest_distance for e in episodes]),
        # the closest any episode came: what a safety claim is about (the mean is what Table 4.2 reports)
        "closest_distance_min": float(np.min([e.closest_distance for e in episodes])),
        # dynamic fidelity: the largest capsule displacement of the actual robot from its setpoints (m)
        "tracking_deviation": float(np.max([e.tracking_deviation for e in episodes])) if cfg.env.fidelity ==
        "dynamic" and episodes else math.nan,
        **{f"closest_{c}": (math.nan if not np.isfinite(d := mean([e.closest_per_category[c] for e in episodes]))
                            or d >= NO_PAIRS else d) for c in ("self", "static", "moving")},
        "adjustment_rate": mean([e.adjustment_rate for e in episodes]),
        "collision_self": mean([e.collision["self"] for e in episodes]),
        "collision_static": mean([e.collision["static"] for e in episodes]),
        "collision_moving": mean([e.collision["moving"] for e in episodes]),
        "collision_any": len(collided) / len(episodes),
        "torque_violation": mean([e.torque_violation for e in episodes]) if env.measure_torque else math.nan,
        # share of decision steps in which a drive saturated (dynamic fidelity only)
        "torque_saturation": mean([e.torque_saturation_rate for e in episodes
                                   if e.torque_saturation_rate is not None]),
        "kinematic_violation_rate": mean([e.kinematic_violation_rate for e in episodes]),
        "time_until_collision": mean([e.time_until_collision for e in collided]),
        "real_time_ratio": mean([e.real_time_ratio for e in episodes]),
        "qp_infeasible": getattr(env.shield, "infeasible_total", math.nan),
        "device": cfg.device, "config_hash": cfg.hash(), "input_files": input_files_text(cfg.input_files()),
        "benchmark_version": BENCHMARK_VERSION,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    return row | provenance()


# ----------------------------------------------------------------------------------------------------------------
# The results store: CSV files
# ----------------------------------------------------------------------------------------------------------------

KEY = ("config_hash", "benchmark_version", "seed")  # one row per key in a file
RATES = ("collision_self", "collision_static", "collision_moving", "collision_any", "torque_violation",
         "torque_saturation",
         "adjustment_rate", "kinematic_violation_rate")  # in [0, 1]: a fraction of episodes or of decisions

_INT = re.compile(r"[0-9]+")
_FLOAT = re.compile(r"-?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")  # no inf, no blanks
_HASH = re.compile(r"[0-9a-f]{12}")
_COMMIT = re.compile(r"[0-9a-f]{4,40}|unknown")
_VERSION = re.compile(r"[0-9A-Za-z][0-9A-Za-z.+_-]{0,63}")  # a package version (PEP 440) or "unknown"
_DEVICE = re.compile(r"cpu|cuda(?::[0-9]{1,3})?")
_TRAINED_POLICY = re.compile(r"ppo:[0-9A-Za-z._/+-]{1,200}")
_SHIELD_CONFIG = re.compile(r"default|[a-z_][a-z0-9_]*=[0-9A-Za-z.+'_-]{1,40}(?:;[a-z_][a-z0-9_]*=[0-9A-Za-z.+'_-]{1,40})*")
_DATE = re.compile(r"[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9]{2}:[0-9]{2}:[0-9]{2}(?:\.[0-9]+)?[+-][0-9]{2}:[0-9]{2}")


class _Bad(ValueError):
    """A field's value is invalid (the message says why; the caller adds file, line and field)."""


def _show(text: str) -> str:
    return repr(text if len(text) <= 40 else text[:40] + "...")


def _int(low: int):
    def parse(text: str) -> int:
        if not _INT.fullmatch(text) or int(text) < low:
            raise _Bad(f"expected an integer >= {low}")
        return int(text)
    return parse


def _number(low: float = -math.inf, high: float = math.inf, nan: bool = False, what: str = "a finite number"):
    def parse(text: str) -> float:
        if text == "nan" and nan:
            return math.nan
        if not _FLOAT.fullmatch(text) or not (low <= float(text) <= high) or not math.isfinite(float(text)):
            raise _Bad(f"expected {what}" + (" or nan" if nan else ""))
        return float(text)
    return parse


def _name(valid, what: str):
    def parse(text: str) -> str:
        if text not in valid:
            raise _Bad(f"unknown {what}")
        return text
    return parse


def _pattern(regex: re.Pattern, what: str):
    def parse(text: str) -> str:
        if not regex.fullmatch(text):
            raise _Bad(f"expected {what}")
        return text
    return parse


def _policy_name(text: str) -> str:
    if text in registry.POLICIES or _TRAINED_POLICY.fullmatch(text):
        return text
    raise _Bad("unknown policy (a built-in one or ppo:PATH)")


def _per_arm(text: str) -> str:
    parts = text.split(";")
    if not all(_FLOAT.fullmatch(p) and math.isfinite(float(p)) and float(p) >= 0 for p in parts):
        raise _Bad("expected ';'-separated non-negative numbers")
    return text


def _date(text: str) -> str:
    try:
        if not _DATE.fullmatch(text):
            raise ValueError
        datetime.datetime.fromisoformat(text)
    except ValueError:
        raise _Bad("expected a date and time like 2026-01-31T12:00:00+00:00") from None
    return text


def _qp_infeasible(text: str) -> float:
    if text != "nan" and not _INT.fullmatch(text):
        raise _Bad("expected a non-negative integer or nan")
    return float(text)


@functools.cache
def _parsers() -> dict:
    import scenes

    rate = _number(0.0, 1.0, what="a rate in [0, 1]")
    distance = _number(nan=True, what="a finite distance")
    return {
        "shield_config": _pattern(_SHIELD_CONFIG, "default or name=value;... (the shield's non-default options)"),
        "closest_distance_min": distance, "tracking_deviation": _number(0.0, nan=True, what="a distance >= 0"),
        "scene": _name(scenes.names(), "scene"), "task": _name(registry.TASKS, "task"),
        "targets": _name(registry.TARGET_MODES, "target mode"), "shield": _name(registry.SHIELDS, "shield"),
        "policy": _policy_name, "seed": _int(0), "episodes": _int(1),
        "fidelity": _name(registry.FIDELITIES, "fidelity"), "judged_on": _name(("actual", "setpoints"), "judge"),
        "judge_samples": _int(1), "targets_per_second": _number(0.0, what="a non-negative number"),
        "targets_per_second_per_arm": _per_arm, "closest_distance": distance, "closest_self": distance,
        "closest_static": distance, "closest_moving": distance, "adjustment_rate": rate, "collision_self": rate,
        "collision_static": rate, "collision_moving": rate, "collision_any": rate,
        "torque_violation": _number(0.0, 1.0, nan=True, what="a rate in [0, 1]"),
        "torque_saturation": _number(0.0, 1.0, nan=True, what="a rate in [0, 1]"), "kinematic_violation_rate": rate,
        "time_until_collision": _number(0.0, nan=True, what="a non-negative number of seconds"),
        "real_time_ratio": _number(0.0, what="a non-negative number"), "qp_infeasible": _qp_infeasible,
        "version": _pattern(_VERSION, "a package version"), "benchmark_version": _int(1),
        "commit": _pattern(_COMMIT, "a git commit (hex) or unknown"),
        "device": _pattern(_DEVICE, "a Warp device (cpu, cuda, cuda:N)"),
        "config_hash": _pattern(_HASH, "12 hex digits"), "date": _date,
        "input_files": _pattern(_INPUT_FILES, "-, unrecorded or role=path@sha1;... (the files a row was measured "
                                              "with)"),
    }


def _parse_row(raw: dict, where: str) -> dict:
    """The row's values, each field checked; `raw` maps FIELDS to strings."""
    parsers = _parsers()
    row = {}
    for name in FIELDS:
        try:
            row[name] = parsers[name](raw[name])
        except _Bad as err:
            raise ValueError(f"{where}, field {name}: {err}, got {_show(raw[name])}") from None
    if row["judged_on"] != ("actual" if row["fidelity"] == "dynamic" else "setpoints"):
        raise ValueError(f"{where}, field judged_on: {row['judged_on']!r} does not go with fidelity "
                         f"{row['fidelity']!r}")
    return row


def row_key(row: dict) -> tuple:
    """(config_hash, benchmark_version, seed): what a file holds at most once."""
    return row["config_hash"], int(row["benchmark_version"]), int(row["seed"])


def _read(path: Path) -> list[tuple[dict, dict]]:
    """(the row as written, the row parsed) per line of a results CSV; [] where there is no file."""
    path = Path(path)
    if not path.exists():
        return []
    if not path.is_file():
        raise ValueError(f"{path}: not a file")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ValueError(f"{path}: cannot be read ({err.strerror})") from None
    try:
        if b"\0" in data:
            raise UnicodeError
        text = data.decode("utf-8")
    except UnicodeError:
        raise ValueError(f"{path}: not a text CSV (binary data)") from None
    if not text:
        raise ValueError(f"{path}: empty file, not a shieldbench results file (no header)")
    if not text.endswith(("\n", "\r")):
        raise ValueError(f"{path}: the last line is cut short (no line end): a truncated file")
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    try:
        header = next(reader)
        before_input_files = header == list(FIELDS_BEFORE_INPUT_FILES)  # read on, the column unrecorded
        if header != list(FIELDS) and not before_input_files:
            if {"scene", "seed", "config_hash"} <= set(header):
                older = "an older shieldbench (benchmark version 1)" if "benchmark_version" not in header \
                    else "another shieldbench version"
                raise ValueError(f"{path}: written by {older} (columns differ): regenerate it (run again into an "
                                 f"empty --out, or move the file away)")
            raise ValueError(f"{path}: not a shieldbench results file (expected the columns {', '.join(FIELDS)})")
        rows, seen = [], {}
        start = reader.line_num + 1
        for values in reader:
            where = f"{path}, line {start}"
            if len(values) != len(header):
                raise ValueError(f"{where}: wrong number of fields ({len(values)}, expected {len(header)})")
            raw = dict(zip(header, values))
            if before_input_files:
                raw["input_files"] = UNRECORDED
            row = _parse_row(raw, where)
            key = row_key(row)
            if key in seen:
                raise ValueError(f"{where}: seed {key[2]} of configuration {key[0]} (benchmark version {key[1]}) "
                                 f"is already on line {seen[key]}: a seed counts once, remove one of the rows")
            seen[key] = start
            rows.append((raw, row))
            start = reader.line_num + 1
    except csv.Error as err:
        raise ValueError(f"{path}, line {reader.line_num}: not a valid CSV line ({err})") from None
    return rows


def read_rows(path: Path) -> list[dict]:
    """The rows of a results CSV ([] where there is none), every field validated: a malformed file raises
    ValueError naming the file, and the line and field where there is one."""
    return [row for _, row in _read(path)]


def _as_text(row: dict) -> dict:
    return {k: row[k] if isinstance(row[k], str) else str(row[k]) for k in FIELDS}


def _umask() -> int:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def locked(path: Path):
    """An exclusive lock on the results file `path`, held on its sidecar file .<name>.lock (flock: released when
    the process ends, however it ends)."""
    path = Path(path)
    fd = os.open(path.parent / f".{path.name}.lock", os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def write_row_atomically(path: Path, row: dict, replace: bool = False) -> bool:
    """Add `row` to the results CSV `path` (created with the umask's mode, 0o666 & ~umask, where missing) under
    `locked(path)`: the file is reread and the row's key looked up; the whole file is written anew to a temporary
    file, fsynced and renamed over the old one, with the old one's mode (never a half-written file). A row whose
    key is already there is not written again (returns False), unless `replace`: then it takes the old row's place.
    The new row is validated as a read one is."""
    path = Path(path)
    new = _as_text(row)
    key = row_key(_parse_row(new, f"{path}, new row"))
    path.parent.mkdir(parents=True, exist_ok=True)
    with locked(path):
        existing = _read(path)
        rows = [raw for raw, _ in existing]
        keys = [row_key(parsed) for _, parsed in existing]
        if key in keys:
            if not replace:
                return False
            rows[keys.index(key)] = new
        else:
            rows.append(new)
        _write_all(path, rows)
    return True


def _write_all(path: Path, rows: list):
    """Write the CSV `path` anew (held under `locked(path)` by the caller): a temporary file, fsynced and renamed
    over the old one with its mode (the umask's where new), the rename fsynced too: never a half-written file."""
    mode = stat.S_IMODE(path.stat().st_mode) if path.exists() else 0o666 & ~_umask()
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=FIELDS)
            writer.writeheader()
            writer.writerows(rows)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)  # the rename itself survives a crash
    finally:
        os.close(dir_fd)


def rewrite_rows(path: Path, edit, write: bool = True) -> list[dict]:
    """Each row of the results CSV `path` replaced by `edit(raw, parsed)` (the row as written, the row parsed; it
    returns the row as text, e.g. with a column filled), under `locked(path)`; the file written atomically as
    `write_row_atomically` writes (not where `write` is False) and every new row validated first. Returns the new
    rows."""
    path = Path(path)
    with locked(path):
        existing = _read(path)
        rows = [edit(raw, parsed) for raw, parsed in existing]
        for k, row in enumerate(rows):
            _parse_row(row, f"{path}, row {k + 1} as rewritten")
        if write and existing:
            _write_all(path, rows)
    return rows


def remove_rows(path: Path, config_hashes) -> int:
    """Remove every row of the given configurations from the results CSV `path` (e.g. rows of a network or policy
    file that was trained anew: their files' digests no longer match), under `locked(path)`, written atomically as
    `write_row_atomically` writes. Returns how many rows were removed."""
    path = Path(path)
    drop = set(config_hashes)
    with locked(path):
        existing = _read(path)
        keep = [raw for raw, parsed in existing if parsed["config_hash"] not in drop]
        removed = len(existing) - len(keep)
        if removed:
            _write_all(path, keep)
    return removed


def done_keys(path: Path) -> set:
    """The keys (config_hash, benchmark_version, seed) in a results CSV."""
    return {row_key(r) for r in read_rows(path)}


def check_seeds(seeds) -> list[int]:
    """The seeds as a list: non-negative integers, each once (a seed counts once), at least one."""
    seeds = list(seeds)
    if not seeds:
        raise ValueError("no seeds given")
    seen = set()
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise ValueError(f"seeds must be non-negative integers, got {s!r}")
        if s in seen:
            raise ValueError(f"seed {s} given twice (a seed counts once)")
        seen.add(s)
    return seeds


def run(cfg: RunConfig, seeds, out_dir: Path, resume: bool = True, progress=None, on_row=None,
        on_note=None) -> list[dict]:
    """Run every seed of cfg into out_dir/<scene>.csv, writing each row when it is done; return the rows written.

    resume: skip a seed whose key (cfg's hash, this benchmark version, seed) is in the file, looked up before the
    seed runs; if another process wrote it meanwhile, the result is discarded (`on_note` says so). Without resume,
    every seed is run and its row replaces the file's row of the same key. Seeds must be distinct."""
    seeds = check_seeds(seeds)
    path = Path(out_dir) / f"{cfg.scene}.csv"
    files = input_files_text(cfg.input_files())  # a path the column cannot hold: refused before anything runs
    if not _INPUT_FILES.fullmatch(files):
        raise ValueError(f"input files {files!r}: a path of letters, digits and ._/+- only (the results store's "
                         f"input_files column)")
    rows = []
    for seed in seeds:
        key = (cfg.hash(), BENCHMARK_VERSION, seed)
        if resume and key in done_keys(path):
            continue
        row = run_row(cfg, seed, progress=None if progress is None else (lambda d, n, s=seed: progress(cfg, s, d, n)))
        if not write_row_atomically(path, row, replace=not resume):
            if on_note is not None:
                on_note(f"{cfg.scene} {cfg.shield} {cfg.policy} seed {seed}: already written by another run "
                        f"meanwhile; this result is discarded (a seed counts once)")
            continue
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return rows


class Rows(list):
    """Rows of this benchmark version; `left_out`: {other benchmark version: number of rows} not included;
    `changed`: {role of an input file: number of rows} left out because that file changed since they were measured
    (leaderboard.aggregate); `alike`: how many configurations a table would show alike (marked by their hash)."""

    def __init__(self, rows=(), left_out: dict | None = None, changed: dict | None = None, alike: int = 0):
        super().__init__(rows)
        self.left_out = dict(left_out or {})
        self.changed = dict(changed or {})
        self.alike = alike  # configurations that would show alike in a table (leaderboard.aggregate marks them)

    @property
    def note(self) -> str | None:
        """A line per reason saying which rows were left out, or None."""
        lines = []
        if self.left_out:
            parts = ", ".join(f"{n} of version {v}" for v, n in sorted(self.left_out.items()))
            total = sum(self.left_out.values())
            lines.append(f"left out {total} row{'s' if total != 1 else ''} of other benchmark versions ({parts}); "
                         f"this shieldbench is benchmark version {BENCHMARK_VERSION}: rerun those configurations to "
                         f"include them")
        if self.changed:
            parts = ", ".join(f"{n} by their {role} file" for role, n in sorted(self.changed.items()))
            total = sum(self.changed.values())
            lines.append(f"left out {total} row{'s' if total != 1 else ''} measured with files that have changed "
                         f"since ({parts}: trained anew or gone; column input_files): rerun those configurations")
        if self.alike:
            lines.append(f"{self.alike} configurations share scene, shield and policy but differ in a setting the "
                         f"table does not show (task, targets, episode length, a default changed since): each shows "
                         f"its config hash (column config_hash)")
        return "\n".join(lines) or None


def load_all(out_dir: Path, scene: str | None = None) -> Rows:
    """The rows of benchmark version BENCHMARK_VERSION in out_dir/<scene>.csv (every CSV there without `scene`);
    rows of other versions are left out and counted in the result's `left_out` (its `note` says so)."""
    out_dir = Path(out_dir)
    paths = [out_dir / f"{scene}.csv"] if scene is not None else sorted(out_dir.glob("*.csv"))
    keep, left_out = [], {}
    for path in paths:
        for r in read_rows(path):
            if r["benchmark_version"] == BENCHMARK_VERSION:
                keep.append(r)
            else:
                left_out[r["benchmark_version"]] = left_out.get(r["benchmark_version"], 0) + 1
    return Rows(keep, left_out)
