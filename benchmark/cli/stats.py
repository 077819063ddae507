"""`shieldbench braking-stats` (Tables 4.2, 4.4, 4.5) and `velocity-max` (Table 3.1)."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.table import Table

from benchmark.cli.common import check_scene, console, fail, parse_ints, progress_bar


def register(app: typer.Typer):
    app.command("braking-stats")(braking_stats)
    app.command("velocity-max")(velocity_max)


def braking_stats(
    scenes_: str = typer.Option("one_iiwa,two_iiwas,three_iiwas,armar6", "--scenes", help="comma-separated scenes"),
    episodes: int = typer.Option(900, min=1, help="episodes of 8 s per scene and configuration"),
    worlds: int = typer.Option(64, min=1, help="worlds run in parallel"),
    seed: int = typer.Option(0),
    device: str = typer.Option("cpu"),
    sampled: bool = typer.Option(False, help="also rows with the sampled check (certified=False) beside the default "
                                             "certified one (BrakingConfig.certified)"),
    policy: str = typer.Option("random", help="the agent: random (uniform actions) or bang_bang (an adversary)"),
    judge_samples: int = typer.Option(24, min=1, help="setpoint poses judged per 0.1 s step"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """Random agents through the braking shield (Table 4.2), without it (Table 4.4) and with torque limits at
    60 % (Table 4.5); with --sampled also through the braking shield with the sampled check only."""
    from benchmark import random_agent

    if policy not in ("random", "bang_bang"):
        fail(f"--policy: random or bang_bang, got {policy!r}")
    names = [s for s in scenes_.split(",") if s]
    for name in names:
        check_scene(name)
    thesis_adjustment = {"one_iiwa": "12.9 %", "two_iiwas": "8.1 %", "three_iiwas": "18.4-18.6 %",
                         "armar6": "5.4-5.6 %"}
    configs = [("braking", {}), ("kinematic", {}), ("braking", {"torque_scale": 0.6}),
               ("braking", {"torque_scale": 0.6, "torque_check": True})]
    if sampled:
        configs.insert(1, ("braking", {"certified": False}))
    table = Table(title=f"{policy} agent, {episodes} episodes of 8 s per row (collisions judged on setpoints at "
                        f"{judge_samples} points per step)")
    for col in ("scene", "shield", "torque limit", "episodes with collision", "closest distance",
                "mean closest", "adjustment rate", "thesis adj.", "torque violations"):
        table.add_column(col, justify="right")
    results = []
    with progress_bar() as progress:
        for name in names:
            for shield, opts in configs:
                if "torque_scale" in opts and name != "one_iiwa":
                    continue  # Table 4.5 is run on one iiwa here (add scenes with --scenes to extend)
                label = f"{name} {shield}" + (" sampled" if opts.get("certified") is False else
                                              " torque" if opts else "")
                task = progress.add_task(label, total=1)
                stats = random_agent.run(name, shield, episodes=episodes, worlds=worlds, seed=seed, device=device,
                                         policy=policy, judge_samples=judge_samples,
                                         progress=lambda k, n, task=task: progress.update(task, completed=k,
                                                                                          total=n), **opts)
                results.append(stats.__dict__ | {"options": opts})
                torque = "-" if stats.torque_violation_rate is None else f"{stats.torque_violation_rate:.1%}"
                limit = "100 %" if "torque_scale" not in opts else (
                    "60 %, checked" if opts.get("torque_check") else "60 %, unchecked")
                shown = ("braking, sampled" if opts.get("certified") is False else "braking, certified") \
                    if shield == "braking" \
                    else "none (kinematic only)"
                table.add_row(name, shown, limit,
                              f"{stats.any_collision_rate:.1%}", f"{stats.closest_distance * 100:.2f} cm",
                              f"{stats.mean_closest_distance * 100:.2f} cm", f"{stats.adjustment_rate:.1%}",
                              thesis_adjustment.get(name, "-") if shield == "braking" and "torque_scale" not in opts
                              and policy == "random" else "-", torque)
    console.print(table)
    console.print("Thesis: no collisions with the braking shield, closest distance 0.46-0.93 cm (Table 4.2); ARMAR-6 "
                  "without it 75 % of episodes collide (Table 4.4); with tau_max -40 % 52.3 % (one iiwa) violate "
                  "without the torque check, 0 % with it (Table 4.5).")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"episodes": episodes, "seed": seed, "rows": results}, indent=2))



def velocity_max(
    trajectories: int = typer.Option(1000, min=1, help="trajectories per decision frequency"),
    seconds: float = typer.Option(5.0, min=0.1, help="duration of each trajectory"),
    rates: str = typer.Option("240,20", help="decision frequencies in Hz"),
    seed: int = typer.Option(0),
):
    """Thesis Table 3.1: velocity maximisation with the kinematic shield (scripted limit-to-limit policy)."""
    from benchmark import velocity_max as vm

    table = Table(title=f"Velocity maximisation, iiwa7, {trajectories} trajectories of {seconds} s "
                        "(normalised |v|, |p|; thesis Table 3.1 beside)")
    for col in ("f_D", "mean |v|", "thesis", "optimal (ruckig)", "thesis optimal", "max |v|", "max |p|",
                "violations"):
        table.add_column(col, justify="right")
    with progress_bar() as progress:
        for rate in parse_ints(rates):
            task = progress.add_task(f"{rate} Hz", total=int(round(seconds * rate)))
            res = vm.run(rate, trajectories, seconds, seed,
                         progress=lambda k, n, task=task: progress.update(task, completed=k))
            thesis_opt, thesis_map = vm.THESIS.get(rate, (None, None))
            fmt = lambda x: "-" if x is None else f"{x:.2f}"  # noqa: E731
            table.add_row(f"{rate} Hz", f"{res.mean_velocity:.3f}", fmt(thesis_map), fmt(res.optimal),
                          fmt(thesis_opt), f"{res.max_velocity:.9f}", f"{res.max_position:.9f}",
                          f"{res.violation_rate:.1%}")
    console.print(table)

