"""Reward-penalty baselines (training-time, section 3.5.1, Table 3.1): actions unshielded (static range, as
`none`), the reward reduced instead. The environment applies the penalty named by the shield's `penalty`
attribute (benchmark.envs.tasks):
- "soft": reduced once a position or velocity passes 50 % of its limit, and by COLLISION_PENALTY on a collision;
- "hard": the reward is zeroed (velocity task) or -1 (reach task) on any limit violation or collision.
"""

from baselines.none import NoShield


class SoftPenalty(NoShield):
    name = "penalty_soft"
    penalty = "soft"


class HardPenalty(NoShield):
    name = "penalty_hard"
    penalty = "hard"
