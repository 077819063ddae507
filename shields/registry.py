"""Shields by name. A shield is built for a scene and has `reset(q, qd, qdd, worlds)` and
`filter(state, action) -> (executed_action, adjusted (W,), info)`, where info["qdd_next"] holds the next
acceleration setpoints (W, J) to execute."""

from __future__ import annotations

import numpy as np
import warp as wp

from shields.kinematic import KinematicShield


class KinematicOnly:
    """The kinematic action mapping alone (no collision avoidance): every action is executed through it."""

    name = "kinematic"

    def __init__(self, scene, dt: float = 0.1):
        self.scene = scene
        self.kinematic = KinematicShield(scene.limits, dt, device=scene.device, dtype=np.float32)

    def reset(self, q, qd=None, qdd=None, worlds=None):
        pass

    def filter(self, state, action):
        q, qd, qdd = state
        qdd_next = self.kinematic.next_acceleration(action, q, qd, qdd)
        return action, wp.zeros(q.shape[0], dtype=wp.int32, device=self.kinematic.device), {"qdd_next": qdd_next}


def _braking(scene, dt=0.1, **options):
    from shields.braking import BrakingShield

    return BrakingShield(scene, dt=dt, **options)


def _none(scene, dt=0.1, **options):
    from baselines.none import NoShield

    return NoShield(scene, dt=dt)


def _qp(scene, dt=0.1, **options):
    from baselines.qp import QPSafetyLayer

    return QPSafetyLayer(scene, dt=dt, **options)


def _penalty(kind):
    def build(scene, dt=0.1, **options):
        from baselines.penalties import HardPenalty, SoftPenalty

        return (SoftPenalty if kind == "soft" else HardPenalty)(scene, dt=dt)

    return build


SHIELDS = {"none": _none, "kinematic": lambda scene, dt=0.1, **o: KinematicOnly(scene, dt), "qp": _qp,
           "braking": _braking, "penalty_soft": _penalty("soft"), "penalty_hard": _penalty("hard")}


def make_shield(name: str, scene, dt: float = 0.1, **options):
    """The shield `name` for `scene`; an unknown name lists the valid ones."""
    if name not in SHIELDS:
        raise ValueError(f"unknown shield {name!r}; valid shields: {', '.join(SHIELDS)}")
    return SHIELDS[name](scene, dt=dt, **options)
