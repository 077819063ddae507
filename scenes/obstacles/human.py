"""The human of the human scene (section 4.6): its body only, the joint state of both arms per world.

The scene holds the body: its capsules are part of the scene's kinematic tree, its joint positions feed the
distance checks, and its joint state is the human part of the observation. What moves it is a human agent
(`benchmark.agents.human`: a reaching controller through the human's own kinematic mapping), which writes each
next state with `set_state`. The body therefore never moves by itself (`autonomous = False`).
"""

from __future__ import annotations

import warp as wp

from scenes.obstacles import MovingObstacles, world_mask

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})


@wp.kernel
def _repeat_kernel(q: wp.array2d(dtype=wp.float32), out: wp.array3d(dtype=wp.float32)):
    w, s, j = wp.tid()
    out[w, s, j] = q[w, j]


@wp.kernel
def _zero_rows_kernel(mask: wp.array(dtype=wp.int32), x: wp.array2d(dtype=wp.float32)):
    w, j = wp.tid()
    if mask[w] != 0:
        x[w, j] = 0.0


@wp.kernel
def _human_observation_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                              qdd: wp.array2d(dtype=wp.float32), out: wp.array2d(dtype=wp.float32)):
    w, j = wp.tid()
    n = q.shape[1]
    out[w, j] = q[w, j]
    out[w, n + j] = qd[w, j]
    out[w, 2 * n + j] = qdd[w, j]


class HumanBody(MovingObstacles):
    """The human's arms as a moving obstacle: joint setpoints q, qd, qdd (W, 8), moved by an agent."""

    num_rigid = 0
    autonomous = False

    def __init__(self, scene):
        super().__init__(scene)
        spec = scene.human.robot
        self.limits = spec.limits
        self.num_joints = spec.num_joints
        self.observation_size = 3 * self.num_joints
        shape = (self.num_worlds, self.num_joints)
        self.q, self.qd, self.qdd = (wp.zeros(shape, dtype=wp.float32, device=self.device) for _ in range(3))

    def reset(self, worlds=None):
        """Arms hanging at rest in the given worlds (default all)."""
        mask = world_mask(worlds, self.num_worlds, self.device)
        for x in (self.q, self.qd, self.qdd):
            wp.launch(_zero_rows_kernel, dim=x.shape, inputs=[mask], outputs=[x], device=self.device)

    def set_state(self, q: wp.array, qd: wp.array, qdd: wp.array):
        """The arms' next joint state (W, 8) each, as the agent that moves them computed it."""
        for name, x in (("q", q), ("qd", qd), ("qdd", qdd)):
            if tuple(x.shape) != tuple(self.q.shape):
                raise ValueError(f"human {name}: expected shape {tuple(self.q.shape)}, got {tuple(x.shape)}")
        self.q, self.qd, self.qdd = q, qd, qdd

    def current_joint_poses(self, samples: int) -> wp.array:
        """The current pose repeated for `samples` sample times: (W, samples, 8)."""
        out = wp.empty((self.num_worlds, samples, self.num_joints), dtype=wp.float32, device=self.device)
        wp.launch(_repeat_kernel, dim=out.shape, inputs=[self.q], outputs=[out], device=self.device)
        return out

    def rigid_capsules_at(self, times_ahead):
        raise NotImplementedError("the human has no rigid capsules; use current_joint_poses")

    def observation(self) -> wp.array:
        out = wp.empty((self.num_worlds, self.observation_size), dtype=wp.float32, device=self.device)
        wp.launch(_human_observation_kernel, dim=self.q.shape, inputs=[self.q, self.qd, self.qdd], outputs=[out],
                  device=self.device)
        return out
