"""Everything the benchmark picks by name, with its default configuration: shields and baselines, agents
(policies), tasks, target modes. The one place where names meet classes (as mujoco_playground's registry of
environments and their `default_config()`)."""

from __future__ import annotations

import dataclasses

from baselines.none import NoShield
from baselines.penalties import HardPenalty, SoftPenalty
from baselines.qp import QPConfig, QPSafetyLayer
from shields.base import ShieldConfig
from shields.braking import BrakingConfig, BrakingShield
from shields.kinematic import KinematicOnly
from shields.learned_backup import LearnedBackupConfig, LearnedBackupShield
from shields.risk import RiskConfig, RiskShield


@dataclasses.dataclass(frozen=True)
class ShieldEntry:
    """A shield class and its default config; `build(scene, dt, config)` makes one. `parts(scene, config)`, if
    given, makes what the shield needs from this layer (e.g. a policy), passed as keyword arguments."""

    cls: type
    default_config: ShieldConfig
    parts: object = None

    def build(self, scene, dt: float, config: ShieldConfig | None = None):
        config = self.default_config if config is None else config
        if type(config) is not type(self.default_config):
            raise ValueError(f"{self.cls.__name__} takes a {type(self.default_config).__name__}, got "
                             f"{type(config).__name__}")
        extra = self.parts(scene, config) if self.parts is not None else {}
        return self.cls(scene, dt=dt, config=config, **extra)


def _backup_policy(scene, config) -> dict:
    """The learned backup's policy (benchmark.agents.backup): a layer the shield does not import."""
    from benchmark.agents.backup import BackupPolicy

    return {"backup": BackupPolicy(config.policy, scene, inference=config.inference)}


def _risk_parts(scene, config) -> dict:
    """The risk shield's network (benchmark.risk.network) and backup policy (benchmark.agents.backup)."""
    from benchmark.agents.backup import BackupPolicy
    from benchmark.risk.network import RiskEstimator

    return {"estimator": RiskEstimator(config.network, scene, config.variant),
            "backup": BackupPolicy(config.policy, scene)}


SHIELDS: dict[str, ShieldEntry] = {
    "none": ShieldEntry(NoShield, ShieldConfig()),
    "kinematic": ShieldEntry(KinematicOnly, ShieldConfig()),
    "qp": ShieldEntry(QPSafetyLayer, QPConfig()),
    "braking": ShieldEntry(BrakingShield, BrakingConfig()),
    "learned_backup": ShieldEntry(LearnedBackupShield, LearnedBackupConfig(), parts=_backup_policy),
    "risk": ShieldEntry(RiskShield, RiskConfig(), parts=_risk_parts),
    "penalty_soft": ShieldEntry(SoftPenalty, ShieldConfig()),
    "penalty_hard": ShieldEntry(HardPenalty, ShieldConfig()),
}


def reports_min_distance(shield: str) -> bool:
    """Whether a shield's ShieldResult.info has `min_distance`, its rollout's closest distance (the class says so
    with `reports_min_distance`; the reach task's braking_penalty rates that distance)."""
    return bool(getattr(SHIELDS[shield].cls, "reports_min_distance", False))

POLICIES = ("random", "scripted_reach", "bang_bang")  # benchmark.agents.make_policy; and "ppo:PATH" (trained)
TRAINED_POLICY_PREFIX = "ppo:"  # a policy file exported by `shieldbench train` (benchmark.training.policy_file)
TASKS = ("reach", "velocity", "backup", "basketball")  # benchmark.envs.tasks
TARGET_MODES = ("single", "alternating", "simultaneous")
PENALTIES = (None, "soft", "hard")
FIDELITIES = ("kinematic", "dynamic")  # scenes.FIDELITIES
HUMAN_POLICIES = ("trained", "scripted")  # benchmark.agents.human.HUMAN_POLICIES


def check_policy(name: str) -> str:
    """A built-in policy name, or "ppo:PATH" of an existing file; else a ValueError that lists the valid ones."""
    if isinstance(name, str) and name.startswith(TRAINED_POLICY_PREFIX):
        from pathlib import Path

        path = Path(name[len(TRAINED_POLICY_PREFIX):])
        if not path.is_file():
            raise ValueError(f"policy {name!r}: no policy file {path}")
        return name
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; valid policies: {', '.join(POLICIES)}, ppo:PATH (a trained "
                         "policy file)")
    return name


def _check(name: str, valid, what: str) -> None:
    if name not in valid:
        raise ValueError(f"unknown {what} {name!r}; valid {what}s: {', '.join(str(v) for v in valid)}")


def shield_config(name: str, **options) -> ShieldConfig:
    """The default config of shield `name`, with `options` replacing fields (an unknown field is an error)."""
    _check(name, SHIELDS, "shield")
    default = SHIELDS[name].default_config
    if not options:
        return default
    valid = {f.name for f in dataclasses.fields(default)}
    unknown = sorted(set(options) - valid)
    if unknown:
        raise ValueError(f"shield {name!r} has no option {', '.join(unknown)}; its options: "
                         f"{', '.join(sorted(valid)) or 'none'}")
    return dataclasses.replace(default, **options)


def make_shield(name: str, scene, dt: float = 0.1, config: ShieldConfig | None = None, **options):
    """The shield `name` for `scene`: its default config, or `config`, with `options` replacing fields."""
    _check(name, SHIELDS, "shield")
    if config is None:
        config = shield_config(name, **options)
    elif options:
        config = dataclasses.replace(config, **options)
    return SHIELDS[name].build(scene, dt, config)
