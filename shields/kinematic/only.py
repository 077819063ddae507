"""The kinematic action mapping alone, as a shield (`kinematic` on the leaderboard): every action goes through
the mapping of chapter 3, so no joint limit is ever exceeded, but nothing avoids collisions."""

from __future__ import annotations

import numpy as np
import warp as wp

from shields.base import ShieldConfig, ShieldResult, accept_every_start
from shields.kinematic.shield import KinematicShield


class KinematicOnly:
    name = "kinematic"
    penalty = None

    def __init__(self, scene, dt: float = 0.1, config: ShieldConfig | None = None):
        self.scene = scene
        self.config = config or ShieldConfig()
        self.kinematic = KinematicShield(scene.limits, dt, device=scene.device, dtype=np.float32)

    def reset(self, q, qd=None, qdd=None, worlds=None):
        pass

    def accepts_start(self, q, worlds=None) -> np.ndarray:
        return accept_every_start(q, worlds)

    def filter(self, state, action) -> ShieldResult:
        q, qd, qdd = state
        qdd_next = self.kinematic.next_acceleration(action, q, qd, qdd)
        return ShieldResult(action, wp.zeros(q.shape[0], dtype=wp.int32, device=self.kinematic.device), qdd_next)
