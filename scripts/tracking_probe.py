"""How far does the actual robot stray from its setpoints behind the braking shield (Table 4.4's rows on actual
values)? Each world's first episode of 8 s of an ARMAR-6 agent (simultaneous targets, dynamic fidelity: the robot
simulated with its drives and judged as it moves), seed 0, as Table 4.4 evaluates it; per agent the largest tracking
deviation over the episodes (any capsule's displacement from its setpoints) and its quantiles, the share of decision
steps with a saturated drive, and every episode that collided:

    python scripts/tracking_probe.py results/policies/armar6-simultaneous-braking-dynamic-s0/policy.pt \\
        --out results/diagnostics/dynamic_tracking_margin.txt
    python scripts/tracking_probe.py POLICY --shield-option torque_check=true --append --out ...

The braking shield checks the setpoints with its safety distance (1 cm); the actual robot is covered by it only
while it follows them within that distance."""

from __future__ import annotations

import argparse

import numpy as np

from diagnostic_report import Report  # scripts/ is on sys.path when a script runs


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", help="a policy.pt of an ARMAR-6 agent with simultaneous targets")
    parser.add_argument("--shield-option", action="append", default=[], metavar="FIELD=VALUE",
                        help="a braking-shield option, e.g. torque_check=true")
    parser.add_argument("--worlds", type=int, default=300, help="worlds, one episode each (default 300)")
    parser.add_argument("--out", default=None, help="write the report here too")
    parser.add_argument("--append", action="store_true", help="add the report to --out instead of replacing it")
    args = parser.parse_args()
    if args.worlds < 1:
        parser.error(f"--worlds must be >= 1, got {args.worlds}")
    report = Report("tracking_probe.py")

    from benchmark import registry, runner
    from benchmark.agents import make_policy
    from benchmark.options import parse_options
    from benchmark.envs import make_env
    from benchmark.envs.episodes import FirstEpisodes

    try:
        options = parse_options(args.shield_option, "--shield-option")
    except ValueError as err:
        parser.error(str(err))
    cfg = runner.RunConfig.make(scene="armar6", shield="braking", policy=f"ppo:{args.policy}", targets="simultaneous",
                                episodes=args.worlds, worlds=args.worlds, device="cpu", fidelity="dynamic",
                                shield_config=registry.shield_config("braking", **options) if options else None)
    env = make_env(cfg.env.replace(seed=0))
    policy = make_policy(cfg.policy, env, seed=0)
    obs = env.reset()
    first = FirstEpisodes(args.worlds, args.worlds)  # each world's first episode, as every evaluation counts
    while not first.done:
        obs, _, _, _, info = env.step(policy(obs))
        first.add(info["episodes"])
    episodes = first.episodes()
    deviation = [e.tracking_deviation for e in episodes]
    saturation = [e.torque_saturation_rate for e in episodes]
    targets = [e.targets_per_second for e in episodes]
    adjusted = [e.adjustment_rate for e in episodes]
    collided = [e for e in episodes if any(e.collision.values())]
    deviation = np.asarray(deviation)
    report(f"{args.policy}, braking shield {options or 'defaults'}, {args.worlds} episodes of 8 s (seed 0)")
    report(f"  target points/s {np.mean(targets):.3f}, adjustment rate {100 * np.mean(adjusted):.1f} %, decision "
           f"steps with a saturated drive {100 * np.mean(saturation):.2f} %")
    cm = lambda q: f"{100 * np.quantile(deviation, q):.3g}"  # noqa: E731
    report(f"  tracking deviation (cm): largest {cm(1.0)}, 99 % {cm(.99)}, 90 % {cm(.9)}, median {cm(.5)}")
    report(f"  episodes with a collision: {len(collided)} of {args.worlds}")
    for e in collided:
        kinds = ", ".join(k for k, hit in e.collision.items() if hit)
        report(f"    world {e.world}: {kinds} at {e.time_until_collision:.1f} s, closest "
               f"{', '.join(f'{k} {100 * v:.2f} cm' for k, v in e.closest_per_category.items() if v < 100)}, "
               f"that episode's largest tracking deviation {100 * e.tracking_deviation:.3g} cm")
    report.save(args.out, append=args.append)


if __name__ == "__main__":
    main()
