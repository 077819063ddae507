"""FirstEpisodes (benchmark/envs/episodes.py): the one rule by which every evaluation counts its episodes, against
a plain reference (per-world lists) on fresh random sequences of finished episodes."""

import numpy as np
import pytest

from benchmark.envs.episodes import COLLISION_CATEGORIES, Episodes, FirstEpisodes


def _ended(worlds: np.ndarray, ids: np.ndarray) -> Episodes:
    """One step's finished episodes of `worlds`, each told apart by its `reward` (= its id)."""
    n = len(worlds)
    zeros = np.zeros(n)
    return Episodes(world=worlds, seconds=zeros + 8.0, reward=ids.astype(float),
                    targets_per_second_per_arm=zeros[:, None],
                    closest_distance=zeros, closest_per_category=np.zeros((n, len(COLLISION_CATEGORIES))),
                    adjustment_rate=zeros, collided=np.zeros((n, len(COLLISION_CATEGORIES)), bool),
                    torque_violation=np.zeros(n, bool), torque_saturation_rate=zeros + np.nan,
                    time_until_collision=zeros + np.nan, kinematic_violation_rate=zeros, real_time_ratio=zeros,
                    reward_terms={}, tracking_deviation=zeros + np.nan)


def _reference(steps: list[np.ndarray], episodes: int, worlds: int) -> list[int]:
    quota = -(-episodes // worlds)
    per_world = {w: [] for w in range(worlds)}
    next_id = 0
    for ended in steps:
        for w in ended:
            if len(per_world[w]) < quota:
                per_world[w].append(next_id)
            next_id += 1
    return [i for w in range(worlds) for i in per_world[w]][:episodes]


@pytest.mark.parametrize("seed", range(6))
def test_first_episodes_keep_each_worlds_first_and_then_the_first_in_world_order(seed):
    rng = np.random.default_rng(seed)
    worlds = int(rng.integers(1, 12))
    episodes = int(rng.integers(1, 4 * worlds + 2))
    first = FirstEpisodes(episodes, worlds)
    steps, next_id = [], 0
    while not first.done:
        ended = np.nonzero(rng.random(worlds) < rng.uniform(0.05, 0.9))[0]
        rng.shuffle(ended)  # the env's order within a step is not the world order
        steps.append(ended)
        first.add(_ended(ended, np.arange(next_id, next_id + len(ended))))
        next_id += len(ended)
        assert first.kept <= worlds * first.quota
    kept = [int(e.reward) for e in first.episodes()]
    assert kept == _reference(steps, episodes, worlds)
    assert len(kept) == min(episodes, worlds * first.quota) == episodes
    assert first.quota == -(-episodes // worlds)


def test_first_episodes_refuse_what_cannot_be_counted():
    for episodes, worlds in ((0, 4), (4, 0), (2.5, 4), (-1, 1)):
        with pytest.raises(ValueError, match="episodes and worlds"):
            FirstEpisodes(episodes, worlds)
    first = FirstEpisodes(4, 2)
    with pytest.raises(ValueError, match="two episodes in one step"):
        first.add(_ended(np.array([1, 1]), np.array([0, 1])))
    first.add(_ended(np.zeros(0, np.int64), np.zeros(0)))  # a step in which nothing ended
    assert first.kept == 0 and not first.done
