"""`RandomPolicy`: uniform actions in [-1, 1] (the random agent of the thesis' evaluations, Tables 4.2, 4.8)."""

from __future__ import annotations

import numpy as np


class RandomPolicy:
    def __init__(self, num_actions: int, seed: int = 0):
        self.num_actions = num_actions
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs):
        return self.rng.uniform(-1.0, 1.0, (obs.shape[0], self.num_actions)).astype(np.float32)
