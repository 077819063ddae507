"""Moving obstacles of the thesis' scenes (section 4.6, Fig. 4.7), one independent instance per world.

- `Space` (space.py, deterministic): a space station and an asteroid on fixed elliptic orbits around the robot;
  their position at any future time is known exactly.
- `Ball` (ball.py, stochastic): a ball thrown at 6 m/s from a random point on a sphere around the robot, aimed
  at a point of the robot in a random collision-free pose; a new ball once it has missed. Until then its flight
  is ballistic and predictable.
- `HumanBody` (human.py, stochastic): the human model next to the table. The scene holds only its body (the arms'
  joint state); what moves it is a human agent (`benchmark.agents.human`), which writes the next state with
  `HumanBody.set_state`. Its future is not predictable: background rollouts see it where it is now.

Rigid obstacles are capsules (a sphere is a capsule of zero length), given per world and sample time as three
arrays (p0, p1, radius) of shape (W, S, M). All state lives on the scene's device; randomness comes from
per-world counters and the scene's seed, so the same seed gives the same obstacles on every device.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import warp as wp

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})


class MovingObstacles:
    """Interface: `reset(worlds)`, `rigid_capsules_at(times)`, `observation()`; obstacles that move by
    themselves (`autonomous`) also `step(dt)`, the others are moved by an agent."""

    num_rigid = 0  # rigid capsules per world (the human's capsules come from the scene's kinematic tree)
    observation_size = 0
    autonomous = True  # moves by itself in `step(dt)`; False: an agent sets its state

    def __init__(self, scene):
        self.scene = scene
        self.device = scene.device
        self.num_worlds = scene.num_worlds
        self.time = wp.zeros(self.num_worlds, dtype=wp.float32, device=self.device)

    def rigid_capsules_now(self, samples: int):
        return self.rigid_capsules_at(np.zeros(samples))

    def clone(self):
        """An independent copy (every per-world array copied, read-only tables shared): what a forecast steps
        ahead without moving the real obstacles. Stepped with the same random streams, it takes their true
        future; `reseed` it first for a sampled one."""
        twin = copy.copy(self)
        for name, value in vars(self).items():
            if isinstance(value, wp.array) and not name.startswith("_targets"):
                setattr(twin, name, wp.clone(value))
        return twin

    def reseed(self, offset: int):
        """Give a clone other random streams from now on (a stochastic forecast: one sampled future); obstacles
        without randomness (space) ignore it."""


@dataclasses.dataclass
class Forecast:
    """The moving obstacles over a background rollout of `steps` decision steps with `samples` checks each, as
    the environment forecasts them (the shield cannot know what moves them): the rigid capsules at every check
    (p0, p1, radius, each (W, steps * samples, M)), the human's joint positions at every check (W, steps *
    samples, 8), and the obstacles' observation at the start of every step (steps, W, size; index 0: now)."""

    steps: int
    samples: int
    capsules: tuple | None
    human_q: wp.array | None
    observations: wp.array
    deterministic: bool  # the true future (False: one sampled future)


def world_mask(worlds, n: int, device) -> wp.array:
    """(n,) int32 mask with ones at `worlds` (all worlds if None)."""
    mask = np.zeros(n, np.int32)
    if worlds is None:
        mask[:] = 1
    else:
        mask[np.asarray(worlds)] = 1
    return wp.array(mask, dtype=wp.int32, device=device)


KINDS = ("space", "ball", "human")


def make(scene) -> MovingObstacles:
    """The moving obstacles named by the scene's spec ("space", "ball" or "human")."""
    from scenes.obstacles.ball import Ball
    from scenes.obstacles.human import HumanBody
    from scenes.obstacles.space import Space

    kinds = {"space": Space, "ball": Ball, "human": HumanBody}
    if scene.spec.moving not in kinds:
        raise ValueError(f"unknown moving obstacles {scene.spec.moving!r}; valid: {', '.join(kinds)}")
    return kinds[scene.spec.moving](scene)


# rigid capsules per world of each kind (the pair lists need them before any obstacle is built)
NUM_RIGID = {"space": 2, "ball": 1, "human": 0}
