"""Data-based risk estimators (thesis chapter 5): networks that predict whether the learned backup's background
rollout (section 4.6) would collide, trained on data from those very rollouts, and what the thesis does with them.

- `dataset`: tuples (s_t, a_t, s_{t+1}, q) from batched rollouts of the committed backup policies (section 5.3.1),
  in chunks on disk with their provenance, resumable;
- `features`: the networks' inputs for the variants A, B1, B2a, B2b (section 5.4);
- `network`: the MLP [512, 256, 128] with a sigmoid output, its self-describing file, and `RiskEstimator`, the
  batched inference the risk shield (`shields.risk`) calls;
- `training`: supervised training with a weighted cross-entropy and oversampled q = 1 (section 5.3.2), held-out
  accuracy, precision and recall;
- `study`: the threshold calibrated to an initial adjustment rate, Figure 5.3's sweep, Table 5.4's cost.
"""

from benchmark.risk.features import NETWORK_OF, VARIANTS

__all__ = ["NETWORK_OF", "VARIANTS"]
