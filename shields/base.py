"""The one interface every shield and baseline implements (as Newton keeps one `SolverBase` for its solvers).

A shield is built for a scene (`scenes.make(...)`), batched over the scene's worlds, on the scene's device. Per
decision step the environment hands it the current setpoints and the policy's actions; it returns what is
executed. The kinematic mapping (chapter 3) is part of every shield's answer: `qdd_next` is always an
acceleration the environment can step with directly, so no shield needs the environment and none imports it.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np
import warp as wp


@dataclasses.dataclass(frozen=True)
class ShieldConfig:
    """Options of a shield without any (none, kinematic, the penalties); shields with options subclass it. The
    registry (`benchmark.registry`) keeps each shield's default config; a run's config hash includes it."""


@dataclasses.dataclass
class ShieldResult:
    """What a shield decided for one decision step of W worlds (all arrays on the scene's device).

    action: the executed actions (W, J) in [-1, 1] (the policy's where nothing was adjusted);
    adjusted: (W,) int32, 1 where the shield replaced the policy's action (the action adjustment rate's count);
    qdd_next: (W, J) float32, the next acceleration setpoints to step with (constant jerk over the step);
    info: shield-specific extras (e.g. the braking shield's `reason`, `min_distance`, `braking_time`)."""

    action: wp.array
    adjusted: wp.array
    qdd_next: wp.array
    info: dict = dataclasses.field(default_factory=dict)


@runtime_checkable
class Shield(Protocol):
    """`reset` checks (and may refuse, with a ValueError naming the world) the start states of the given worlds,
    `accepts_start` says beforehand which it would accept; `filter` decides one step. `name` is the registry name; `penalty` is None, or "soft"/"hard" for the
    training-time reward-penalty baselines, which the environment applies to the reward."""

    name: str
    penalty: str | None

    def reset(self, q: wp.array, qd: wp.array | None = None, qdd: wp.array | None = None,
              worlds=None) -> None: ...

    def accepts_start(self, q: wp.array, worlds=None) -> np.ndarray:
        """(len(worlds),) bool: whether a start at rest in pose q (W, J) would pass `reset` (the environment
        draws new start poses for the worlds it refuses)."""
        ...

    def filter(self, state: tuple[wp.array, wp.array, wp.array], action: wp.array) -> ShieldResult: ...


def accept_every_start(q, worlds=None) -> np.ndarray:
    """`accepts_start` of a shield that checks nothing at reset (none, kinematic, the penalties)."""
    n = q.shape[0] if worlds is None else len(np.atleast_1d(np.asarray(worlds)))
    return np.ones(n, bool)
