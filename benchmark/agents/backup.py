"""`BackupPolicy`: a policy trained on the backup task (section 4.6.1, eq. 4.11; `python -m benchmark.training
--task backup`) as the learned-backup shield's backup (`shields.learned_backup`): an action for any robot state
and obstacle observation, batched over worlds, on the scene's device.

It builds the observation the backup task's environment would (`benchmark.envs.kernels.observe_kernel`: the
joints' setpoints normalised, then the obstacles' part), so that the shield can ask it about states of its
background rollout. The policy file must have been trained on the backup task in this scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import warp as wp

from benchmark.envs import kernels

# the backup policies trained for the moving-obstacle scenes (results/policies/<scene>-backup-s0/)
COMMITTED = Path(__file__).resolve().parents[2] / "results" / "policies"


def default_policy(scene: str) -> Path:
    return COMMITTED / f"{scene}-backup-s0" / "policy.pt"


class BackupPolicy:
    """`policy(q, qd, qdd, obstacles) -> action` (W, J) in [-1, 1], deterministic."""

    def __init__(self, path, scene):
        from benchmark.training import policy_file
        from scenes.arrays import share_torch_stream

        self.path = Path(path) if path else default_policy(scene.name)
        if not self.path.is_file():
            raise ValueError(f"learned_backup: no backup policy file {self.path} for scene {scene.name} (train one: "
                             f"python -m benchmark.training --scene {scene.name} --task backup --shield kinematic "
                             "--episode-seconds 2)")
        share_torch_stream(scene.device)
        self.device = scene.device
        torch_device = "cpu" if not scene.device.is_cuda else f"cuda:{scene.device.ordinal}"
        self.module, self.meta = policy_file.load(self.path, torch_device)
        J = scene.num_joints
        blocks = [("q", J), ("qd", J), ("qdd", J)]
        if scene.moving is not None:
            blocks.append(("moving", scene.moving.observation_size))
        layout = {"scene": scene.name, "joints": list(scene.limits.names), "task": "backup", "targets": None,
                  "blocks": blocks}
        policy_file.check_layout(self.meta, layout, f"backup policy file {self.path}")
        self.dt = float(self.meta["dt"])
        f32 = lambda x: wp.array(np.asarray(x, np.float32), device=self.device)  # noqa: E731
        self._scales = [f32(x) for x in kernels.observation_scales(scene.limits)]
        self._no_targets = None
        self._obs = None

    def observe(self, q, qd, qdd, obstacles) -> wp.array:
        W = q.shape[0]
        if self._obs is None or self._obs.shape[0] != W:
            size = 3 * q.shape[1] + (obstacles.shape[1] if obstacles is not None else 0)
            self._obs = wp.empty((W, size), dtype=wp.float32, device=self.device)
            self._no_targets = wp.zeros((W, 0), dtype=wp.vec3, device=self.device)
            self._no_moving = wp.zeros((W, 0), dtype=wp.float32, device=self.device)
        wp.launch(kernels.observe_kernel, dim=W,
                  inputs=[q, qd, qdd, *self._scales, self._no_targets, self._no_targets,
                          self._no_moving if obstacles is None else obstacles],
                  outputs=[self._obs], device=self.device)
        return self._obs

    def __call__(self, q, qd, qdd, obstacles) -> wp.array:
        obs = self.observe(q, qd, qdd, obstacles)
        with torch.inference_mode():
            action = self.module(wp.to_torch(obs)).clamp(-1.0, 1.0).contiguous()
        return wp.from_torch(action)
