"""A PettingZoo ParallelEnv over one world of a batched environment: one agent per robot (and the human).

Agents are the scene's robots (`iiwa_0` ... `iiwa_2`, `armar6`) and, in the human scene, `human`: the scene's
human agent (`benchmark.agents.human.HumanReachAgent`, by default the trained human of section 4.6), which moves the
human's arms through its kinematic shield in every step that gives no action for `human`; an action given for it
replaces the agent's for that step. With `single_agent=True` the robots are driven as one agent, `robots`, as the
thesis does for two and three arms. Every agent observes the world's full observation (plus, for the human, what
the trained human observes: its joint p, v, a and its target, `HumanReachAgent.observation`) and receives the
shared reward; both views step the same batched core (`benchmark.envs.BatchedEnv` with one world).
"""

from __future__ import annotations

import functools

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from benchmark.envs.core import make_env


class SceneParallelEnv(ParallelEnv):
    metadata = {"name": "shieldbench_v0", "render_modes": []}

    def __init__(self, scene: str = "two_iiwas", task: str = "reach", targets: str = "single",
                 shield: str = "kinematic", seed: int = 0, single_agent: bool = False, **options):
        self._env = make_env(scene, task=task, targets=targets, shield=shield, num_worlds=1, seed=seed, **options)
        scene_obj = self._env.scene
        self._slices = {"robots": slice(0, scene_obj.num_joints)} if single_agent else \
            {a.name: a.joints for a in scene_obj.agents}
        # a task's own action components a_Ta (section 5.4; basketball: the ball's exit speed) belong to the robot
        # whose joints come last: its action is its joints' actions, then a_Ta
        last = next(a for a, cols in self._slices.items() if cols.stop == scene_obj.num_joints)
        self._slices[last] = slice(self._slices[last].start, self._env.num_actions)
        self._human = scene_obj.human is not None
        if self._human:
            self._slices["human"] = None
        self.possible_agents = list(self._slices)
        self.agents = []
        self._seed = seed

    def _set_human_action(self, action: np.ndarray | None):
        """The human's next action (8,) in [-1, 1], replacing the human agent's own; None: the agent's own."""
        import warp as wp

        self._env.human_action = None if action is None else \
            wp.array(np.asarray(action, np.float32).reshape(1, -1), device=self._env.device)

    @functools.lru_cache(maxsize=None)  # noqa: B019 - spaces must be the same object every call (PettingZoo)
    def observation_space(self, agent):
        size = self._env.observation_size + (self._env.human.observation().shape[1] if agent == "human" else 0)
        return gymnasium.spaces.Box(-np.inf, np.inf, (size,), np.float32)

    @functools.lru_cache(maxsize=None)  # noqa: B019
    def action_space(self, agent):
        n = self._env.scene.num_human_joints if agent == "human" else \
            self._slices[agent].stop - self._slices[agent].start
        return gymnasium.spaces.Box(-1.0, 1.0, (n,), np.float32)

    def _observations(self, obs):
        obs = obs.numpy()[0].astype(np.float32)
        out = {}
        for agent in self.agents:
            if agent == "human":
                out[agent] = np.concatenate([obs, self._env.human.observation().numpy()[0]])
            else:
                out[agent] = obs.copy()
        return out

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._env.rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        if self._human:
            self._set_human_action(None)
        obs = self._env.reset()
        return self._observations(obs), {a: {} for a in self.agents}

    def step(self, actions):
        if not self.agents:
            raise RuntimeError("step() after the episode ended: call reset()")
        robot = np.zeros((1, self._env.num_actions), np.float32)
        if self._human:
            self._set_human_action(None)  # the human agent's own action unless `human` acts
        for agent, action in actions.items():
            if agent not in self.agents:
                raise ValueError(f"unknown or finished agent {agent!r}; active agents: {self.agents}")
            a = np.asarray(action, np.float32)
            if agent == "human":
                self._set_human_action(a)
            else:
                robot[0, self._slices[agent]] = a
        obs, reward, terminated, truncated, info = self._env.step(robot)
        term = bool(terminated.numpy()[0])
        trunc = bool(truncated.numpy()[0])
        if info["episodes"]:
            episode = info["episodes"][0]
            observations = {a: self.observation_space(a).sample() * 0 for a in self.agents}
        else:
            episode = None
            observations = self._observations(obs)
        r = float(reward.numpy()[0])
        rewards = {a: r for a in self.agents}
        terminations = {a: term for a in self.agents}
        truncations = {a: trunc for a in self.agents}
        infos = {a: ({} if episode is None else {"episode": episode}) for a in self.agents}
        if term or trunc:
            self.agents = []
        return observations, rewards, terminations, truncations, infos


def make_parallel_env(scene: str = "two_iiwas", **options) -> SceneParallelEnv:
    return SceneParallelEnv(scene, **options)
