"""Agents: policies are plain callables from an observation (W, obs_size) to actions (W, J) in [-1, 1].

- `RandomPolicy` (random.py): uniform actions, the random agent of the thesis' evaluations;
- `ScriptedReach` (scripted.py): a joint-space reaching controller, no training;
- `BangBangPolicy` (adversarial.py): actions at +-1 with random sign flips (15 % per step), an adversary for
  the braking shield's certified check;
- `HumanReachAgent` (human.py): what moves the human of the human scene: the trained human (section 4.6, PPO on
  `benchmark.envs.human_reach`, `python -m benchmark.training.human`) or the scripted reaching controller.
- `PPOPolicy` (ppo.py): a policy trained by `shieldbench train`, from its exported file ("ppo:PATH").
"""

from benchmark.agents.adversarial import BangBangPolicy
from benchmark.agents.human import HumanReachAgent
from benchmark.agents.random import RandomPolicy
from benchmark.agents.scripted import ScriptedReach, arm_joints
from benchmark.registry import POLICIES, check_policy


def make_policy(name: str, env, seed: int = 0):
    """The task policy `name` (one of `benchmark.registry.POLICIES`, or "ppo:PATH") for a batched environment."""
    if name == "random":
        return RandomPolicy(env.num_actions, seed)
    if name == "bang_bang":
        return BangBangPolicy(env.num_actions, seed)
    if name == "scripted_reach":
        return ScriptedReach(env)
    check_policy(name)  # a clear error for unknown names and missing files
    from benchmark.agents.ppo import PPOPolicy, policy_path

    return PPOPolicy(policy_path(name), env)


__all__ = [
    "POLICIES",
    "BangBangPolicy",
    "HumanReachAgent",
    "RandomPolicy",
    "ScriptedReach",
    "arm_joints",
    "make_policy",
]
