"""`TrainConfig`: everything that defines a training run (the environment, PPO, the budget), as one dataclass that
is saved beside the checkpoints and read back to resume."""

from __future__ import annotations

import dataclasses
import math

from benchmark import registry
from benchmark.envs.config import EnvConfig


def training_bookkeeping(scene: str, choice: str = "auto", task: str = "reach") -> str:
    """Where a training environment's bookkeeping runs (EnvConfig.bookkeeping): "auto" is the device in static
    scenes (no host read per step, benchmark.envs.device_books) and the host where obstacles move, where the
    task starts in motion (backup) or keeps state of its own (basketball: the hoop and the balls)."""
    if choice != "auto":
        return choice
    from scenes.catalog import scene_spec

    return "host" if scene_spec(scene).moving or task in ("backup", "basketball") else "device"


def check_lam(lam) -> None:
    """GAE's lambda: a number in [0, 1] (a clear error otherwise; NaN is refused)."""
    if isinstance(lam, bool) or not (isinstance(lam, (int, float)) and 0 <= lam <= 1):
        raise ValueError(f"lam must be in [0, 1], got {lam!r}")


def check_std_bounds(min_std, init_std: float, max_std) -> None:
    """The action noise's bounds: each a positive number or None, the initial noise within them (clear errors)."""
    for name, value in (("min_std", min_std), ("max_std", max_std)):
        if value is not None and (isinstance(value, bool) or not (
                isinstance(value, (int, float)) and math.isfinite(value) and value > 0)):
            raise ValueError(f"{name} must be a positive number or None, got {value!r}")
    if not (min_std or 0.0) <= init_std <= (max_std or math.inf):
        raise ValueError(f"init_std ({init_std}) must lie within min_std ({min_std}) and max_std ({max_std})")


def std_range(min_std: float | None, max_std: float | None) -> dict:
    """rsl-rl's GaussianDistribution std_range where a bound is set (its default (1e-6, 1e6) otherwise)."""
    if min_std is None and max_std is None:
        return {}
    return {"std_range": (float(min_std or 1e-6), float(max_std or 1e6))}


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    env: EnvConfig
    iterations: int = 300  # PPO iterations (each: steps_per_iteration env steps in every world, then updates)
    steps_per_iteration: int = 24  # rsl-rl's num_steps_per_env
    hidden: tuple = (128, 128)  # actor and critic MLP widths
    learning_rate: float = 1e-3  # initial; the adaptive schedule keeps the KL near desired_kl
    entropy_coef: float = 0.005
    init_std: float = 0.8  # initial action noise (actions are clipped to [-1, 1])
    # bounds of the action noise (rsl-rl's std_range; None: unbounded, as rsl-rl's default). Actions are clipped to
    # [-1, 1], so past a std of about 2 nothing in the outcome pulls it back and the entropy bonus keeps growing it:
    # the backups trained without a bound ended at std 3-29, their means grown past +-1 with it (results/diagnostics/
    # action_noise.txt, action_saturation.txt). Bounded, the human backup went from 23.3 s to > 50 600 s until a
    # collision (Table 4.7); the ball backup gained nothing (results/diagnostics/ball_backup_noise_probe.txt)
    min_std: float | None = None
    max_std: float | None = None
    learning_epochs: int = 5
    mini_batches: int = 4
    gamma: float = 0.99
    lam: float = 0.95  # GAE's lambda (the thesis' own agents: 1.0, results/diagnostics/reach_shaping.md)
    desired_kl: float = 0.01
    save_every: int = 25  # iterations between checkpoints
    # a committed policy file (results/policies/<name>/policy.pt) whose actor, observation normaliser and MLP, starts
    # this run: a short GPU window can go on with an agent whose checkpoints stayed on another machine. The critic,
    # the optimiser and the action noise (init_std) start afresh; env steps and wall-clock count on from the
    # policy's own (benchmark.training.trainer.initial_policy)
    init_from: str = ""

    def __post_init__(self):
        for name in ("iterations", "steps_per_iteration", "learning_epochs", "mini_batches", "save_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        for name in ("learning_rate", "init_std", "desired_kl"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        check_std_bounds(self.min_std, self.init_std, self.max_std)
        if not (isinstance(self.entropy_coef, (int, float)) and math.isfinite(self.entropy_coef)
                and self.entropy_coef >= 0):
            raise ValueError(f"entropy_coef must be a number >= 0, got {self.entropy_coef!r}")
        if not (0 < self.gamma <= 1):
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma!r}")
        check_lam(self.lam)
        if not isinstance(self.init_from, str):
            raise ValueError(f"init_from must be a policy file's path or empty, got {self.init_from!r}")
        if not self.hidden or not all(isinstance(h, int) and h >= 1 for h in self.hidden):
            raise ValueError(f"hidden must be positive layer widths, got {self.hidden!r}")

    @property
    def env_steps_per_iteration(self) -> int:
        return self.steps_per_iteration * self.env.num_worlds

    def ppo(self) -> dict:
        """The OnPolicyRunner configuration (rsl-rl 5.x/6.x layout)."""
        hidden = list(self.hidden)
        return {
            "num_steps_per_env": self.steps_per_iteration,
            "save_interval": 10**9,  # checkpoints are written by benchmark.training.trainer (with the env state)
            "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
            "algorithm": {"class_name": "PPO", "learning_rate": self.learning_rate,
                          "num_learning_epochs": self.learning_epochs, "num_mini_batches": self.mini_batches,
                          "gamma": self.gamma, "lam": self.lam, "entropy_coef": self.entropy_coef,
                          "desired_kl": self.desired_kl, "schedule": "adaptive"},
            "actor": {"class_name": "MLPModel", "hidden_dims": hidden, "activation": "elu", "obs_normalization": True,
                      "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": self.init_std,
                                           **std_range(self.min_std, self.max_std)}},
            "critic": {"class_name": "MLPModel", "hidden_dims": hidden, "activation": "elu",
                       "obs_normalization": True},
        }

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        env = dataclasses.asdict(self.env)
        env["shield_config"] = dataclasses.asdict(self.env.resolved_shield_config)
        d["env"] = env
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        d = dict(d)
        env = dict(d.pop("env"))
        shield_config = env.pop("shield_config", None)
        if shield_config is not None:
            shield_config = registry.shield_config(env["shield"], **shield_config)
        d["hidden"] = tuple(d["hidden"])
        return cls(env=EnvConfig(**env, shield_config=shield_config), **d)
