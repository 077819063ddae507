"""`BangBangPolicy`: an adversarial agent for the braking shield's certified check (section 4.5).

Every action is +-1 (full acceleration range, eq. 4.8), so the rollouts are as fast and as jerky as the limits
allow; each joint starts with a random sign and flips it with probability `flip` per step (15 %)."""

from __future__ import annotations

import numpy as np


class BangBangPolicy:
    def __init__(self, num_actions: int, seed: int = 0, flip: float = 0.15):
        if not 0.0 <= flip <= 1.0:
            raise ValueError(f"flip: a probability in [0, 1], got {flip!r}")
        self.num_actions = num_actions
        self.flip = float(flip)
        self.rng = np.random.default_rng(seed)
        self.sign = None

    def __call__(self, obs):
        w = obs.shape[0]
        if self.sign is None or self.sign.shape[0] != w:
            self.sign = self.rng.choice(np.array([-1.0, 1.0], np.float32), (w, self.num_actions))
        else:
            flips = self.rng.random((w, self.num_actions)) < self.flip
            self.sign = np.where(flips, -self.sign, self.sign).astype(np.float32)
        return self.sign.copy()
