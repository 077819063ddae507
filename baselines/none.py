"""The unprotected reference: actions mapped onto the static acceleration range [a_min, a_max].

No kinematic bounds, no collision checks: jerk, velocity and position limits can be violated and the robot can
collide. It shows what the shields prevent.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from shields.base import ShieldConfig, ShieldResult, accept_every_start

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})


@wp.kernel
def _static_mapping_kernel(action: wp.array2d(dtype=wp.float32), a_min: wp.array(dtype=wp.float32),
                           a_max: wp.array(dtype=wp.float32), qdd_next: wp.array2d(dtype=wp.float32)):
    w, j = wp.tid()
    m = action[w, j]
    if wp.isnan(m):
        m = 0.0
    m = wp.clamp(m, -1.0, 1.0)
    qdd_next[w, j] = a_min[j] + 0.5 * (1.0 + m) * (a_max[j] - a_min[j])


class NoShield:
    """`filter` maps each action to a_min + (1 + a) / 2 (a_max - a_min); nothing is ever adjusted."""

    name = "none"
    penalty = None

    def __init__(self, scene, dt: float = 0.1, config: ShieldConfig | None = None):
        self.scene = scene
        self.config = config or ShieldConfig()
        self.dt = dt
        self.device = scene.device
        self._a_min = wp.array(scene.limits.acceleration_min.astype(np.float32), device=self.device)
        self._a_max = wp.array(scene.limits.acceleration_max.astype(np.float32), device=self.device)

    def reset(self, q, qd=None, qdd=None, worlds=None):
        pass

    def accepts_start(self, q, worlds=None) -> np.ndarray:
        return accept_every_start(q, worlds)

    def filter(self, state, action) -> ShieldResult:
        q = state[0]
        qdd_next = wp.empty(q.shape, dtype=wp.float32, device=self.device)
        wp.launch(_static_mapping_kernel, dim=q.shape, inputs=[action, self._a_min, self._a_max],
                  outputs=[qdd_next], device=self.device)
        return ShieldResult(action, wp.zeros(q.shape[0], dtype=wp.int32, device=self.device), qdd_next)
