"""Training task agents with PPO (rsl-rl's `OnPolicyRunner`) behind the shields, and trained policies as files.

- `TrainConfig` (config.py): the environment, the PPO settings and the training budget;
- `train` (trainer.py): a run directory with the config and provenance, TensorBoard logs, checkpoints (resumable),
  and the exported policy;
- `policy_file` (policy_file.py): the exported policy, a TorchScript actor with its observation layout, scene,
  task, shield, dt and provenance inside, loadable as an agent (`benchmark.agents.ppo.PPOPolicy`).
"""

from benchmark.training.config import TrainConfig, training_bookkeeping
from benchmark.training.trainer import TrainResult, train

__all__ = ["TrainConfig", "TrainResult", "train", "training_bookkeeping"]
