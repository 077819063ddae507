"""The risk networks' inputs (thesis section 5.4, Fig. 5.1), built on the device for all worlds at once.

Two networks per scene: the *action-based* one reads (s_t, a_t); the *state-based* one is trained on s_{t+1} (the
robot's joints and the moving obstacles one step later) and is fed in three ways:

    A    action network  s_t (robot, obstacles at t), a_t
    B1   state network   s_t: the robot and the obstacles now (the action's effect ignored)
    B2a  state network   the robot at t+1 from the kinematic mapping, the obstacles at t
    B2b  state network   the robot at t+1 from the mapping, the obstacles' forecast at t+1

A state (robot p, v, a and the obstacles' part) enters as the backup policy sees it (`benchmark.envs.kernels.
observe_kernel`: joints normalised to their limits, then the obstacles' observation); the network normalises its
inputs once more with the training data's mean and standard deviation.
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from benchmark.envs import kernels

wp.set_module_options({"enable_backward": False})

VARIANTS = ("A", "B1", "B2a", "B2b")
NETWORKS = ("action", "state")
NETWORK_OF = {"A": "action", "B1": "state", "B2a": "state", "B2b": "state"}
# which robot state and which obstacle state each variant feeds its network: t (now) or t1 (one step later)
_ROBOT_AT = {"A": "t", "B1": "t", "B2a": "t1", "B2b": "t1"}
_OBSTACLES_AT = {"A": "t", "B1": "t", "B2a": "t", "B2b": "t1"}


def check_variant(variant: str) -> str:
    if variant not in VARIANTS:
        raise ValueError(f"unknown risk variant {variant!r}; valid: {', '.join(VARIANTS)}")
    return variant


def input_size(network: str, joints: int, obstacles: int) -> int:
    return 3 * joints + obstacles + (joints if network == "action" else 0)


class StateObserver:
    """(q, qd, qdd, obstacles) -> the state's observation (W, 3 J + M) as the backup policy sees it."""

    def __init__(self, limits, device):
        self.device = wp.get_device(device)
        self._scales = [wp.array(np.asarray(x, np.float32), device=self.device)
                        for x in kernels.observation_scales(limits)]
        self._empty = {}

    def __call__(self, q, qd, qdd, obstacles) -> wp.array:
        W, J = q.shape
        if W not in self._empty:
            self._empty[W] = (wp.zeros((W, 0), dtype=wp.vec3, device=self.device),
                              wp.zeros((W, 0), dtype=wp.float32, device=self.device))
        no_targets, no_moving = self._empty[W]
        moving = no_moving if obstacles is None else obstacles
        out = wp.empty((W, 3 * J + moving.shape[1]), dtype=wp.float32, device=self.device)
        wp.launch(kernels.observe_kernel, dim=W, inputs=[q, qd, qdd, *self._scales, no_targets, no_targets, moving],
                  outputs=[out], device=self.device)
        return out


def network_inputs(variant: str, observe: StateObserver, now: tuple, action, after: tuple) -> torch.Tensor:
    """The input (W, size) of `variant`'s network: now = (q, qd, qdd, obstacles) at t, after = the same at t+1
    (q, qd, qdd from the mapping; obstacles forecast), action (W, J) in [-1, 1]; Warp arrays on one device."""
    check_variant(variant)
    robot = now[:3] if _ROBOT_AT[variant] == "t" else after[:3]
    obstacles = now[3] if _OBSTACLES_AT[variant] == "t" else after[3]
    x = wp.to_torch(observe(*robot, obstacles))
    if NETWORK_OF[variant] == "action":
        x = torch.cat([x, wp.to_torch(action)], dim=1)
    return x


# the network each one trains on: the action network on (s_t, a_t), the state network on the true s_{t+1}
TRAINED_ON = {"action": "A", "state": "B2b"}


def dataset_inputs(variant: str, data: dict, limits, batch: int = 65536) -> np.ndarray:
    """The inputs (n, size) of `variant` for a dataset's tuples (`benchmark.risk.dataset.load`), computed on the
    CPU: as `network_inputs` builds them at run time, the obstacles at t+1 being the true ones."""
    check_variant(variant)
    observe = StateObserver(limits, "cpu")
    robot = ("q", "qd", "qdd") if _ROBOT_AT[variant] == "t" else ("q1", "qd1", "qdd1")
    obstacles = "moving" if _OBSTACLES_AT[variant] == "t" else "moving1"
    out = []
    for i in range(0, data["label"].shape[0], batch):
        f = lambda name: wp.array(np.ascontiguousarray(data[name][i:i + batch]), dtype=wp.float32,  # noqa: E731
                                  device="cpu")
        x = wp.to_torch(observe(*(f(n) for n in robot), f(obstacles))).numpy()
        if NETWORK_OF[variant] == "action":
            x = np.concatenate([x, data["action"][i:i + batch]], axis=1)
        out.append(np.array(x, np.float32))
    return np.concatenate(out)
