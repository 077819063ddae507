"""Batched environments on the scenes (`make_env`, `EnvConfig`), their finished episodes, and the agent APIs
over them: PettingZoo's ParallelEnv (parallel.py) and rsl-rl's VecEnv (rsl.py, imported on use: it needs
rsl-rl)."""

from benchmark.envs.config import EnvConfig
from benchmark.envs.core import BatchedEnv, make_env
from benchmark.envs.episodes import COLLISION_CATEGORIES, Episode, Episodes

__all__ = ["COLLISION_CATEGORIES", "BatchedEnv", "EnvConfig", "Episode", "Episodes",
           "make_env"]
