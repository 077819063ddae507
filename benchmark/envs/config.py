"""`EnvConfig`: everything that defines a batched environment, as one dataclass with defaults (as Isaac Lab's
`DirectRLEnvCfg`). Its `hash()` identifies a run's configuration (the seed excluded); every name in it is checked
against `benchmark.registry` when it is built, so a bad one is a clear error before anything runs."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math

from benchmark import registry
from scenes.catalog import scene_spec
from shields.base import ShieldConfig


_PLURAL = {"task": "tasks", "targets": "target modes", "shield": "shields", "fidelity": "fidelities",
           "penalty": "penalties", "human_policy": "human policies"}


# Fields added after benchmark version 3's rows were stored, with their defaults: left out of the identity (and so
# of the config hash) while they have them.
# the reach task's shaping weights (EnvConfig fields, each also the name of its reward term, in column order;
# benchmark.envs.tasks.reach_shaping_kernel)
REACH_SHAPING = ("reach_bonus", "action_penalty", "braking_penalty")
_ADDED_LATER = {"torque_limit_scale": 1.0, "bookkeeping": "host", "backup_continue": 0.0,
                "backup_observation": "thesis"} | {name: 0.0 for name in REACH_SHAPING}


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    scene: str  # a scene of `scenes.names()`
    task: str = "reach"  # registry.TASKS: reaching (4.5.3), velocity maximisation (3.5.1), backup (4.6.1)
    targets: str = "single"  # registry.TARGET_MODES (reach task)
    shield: str = "kinematic"  # registry.SHIELDS
    shield_config: ShieldConfig | None = None  # None: the shield's default config in the registry
    num_worlds: int = 1
    device: str = "cpu"
    seed: int = 0
    episode_seconds: float = 8.0
    dt: float = 0.1  # s between decisions
    fidelity: str = "kinematic"  # registry.FIDELITIES: "dynamic" tracks the setpoints in Newton's MuJoCo solver
    penalty: str | None = None  # registry.PENALTIES; default: the shield's own (the penalty baselines)
    measure_torque: bool | None = None  # torque metric; default: only under dynamic fidelity
    # registry.HUMAN_POLICIES: what moves the human of the human scene: the trained human (section 4.6,
    # results/policies/human-reach-s0) or the scripted reaching controller
    human_policy: str = "trained"
    # the judge: poses checked per decision step, at t = dt k / n, k = 1..n (the actual robot under dynamic
    # fidelity, the setpoints under kinematic); 24 per 0.1 s is the thesis' 240 Hz (Table 4.2). Under dynamic
    # fidelity a multiple of the simulator's 24 sub-steps judges the actual joint positions interpolated linearly
    # between the simulated ones (a dense judge near contact, issue "braking guarantee")
    judge_samples: int = 24
    # what the reach reward measures the tips on: the actual robot (its positions at the step's end; the setpoints
    # under kinematic fidelity) or the setpoints (Table 4.4 trains with both under dynamic fidelity)
    reward_on: str = "actual"
    # the torque limits the judge applies, as a share of each drive's tau_max (Table 4.5 reduces them by 40 %: 0.6;
    # the braking shield's torque_scale should then match); torque violations are measured with measure_torque
    torque_limit_scale: float = 1.0
    # where the per-step bookkeeping runs: "host" (evaluations: every finished episode's record, start poses and
    # targets sampled afresh) or "device" (training in static scenes: start poses and targets drawn from a checked
    # pose bank, episode metrics summed on the device; benchmark.envs.device_books)
    bookkeeping: str = "host"
    # the backup task only: the share of its episodes that end without a collision after which the next one goes on
    # from where that one ended (the robot and the obstacles keep moving; counters cleared) instead of a fresh random
    # start (section 4.6.1's starts: 0). So the backup policy also learns from the states it drives itself into in
    # long runs (Table 4.7 B), which random starts rarely show (results/diagnostics/human_backup_long_run.txt)
    backup_continue: float = 0.0
    # the backup task's observation: "thesis" (section 4.6.1: the joints and the obstacles' own part) or "relative"
    # (also, per robot capsule, the vector to the nearest rigid moving obstacle; ours, benchmark.envs.relative)
    backup_observation: str = "thesis"
    # the reach task's reward shaping beyond eq. 4.10 (REACH_SHAPING; off by default, as every
    # table's evaluation is): a bonus per reached target, a penalty weight for actions near the bounds of [-1, 1] and
    # one for a braking trajectory that comes within 5 cm of a collision (shields that report its closest
    # distance). The thesis' own agents trained with 5 / 0.4 / 0.5 (results/diagnostics/reach_shaping.md)
    reach_bonus: float = 0.0
    action_penalty: float = 0.0
    braking_penalty: float = 0.0

    def __post_init__(self):
        import scenes

        if self.scene not in scenes.names():
            raise ValueError(f"unknown scene {self.scene!r}; valid scenes: {', '.join(scenes.names())}")
        for value, valid, what in ((self.task, registry.TASKS, "task"), (self.targets, registry.TARGET_MODES,
                                                                           "targets"),
                                   (self.shield, registry.SHIELDS, "shield"),
                                   (self.fidelity, registry.FIDELITIES, "fidelity"),
                                   (self.penalty, registry.PENALTIES, "penalty"),
                                   (self.human_policy, registry.HUMAN_POLICIES, "human_policy")):
            if value not in valid:
                raise ValueError(f"unknown {what} {value!r}; valid {_PLURAL[what]}: "
                                 f"{', '.join(str(v) for v in valid)}")
        if isinstance(self.num_worlds, bool) or not (isinstance(self.num_worlds, int) and self.num_worlds >= 1):
            raise ValueError(f"num_worlds must be a positive integer, got {self.num_worlds!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        for name in ("episode_seconds", "dt"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        if isinstance(self.judge_samples, bool) or not (isinstance(self.judge_samples, int)
                                                         and self.judge_samples >= 1):
            raise ValueError(f"judge_samples must be a positive integer, got {self.judge_samples!r}")
        sub = scenes.Scene.SUBSTEPS
        if self.fidelity == "dynamic" and sub % self.judge_samples and self.judge_samples % sub:
            raise ValueError(f"judge_samples: under dynamic fidelity the actual robot is simulated at {sub} "
                             f"sub-steps per decision; judge_samples must divide it or be a multiple of it (the "
                             f"actual positions between sub-steps interpolated linearly), got {self.judge_samples}")
        if isinstance(self.torque_limit_scale, bool) or not (isinstance(self.torque_limit_scale, (int, float))
                                                               and 0 < self.torque_limit_scale <= 1):
            raise ValueError(f"torque_limit_scale must be a share of tau_max in (0, 1], got "
                             f"{self.torque_limit_scale!r}")
        if self.task == "backup" and (self.shield not in ("kinematic", "none") or self.fidelity != "kinematic"):
            raise ValueError(f"the backup task starts in motion (random feasible velocities and accelerations, "
                             f"section 4.6.1): it takes the kinematic or none shield under kinematic fidelity, got "
                             f"shield {self.shield!r}, fidelity {self.fidelity!r}")
        if self.bookkeeping not in ("host", "device"):
            raise ValueError(f"unknown bookkeeping {self.bookkeeping!r}; valid: host, device")
        if isinstance(self.backup_continue, bool) or not (isinstance(self.backup_continue, (int, float))
                                                           and 0 <= self.backup_continue <= 1):
            raise ValueError(f"backup_continue must be a share in [0, 1], got {self.backup_continue!r}")
        if self.backup_continue and (self.task != "backup" or self.bookkeeping != "host"):
            raise ValueError(f"backup_continue: only the backup task's episodes go on from where they ended, with "
                             f"the host bookkeeping; got task {self.task!r}, bookkeeping {self.bookkeeping!r}")
        from benchmark.envs.relative import OBSERVATIONS, check_scene

        if self.backup_observation not in OBSERVATIONS:
            raise ValueError(f"unknown backup_observation {self.backup_observation!r}; valid: "
                             f"{', '.join(OBSERVATIONS)}")
        if self.backup_observation != "thesis" and self.task != "backup":
            raise ValueError(f"backup_observation {self.backup_observation!r}: only the backup task observes "
                             f"otherwise than the thesis, got task {self.task!r}")
        if self.backup_observation == "relative":
            check_scene(self.scene)
        for name in REACH_SHAPING:
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)
                                               and value >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {value!r}")
            if value and self.task != "reach":
                raise ValueError(f"{name}: a shaping term of the reach task's reward, got task {self.task!r}")
        if self.braking_penalty and not registry.reports_min_distance(self.shield):
            reporting = ", ".join(name for name in registry.SHIELDS if registry.reports_min_distance(name))
            raise ValueError(f"braking_penalty: the shield must report its rollout's closest distance "
                             f"({reporting}), got shield {self.shield!r}")
        if self.reward_on not in ("actual", "setpoints"):
            raise ValueError(f"unknown reward_on {self.reward_on!r}; valid: actual, setpoints")
        if self.shield_config is not None:
            expected = type(registry.SHIELDS[self.shield].default_config)
            if type(self.shield_config) is not expected:
                raise ValueError(f"shield {self.shield!r} takes a {expected.__name__}, got "
                                 f"{type(self.shield_config).__name__}")

    @property
    def judged_on(self) -> str:
        """What the judge checks: the actual robot (dynamic fidelity) or the setpoints (kinematic)."""
        return "actual" if self.fidelity == "dynamic" else "setpoints"

    @property
    def resolved_shield_config(self) -> ShieldConfig:
        return self.shield_config if self.shield_config is not None else \
            registry.SHIELDS[self.shield].default_config

    def replace(self, **fields) -> EnvConfig:
        return dataclasses.replace(self, **fields)

    def identity(self, digests: dict | None = None) -> dict:
        """What decides the results, except the seed: the fields, the shield's config resolved. `digests`
        {role: sha1} stand in for the files' own (`input_files`' roles; benchmark.results_upgrade hashes a stored
        row's configuration with older versions of its files)."""
        d = dataclasses.asdict(self)
        d.pop("seed")
        for name, default in _ADDED_LATER.items():  # rows stored before these fields existed keep their hashes
            if d[name] == default:
                d.pop(name)
        if d["human_policy"] == "trained" and scene_spec(self.scene).moving != "human":
            d["human_policy"] = "scripted"  # no human in the scene: the field changes nothing, the hash stays
        d["shield_config"] = dataclasses.asdict(self.resolved_shield_config)
        if self.shield in ("learned_backup", "risk"):  # the files decide the results: their digests, not names
            from benchmark.agents.ppo import file_digest

            sc = d["shield_config"]
            if sc.get("rollout") == "loop":  # the learned backup's rollout as every stored row ran it (the default)
                sc.pop("rollout")
            files, digests = self.input_files(), digests or {}

            def digest(role):
                return digests.get(role) or (file_digest(files[role]) if files[role].is_file() else None)

            sc["policy_sha1"] = digest("backup")
            if self.shield == "risk":
                sc["network_sha1"] = digest("network")
        return d

    def input_files(self) -> dict:
        """The files besides the code that decide this environment's results, by role: the learned backup's
        policy ("backup": shields learned_backup and risk), the risk network ("network": shield risk) and the
        trained human's policy ("human": a scene with a human moved by it). The shields' two are in `identity`
        (so in the config hash) by their digests; the human's is not (rows stored before it was trained anew keep
        their hashes), so the results store records every one's digest beside the hash (runner's input_files
        column) and the leaderboard leaves out rows whose files have changed since."""
        from pathlib import Path

        files = {}
        if self.shield in ("learned_backup", "risk"):
            from benchmark.agents.backup import default_policy

            sc = self.resolved_shield_config
            files["backup"] = Path(sc.policy) if sc.policy else default_policy(self.scene)
            if self.shield == "risk":
                from benchmark.risk import NETWORK_OF
                from benchmark.risk.network import default_network

                files["network"] = Path(sc.network) if sc.network else \
                    default_network(self.scene, NETWORK_OF[sc.variant])
        if self.human_policy == "trained" and scene_spec(self.scene).moving == "human":
            from benchmark.agents.human import TRAINED_POLICY

            files["human"] = TRAINED_POLICY
        return files

    def resume_identity(self) -> dict:
        """What a resumed training must keep: the identity and the seed, but not where the bookkeeping runs (a run
        of host bookkeeping may go on with device bookkeeping, which starts fresh books)."""
        return self.replace(bookkeeping="host").identity() | {"seed": self.seed}

    def hash(self) -> str:
        return hashlib.sha1(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()[:12]
