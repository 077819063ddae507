"""Finished episodes: per-episode metrics (section 4.5.3 and Tables 4.2-4.8), as arrays (`Episodes`) with
one `Episode` view per row built on demand."""

from __future__ import annotations

import dataclasses

import numpy as np

COLLISION_CATEGORIES = ("self", "static", "moving")


@dataclasses.dataclass
class Episode:
    """Metrics of one finished episode (one world)."""

    world: int
    seconds: float
    reward: float
    targets_per_second: float
    targets_per_second_per_arm: list
    closest_distance: float  # m, over all categories, judged poses (actual positions under dynamic fidelity)
    closest_per_category: dict  # category -> m (1000 m where the scene has no pair of that category)
    adjustment_rate: float
    collision: dict  # category -> bool
    torque_violation: bool  # a drive asked for more than tau_max (dynamic) or the setpoints need more (kinematic)
    torque_saturation_rate: float | None  # share of steps in which a drive saturated (None: kinematic fidelity)
    time_until_collision: float | None  # s
    kinematic_violation_rate: float
    real_time_ratio: float  # computation time / trajectory time, per world
    reward_terms: dict  # term name -> its sum over the episode (benchmark.envs.tasks)
    # m: the largest displacement of a capsule of the actual robot from its setpoints (None: kinematic fidelity)
    tracking_deviation: float | None = None
    # the basketball task (Table 5.2): baskets scored per second of the episode (None for other tasks)
    baskets_per_second: float | None = None


@dataclasses.dataclass
class Episodes:
    """The episodes finished in one step, as arrays with one row per episode (a sequence of `Episode`s).

    The environment fills these arrays with a few vectorised operations, whatever the number of worlds; one
    `Episode` object is built only where a caller asks for it (indexing or iterating), so that a step of
    65536 worlds does not build thousands of Python objects."""

    world: np.ndarray  # (n,) int
    seconds: np.ndarray
    reward: np.ndarray
    targets_per_second_per_arm: np.ndarray  # (n, arms)
    closest_distance: np.ndarray
    closest_per_category: np.ndarray  # (n, 3) m, COLLISION_CATEGORIES
    adjustment_rate: np.ndarray
    collided: np.ndarray  # (n, 3) bool, COLLISION_CATEGORIES
    torque_violation: np.ndarray  # bool
    torque_saturation_rate: np.ndarray  # NaN where not measured
    time_until_collision: np.ndarray  # s, NaN where none
    kinematic_violation_rate: np.ndarray
    real_time_ratio: np.ndarray
    reward_terms: dict  # term name -> (n,) sums over each episode
    tracking_deviation: np.ndarray  # m, NaN under kinematic fidelity
    # the basketball task (Table 5.2): baskets per second of each episode (NaN for other tasks); they are also its
    # targets_per_second (the hoop is the task's target)
    baskets_per_second: np.ndarray | None = None

    @property
    def targets_per_second(self) -> np.ndarray:
        return self.targets_per_second_per_arm.sum(axis=1)

    @property
    def any_collision(self) -> np.ndarray:
        return self.collided.any(axis=1)

    def __len__(self) -> int:
        return int(self.world.shape[0])

    def __getitem__(self, i: int) -> Episode:
        if not -len(self) <= i < len(self):
            raise IndexError(f"episode {i} of {len(self)}")
        t = self.time_until_collision[i]
        return Episode(
            world=int(self.world[i]), seconds=float(self.seconds[i]), reward=float(self.reward[i]),
            targets_per_second=float(self.targets_per_second_per_arm[i].sum()),
            targets_per_second_per_arm=self.targets_per_second_per_arm[i].tolist(),
            closest_distance=float(self.closest_distance[i]),
            closest_per_category={c: float(v) for c, v in zip(COLLISION_CATEGORIES, self.closest_per_category[i])},
            adjustment_rate=float(self.adjustment_rate[i]),
            collision={c: bool(v) for c, v in zip(COLLISION_CATEGORIES, self.collided[i])},
            torque_violation=bool(self.torque_violation[i]),
            torque_saturation_rate=None if np.isnan(self.torque_saturation_rate[i])
            else float(self.torque_saturation_rate[i]),
            time_until_collision=None if np.isnan(t) else float(t),
            kinematic_violation_rate=float(self.kinematic_violation_rate[i]),
            real_time_ratio=float(self.real_time_ratio[i]),
            reward_terms={k: float(v[i]) for k, v in self.reward_terms.items()},
            tracking_deviation=None if np.isnan(self.tracking_deviation[i]) else float(self.tracking_deviation[i]),
            baskets_per_second=None if self.baskets_per_second is None or np.isnan(self.baskets_per_second[i])
            else float(self.baskets_per_second[i]))

    def __iter__(self):
        return (self[i] for i in range(len(self)))


class FirstEpisodes:
    """Each world's first ceil(episodes / worlds) episodes, and of those the first `episodes` in world order: how
    every evaluation counts its episodes (`benchmark.runner`, the risk study, the QP sweep). Counting the first
    episodes to end instead would over-count the collided ones, which end early.

        first = FirstEpisodes(episodes=900, worlds=300)
        while not first.done:
            ...; first.add(info["episodes"])
        episodes = first.episodes()
    """

    def __init__(self, episodes: int, worlds: int):
        if int(episodes) != episodes or int(worlds) != worlds or episodes < 1 or worlds < 1:
            raise ValueError(f"FirstEpisodes: episodes and worlds must be integers >= 1, got {episodes} and {worlds}")
        self.wanted, self.worlds = int(episodes), int(worlds)
        self.quota = -(-self.wanted // self.worlds)
        self._count = np.zeros(self.worlds, np.int64)  # episodes kept so far, per world
        self._kept: list[tuple[int, Episodes, int]] = []  # (world, the step's Episodes, row), in the order they ended

    @property
    def done(self) -> bool:
        return bool((self._count >= self.quota).all())

    @property
    def kept(self) -> int:
        """Episodes kept so far (of worlds x quota)."""
        return int(self._count.sum())

    def add(self, ended: Episodes) -> None:
        """Keep those of one step's finished episodes whose world has not had its quota yet (a world ends at most
        one episode per step)."""
        if not len(ended):
            return
        world = np.asarray(ended.world, np.int64)
        if np.unique(world).size != world.size:
            raise ValueError("FirstEpisodes.add: a world ended two episodes in one step")
        keep = np.nonzero(self._count[world] < self.quota)[0]
        self._kept += [(int(world[i]), ended, int(i)) for i in keep]
        self._count[world[keep]] += 1

    def episodes(self) -> list[Episode]:
        """The kept episodes in world order (each world's in the order they ended: the sort is stable), the first
        `episodes` of them."""
        rows = sorted(self._kept, key=lambda r: r[0])
        return [batch[i] for _, batch, i in rows[: self.wanted]]
