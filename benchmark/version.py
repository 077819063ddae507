"""The benchmark version: which results a row of `shieldbench run` belongs with.

Resume and the leaderboard key rows on (configuration hash, benchmark version, seed): a row of another version is
never skipped over, averaged in or counted as a seed of this one.

Raise BENCHMARK_VERSION by one in the commit that changes what a row's metrics can be for the same configuration
and seed: the judge (collision checks, samples, categories), the rewards or task definitions, the episodes
(length, resets, which ones count), the scenes (robots, obstacles, checked pairs, the human), the shields or
baselines, the policies, or the CSV columns. Do not raise it for changes that leave every row the same (refactors,
speed-ups, the CLI, documentation); tests/test_golden_rows.py tells which case you are in.

Versions: 1 = rows written before the version column existed (their CSVs lack the `benchmark_version` column);
2 = the first with the column; 3 = the certified braking check by default, computed-torque tracking under dynamic
fidelity, the torque check at the simulator's 24
sub-steps per step, and the columns shield_config, closest_distance_min and tracking_deviation.
"""

BENCHMARK_VERSION = 3
