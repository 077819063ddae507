"""The human agent of the human scene (section 4.6): moves the scene's `HumanBody` towards random targets.

The controller is scripted (a trained human policy can replace its action through `step(..., action=...)`, as
the PettingZoo view does): per world, a target joint configuration drawn uniformly from a forward-reaching part
of the arms' range of motion (so the hands move over the table, towards the robot), a PD law in joint space
turned into an action in [-1, 1] of the human's own kinematic mapping (chapter 3), and a new target once the
arms have arrived or after a time-out. The motion therefore respects the human's velocity, acceleration and jerk
limits, and is random.
"""

from __future__ import annotations

import numpy as np
import warp as wp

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


class HumanReachAgent:
    """Drives a `scenes.obstacles.human.HumanBody` (W worlds) through the human's kinematic mapping."""

    def __init__(self, body, dt: float = 0.1, seed: int = 0):
        self.body = body
        self.device = body.device
        self.dt = float(dt)
        self.seed = int(seed)
        self.num_worlds, self.num_joints = body.num_worlds, body.num_joints
        if self.num_joints != 2 * len(REACH_LOW):
            raise ValueError(f"the human reaching controller drives 2 arms x {len(REACH_LOW)} joints, the body has "
                             f"{self.num_joints}")
        self.kinematic = KinematicShield(body.limits, dt, device=self.device, dtype=np.float32)
        shape = (self.num_worlds, self.num_joints)
        self.target = wp.zeros(shape, dtype=wp.float32, device=self.device)
        self.age = wp.zeros(self.num_worlds, dtype=wp.float32, device=self.device)
        self.need = wp.ones(self.num_worlds, dtype=wp.int32, device=self.device)
        self._counter = wp.zeros(self.num_worlds, dtype=wp.int32, device=self.device)
        self._low = wp.array(np.tile(REACH_LOW, 2).astype(np.float32), device=self.device)
        self._high = wp.array(np.tile(REACH_HIGH, 2).astype(np.float32), device=self.device)

    def reset(self, worlds=None):
        """A fresh target in the given worlds (default all); the body itself is reset by the scene."""
        mask = np.zeros(self.num_worlds, np.int32)
        mask[slice(None) if worlds is None else np.asarray(worlds)] = 1
        wp.copy(self.need, wp.array(mask, dtype=wp.int32, device=self.device))
        self._new_targets()

    def _new_targets(self):
        wp.launch(_targets_kernel, dim=self.num_worlds,
                  inputs=[self.seed, self._counter, self.need, self._low, self._high],
                  outputs=[self.target, self.age], device=self.device)

    def scripted_action(self) -> wp.array:
        """The reaching controller's action (W, 8) in [-1, 1] for the body's current state."""
        body = self.body
        lo, hi = self.kinematic.bounds(body.q, body.qd, body.qdd)
        action = wp.empty_like(body.q)
        wp.launch(_reach_action_kernel, dim=body.q.shape, inputs=[body.q, body.qd, self.target, lo, hi],
                  outputs=[action], device=self.device)
        return action

    def step(self, dt: float, action=None, samples: int = 0):
        """One decision step of the human: `action` (W, 8) in [-1, 1] (default: the scripted controller's)
        through the human's kinematic mapping; the body gets the next state. With `samples` > 0, returns the
        body's joint positions at t = dt k / samples, k = 1..samples, of this step (W, samples, 8), so that a
        judge sees the human where it is between decisions."""
        if abs(dt - self.dt) > 1e-12:
            raise ValueError(f"the human moves in decision steps of {self.dt} s, got {dt}")
        body = self.body
        if action is None:
            action = self.scripted_action()
        qdd_next = self.kinematic.next_acceleration(action, body.q, body.qd, body.qdd)
        poses = self.kinematic.interpolate(body.q, body.qd, body.qdd, qdd_next, samples)[0] if samples else None
        body.set_state(*self.kinematic.step(body.q, body.qd, body.qdd, qdd_next))
        wp.launch(_arrival_kernel, dim=self.num_worlds, inputs=[body.q, body.qd, self.target, self.age, float(dt)],
                  outputs=[self.need], device=self.device)
        self._new_targets()
        return poses
