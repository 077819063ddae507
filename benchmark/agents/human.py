"""The human agent of the human scene (section 4.6): moves the scene's `HumanBody` towards random targets.

Two controllers, both through the human's own kinematic mapping (chapter 3: every motion keeps the human's
position, velocity, acceleration and jerk limits, those of robots/human/limits.toml, like ARMAR-6's joints), both
random through their targets (`benchmark.agents.human_task`: per world a goal pose of both arms in a
forward-reaching part of their range of motion, so the hands move over the table towards the robot, and one arm
whose finger tip at that pose is the target point):

- "trained" (the default, as in the thesis): a policy trained with PPO to reach the target point
  (`python -m benchmark.training.human`), the committed one in `results/policies/human-reach-s0/policy.pt`
  (TRAINED_POLICY); its observation is the human's joint p, v, a and the target; a new target once the arm's tip
  is within the reach radius of it, or after a time-out. The policy runs on the body's device for all worlds.
- "scripted": a PD law in joint space towards the goal pose, turned into an action in [-1, 1]; a new target once
  the arms have arrived (joints within ARRIVED) or after a time-out.

A caller may replace the controller's action through `step(..., action=...)`, as the PettingZoo view does for its
`human` agent (whose observation is `observation()`, what the trained policy sees).
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import warp as wp

from benchmark.agents.human_task import REACH_HIGH, REACH_LOW, TARGET_TIMEOUT, HumanReachTask
from shields.kinematic import KinematicShield

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

KP, KD = 25.0, 9.0  # desired acceleration = KP (target - q) - KD qd (1/s^2, 1/s): about critically damped
ARRIVED = 0.05  # rad and rad/s: a target counts as reached (scripted)
HUMAN_POLICIES = ("trained", "scripted")
DEFAULT_POLICY = "trained"
TRAINED_POLICY = Path(__file__).resolve().parents[2] / "results" / "policies" / "human-reach-s0" / "policy.pt"

__all__ = ["ARRIVED", "DEFAULT_POLICY", "HUMAN_POLICIES", "KD", "KP", "REACH_HIGH", "REACH_LOW", "TARGET_TIMEOUT",
           "TRAINED_POLICY", "HumanReachAgent", "scripted_action"]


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


def scripted_action(kinematic: KinematicShield, q, qd, qdd, goal_q) -> wp.array:
    """The scripted reaching controller's action (W, 8) in [-1, 1]: the PD law towards goal_q, mapped into the
    kinematic mapping's range of next accelerations."""
    lo, hi = kinematic.bounds(q, qd, qdd)
    action = wp.empty_like(q)
    wp.launch(_reach_action_kernel, dim=q.shape, inputs=[q, qd, goal_q, lo, hi], outputs=[action],
              device=q.device)
    return action


class HumanReachAgent:
    """Drives a `scenes.obstacles.human.HumanBody` (W worlds) through the human's kinematic mapping.

    policy: "trained" (default; `policy_path` another policy file of `python -m benchmark.training.human`) or
    "scripted" (see the module's docstring)."""

    def __init__(self, body, dt: float = 0.1, seed: int = 0, policy: str = DEFAULT_POLICY,
                 policy_path: str | Path | None = None):
        if policy not in HUMAN_POLICIES:
            raise ValueError(f"unknown human policy {policy!r}; valid human policies: {', '.join(HUMAN_POLICIES)}")
        self.body = body
        self.device = body.device
        self.dt = float(dt)
        self.seed = int(seed)
        self.policy = policy
        self.num_worlds, self.num_joints = body.num_worlds, body.num_joints
        if self.num_joints != 2 * len(REACH_LOW):
            raise ValueError(f"the human reaching controller drives 2 arms x {len(REACH_LOW)} joints, the body has "
                             f"{self.num_joints}")
        self.kinematic = KinematicShield(body.limits, dt, device=self.device, dtype=np.float32)
        self.task = HumanReachTask(self.num_worlds, self.dt, self.seed, self.device)
        self.target = self.task.goal_q  # the scripted controller's joint targets (W, 8)
        self.age = self.task.age
        self.need = self.task.need
        self._module = None
        if policy == "trained":
            self.policy_path = Path(TRAINED_POLICY if policy_path is None else policy_path)
            self._module = self._load(self.policy_path)

    def _load(self, path: Path):
        from benchmark.training import policy_file
        from scenes.arrays import share_torch_stream

        if not path.is_file():
            raise ValueError(f"human policy 'trained': no policy file {path} (train one with `python -m "
                             "benchmark.training.human`, or use the scripted human)")
        share_torch_stream(self.device)  # the policy reads the observations Warp writes: one stream, in order
        torch_device = f"cuda:{self.device.ordinal}" if self.device.is_cuda else "cpu"
        module, meta = policy_file.load(path, torch_device)
        policy_file.check_layout(meta, self.task.observation_layout, f"human policy file {path}")
        if abs(float(meta["dt"]) - self.dt) > 1e-9:
            raise ValueError(f"human policy file {path}: trained for decisions every {meta['dt']} s, the human moves "
                             f"every {self.dt} s (use the scripted human at this dt)")
        return module

    def clone(self, body):
        """An independent copy that moves `body` (a clone of this agent's body): the same policy, the targets' state
        copied, the same random streams (a deterministic forecast steps it to the true future)."""
        twin = copy.copy(self)
        twin.body, twin.task = body, self.task.clone()
        twin.target, twin.age, twin.need = twin.task.goal_q, twin.task.age, twin.task.need
        return twin

    def reseed(self, offset: int):
        """Other random targets from the next one on (a stochastic forecast: one sampled future)."""
        self.task.seed = (self.task.seed + int(offset)) % 2**31

    def reset(self, worlds=None):
        """A fresh target in the given worlds (default all); the body itself is reset by the scene first."""
        self.task.request(worlds)
        self.task.new_targets(self.body.q)

    def observation(self) -> wp.array:
        """What the trained human observes (W, 35): its joint p, v, a (normalised) and its target
        (`benchmark.agents.human_task.OBSERVATION_BLOCKS`); one buffer, rewritten by each call."""
        body = self.body
        return self.task.observe(body.q, body.qd, body.qdd)

    def scripted_action(self) -> wp.array:
        """The scripted controller's action (W, 8) in [-1, 1] for the body's current state."""
        body = self.body
        return scripted_action(self.kinematic, body.q, body.qd, body.qdd, self.task.goal_q)

    def trained_action(self) -> wp.array:
        """The trained policy's action (W, 8) in [-1, 1] for the body's current state (deterministic)."""
        import torch

        if self._module is None:
            raise ValueError("this human agent is scripted: it holds no trained policy")
        with torch.inference_mode():
            action = self._module(wp.to_torch(self.observation())).clamp(-1.0, 1.0).contiguous()
        return wp.from_torch(action)

    def action(self) -> wp.array:
        """The controller's own action for the body's current state."""
        return self.trained_action() if self.policy == "trained" else self.scripted_action()

    def step(self, dt: float, action=None, samples: int = 0):
        """One decision step of the human: `action` (W, 8) in [-1, 1] (default: the controller's own)
        through the human's kinematic mapping; the body gets the next state. With `samples` > 0, returns the
        body's joint positions at t = dt k / samples, k = 1..samples, of this step (W, samples, 8), so that a
        judge sees the human where it is between decisions."""
        if abs(dt - self.dt) > 1e-12:
            raise ValueError(f"the human moves in decision steps of {self.dt} s, got {dt}")
        body = self.body
        if action is None:
            action = self.action()
        qdd_next = self.kinematic.next_acceleration(action, body.q, body.qd, body.qdd)
        poses = self.kinematic.interpolate(body.q, body.qd, body.qdd, qdd_next, samples)[0] if samples else None
        body.set_state(*self.kinematic.step(body.q, body.qd, body.qdd, qdd_next))
        if self.policy == "trained":
            self.task.progress(body.q, float(dt))
        else:
            wp.launch(_arrival_kernel, dim=self.num_worlds,
                      inputs=[body.q, body.qd, self.task.goal_q, self.task.age, float(dt)], outputs=[self.task.need],
                      device=self.device)
        self.task.new_targets(body.q)
        return poses
