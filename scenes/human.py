"""The stochastic human of the human scene: both arms reach for random targets through their own kinematic shield.

The controller is scripted (a trained human policy can replace it later through the same `action` hook): per
world, a target joint configuration drawn uniformly from a forward-reaching part of the arms' range of motion
(so the hands move over the table, towards the robot), a PD law in joint space turned into an action in
[-1, 1] of the human's kinematic shield, and a new target once the arms have arrived or after a time-out. The
motion therefore respects the human's velocity, acceleration and jerk limits, and is random.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from scenes.obstacles import MovingObstacles, _mask
from shields.kinematic import KinematicShield

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

# Forward-reaching targets per arm joint (rad): flexion, adduction, rotation, elbow (human.urdf conventions).
REACH_LOW = (0.2, -0.6, -0.6, 0.0)
REACH_HIGH = (1.9, 0.3, 0.8, 1.6)
KP, KD = 25.0, 9.0  # desired acceleration = KP (target - q) - KD qd (1/s^2, 1/s): about critically damped
ARRIVED = 0.05  # rad and rad/s: a target counts as reached
TARGET_TIMEOUT = 4.0  # s


@wp.kernel
def _targets_kernel(seed: int, counter: wp.array(dtype=wp.int32), need: wp.array(dtype=wp.int32),
                    low: wp.array(dtype=wp.float32), high: wp.array(dtype=wp.float32),
                    target: wp.array2d(dtype=wp.float32), age: wp.array(dtype=wp.float32)):
    w = wp.tid()
    if need[w] == 0:
        return
    state = wp.rand_init(seed, w * 15485863 + counter[w])
    counter[w] = counter[w] + 1
    for j in range(target.shape[1]):
        target[w, j] = low[j] + wp.randf(state) * (high[j] - low[j])
    age[w] = 0.0
    need[w] = 0


@wp.kernel
def _reach_action_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                         target: wp.array2d(dtype=wp.float32), lo: wp.array2d(dtype=wp.float32),
                         hi: wp.array2d(dtype=wp.float32), action: wp.array2d(dtype=wp.float32)):
    w, j = wp.tid()
    desired = KP * (target[w, j] - q[w, j]) - KD * qd[w, j]
    width = wp.max(hi[w, j] - lo[w, j], 1.0e-6)
    action[w, j] = wp.clamp(2.0 * (desired - lo[w, j]) / width - 1.0, -1.0, 1.0)


@wp.kernel
def _arrival_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                    target: wp.array2d(dtype=wp.float32), age: wp.array(dtype=wp.float32), dt: float,
                    need: wp.array(dtype=wp.int32)):
    w = wp.tid()
    age[w] = age[w] + dt
    arrived = int(1)
    for j in range(q.shape[1]):
        if wp.abs(target[w, j] - q[w, j]) > ARRIVED or wp.abs(qd[w, j]) > ARRIVED:
            arrived = 0
    if arrived == 1 or age[w] > TARGET_TIMEOUT:
        need[w] = 1


@wp.kernel
def _repeat_kernel(q: wp.array2d(dtype=wp.float32), out: wp.array3d(dtype=wp.float32)):
    w, s, j = wp.tid()
    out[w, s, j] = q[w, j]


class Human(MovingObstacles):
    """The human's arms as a moving obstacle (its capsules are part of the scene's kinematic tree)."""

    num_rigid = 0

    def __init__(self, scene, dt: float = 0.1):
        super().__init__(scene)
        spec = scene.human.robot
        self.num_joints = spec.num_joints
        self.observation_size = 3 * self.num_joints
        self.shield = KinematicShield(spec.limits, dt, device=self.device, dtype=np.float32)
        shape = (self.num_worlds, self.num_joints)
        self.q, self.qd, self.qdd = (wp.zeros(shape, dtype=wp.float32, device=self.device) for _ in range(3))
        self.target = wp.zeros(shape, dtype=wp.float32, device=self.device)
        self.age = wp.zeros(self.num_worlds, dtype=wp.float32, device=self.device)
        self.need = wp.ones(self.num_worlds, dtype=wp.int32, device=self.device)
        self._counter = wp.zeros(self.num_worlds, dtype=wp.int32, device=self.device)
        per_arm = self.num_joints // 2
        self._low = wp.array(np.tile(REACH_LOW, 2)[:self.num_joints].astype(np.float32), device=self.device)
        self._high = wp.array(np.tile(REACH_HIGH, 2)[:self.num_joints].astype(np.float32), device=self.device)
        assert per_arm == len(REACH_LOW), "the controller's reach ranges are per arm joint"
        self.action = None  # a policy may set this hook: callable(human) -> (W, 8) actions

    def reset(self, worlds=None):
        """Arms hanging at rest, and a fresh target, in the given worlds."""
        mask = _mask(worlds, self.num_worlds, self.device)
        for x in (self.q, self.qd, self.qdd):
            wp.launch(_zero_rows_kernel, dim=x.shape, inputs=[mask], outputs=[x], device=self.device)
        wp.copy(self.need, mask)
        self._new_targets()

    def _new_targets(self):
        wp.launch(_targets_kernel, dim=self.num_worlds,
                  inputs=[self.scene.seed, self._counter, self.need, self._low, self._high],
                  outputs=[self.target, self.age], device=self.device)

    def scripted_action(self) -> wp.array:
        lo, hi = self.shield.bounds(self.q, self.qd, self.qdd)
        action = wp.empty_like(self.q)
        wp.launch(_reach_action_kernel, dim=self.q.shape, inputs=[self.q, self.qd, self.target, lo, hi],
                  outputs=[action], device=self.device)
        return action

    def step(self, dt: float):
        if abs(dt - self.shield.dt) > 1e-12:
            raise ValueError(f"the human moves in decision steps of {self.shield.dt} s, got {dt}")
        action = self.scripted_action() if self.action is None else self.action(self)
        qdd_next = self.shield.next_acceleration(action, self.q, self.qd, self.qdd)
        self.q, self.qd, self.qdd = self.shield.step(self.q, self.qd, self.qdd, qdd_next)
        wp.launch(_arrival_kernel, dim=self.num_worlds, inputs=[self.q, self.qd, self.target, self.age, float(dt)],
                  outputs=[self.need], device=self.device)
        self._new_targets()

    def current_joint_poses(self, samples: int) -> wp.array:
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
