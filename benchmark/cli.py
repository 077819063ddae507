"""The `shieldbench` command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer
import warp as wp
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

app = typer.Typer(add_completion=False, no_args_is_help=False, invoke_without_command=True,
                  help="Benchmark suite for robot safety shields (Newton + Warp).")
perf_app = typer.Typer(add_completion=False, help="Throughput of the shields' kernels.")
app.add_typer(perf_app, name="perf")
console = Console(width=None if Console().is_terminal else 120)
wp.config.quiet = True  # the CLI prints its own summary of the machine


def _ints(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise typer.BadParameter(f"expected comma-separated integers, got {text!r}") from None
    if not values or min(values) < 1:
        raise typer.BadParameter(f"expected positive integers, got {text!r}")
    return values


def _dtype(name: str):
    if name not in ("float32", "float64"):
        raise typer.BadParameter(f"dtype must be float32 or float64, got {name!r}")
    return np.dtype(name)


def _progress() -> Progress:
    return Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                    TimeRemainingColumn(), console=console, transient=True)


@perf_app.command("kinematic")
def perf_kinematic(
    worlds: str = typer.Option("1,64,4096,65536", help="comma-separated world counts (x 7 iiwa joints)"),
    device: str = typer.Option("cpu", help="Warp device: cpu, cuda, cuda:0, ..."),
    dt: float = typer.Option(0.1, help="time between decisions in seconds"),
    dtype: str = typer.Option("float32", help="float32 or float64"),
    seconds: float = typer.Option(0.5, help="minimum timed seconds per world count"),
    peer: bool = typer.Option(True, help="measure klimits in the same run (needs the peers extra)"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """Joint-bounds per second of the kinematic shield, with klimits as the peer."""
    from benchmark import machine
    from benchmark.perf import kinematic

    rows, peer_rate = kinematic.run(_ints(worlds), device, dt, _dtype(dtype), seconds, peer)
    where = machine.describe(device)
    table = Table(title=f"Kinematic shield bounds, iiwa7, dt {dt} s, {dtype}\n{where}")
    for col in ("worlds", "joints", "joint-bounds/s", "per call", "x klimits"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(str(r.worlds), str(r.worlds * 7), f"{r.joint_bounds_per_s:.3g}",
                      f"{r.seconds_per_call * 1e6:.1f} us",
                      "-" if r.ratio_to_klimits is None else f"{r.ratio_to_klimits:.1f}")
    console.print(table)
    console.print("klimits (one thread, one 7-joint call per state): "
                  + ("not installed (pip install '.[peers]')" if peer_rate is None
                     else f"{peer_rate:.3g} joint-bounds/s"))
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"machine": where, "dt": dt, "dtype": dtype, "klimits": peer_rate,
                                   "rows": [r.__dict__ for r in rows]}, indent=2))


@perf_app.command("distance")
def perf_distance(
    scene: str = typer.Option("three_iiwas", help="scene name"),
    worlds: str = typer.Option("1,64,4096", help="comma-separated world counts"),
    samples: int = typer.Option(30, min=1, help="sample poses per world (a braking rollout checks ~30)"),
    device: str = typer.Option("cpu", help="Warp device"),
    seconds: float = typer.Option(0.5, help="minimum timed seconds per measurement"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """FK and capsule pair-distance evaluations per second, and world-checks per second, for one scene."""
    from benchmark import machine
    from benchmark.perf import distance

    _check_scene(scene)
    rows, counts = distance.run(scene, _ints(worlds), samples, device, seconds)
    where = machine.describe(device)
    table = Table(title=f"Distances, {scene} ({counts['self']} self + {counts['static']} static capsule pairs), "
                        f"S = {samples} samples per world\n{where}")
    for col in ("worlds", "poses", "FK poses/s", "pair evaluations/s", "world-checks/s"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(str(r.worlds), str(r.worlds * r.samples), f"{r.fk_per_s:.3g}",
                      f"{r.pair_evaluations_per_s:.3g}", f"{r.world_checks_per_s:.3g}")
    console.print(table)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"machine": where, "scene": scene, "pairs": counts,
                                   "rows": [r.__dict__ for r in rows]}, indent=2))


@perf_app.command("braking")
def perf_braking(
    scene: str = typer.Option("three_iiwas", help="scene name"),
    worlds: str = typer.Option("1,64,4096", help="comma-separated world counts"),
    device: str = typer.Option("cpu", help="Warp device"),
    seconds: float = typer.Option(1.0, help="minimum timed seconds per world count"),
    torque_check: bool = typer.Option(False, help="also check torques (inverse dynamics of the setpoints)"),
    peer: bool = typer.Option(True, help="time the thesis-style PyBullet check in the same run"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """Shielded decisions per second and the real-time ratio (Table 4.6), with PyBullet as the peer."""
    from benchmark import machine
    from benchmark.perf import braking

    _check_scene(scene)
    rows = braking.run(scene, _ints(worlds), device, seconds, torque_check=torque_check)
    peer_result = braking.pybullet_peer(scene, torque_check=torque_check) if peer else None
    where = machine.describe(device)
    table = Table(title=f"Braking shield, {scene}, torque check {'on' if torque_check else 'off'}\n{where}")
    for col in ("worlds", "decisions/s", "per call", "real-time ratio per world", "x PyBullet"):
        table.add_column(col, justify="right")
    for r in rows:
        ratio = "-" if peer_result is None else f"{peer_result['seconds_per_decision'] * r.decisions_per_s:.0f}"
        table.add_row(str(r.worlds), f"{r.decisions_per_s:.3g}", f"{r.seconds_per_call * 1e3:.2f} ms",
                      f"{r.real_time_ratio:.2%}", ratio)
    console.print(table)
    if peer_result is None:
        console.print("PyBullet peer: not measured (pybullet missing, or no PyBullet model for this scene)")
    else:
        console.print(f"PyBullet peer (DIRECT, meshes, getClosestPoints per pair, one world at a time): "
                      f"{peer_result['seconds_per_decision'] * 1e3:.1f} ms per decision "
                      f"({peer_result['pairs']} pairs x {peer_result['mean_samples']:.1f} samples), real-time ratio "
                      f"{peer_result['seconds_per_decision'] / 0.1:.0%}; thesis Table 4.6: 12.0 % (one iiwa, "
                      f"collision checks), 30.4 % (ARMAR-6)")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"machine": where, "scene": scene, "torque_check": torque_check,
                                   "peer": peer_result, "rows": [r.__dict__ for r in rows]}, indent=2))


@perf_app.command("env")
def perf_env(
    scene: str = typer.Option("one_iiwa", help="scene name"),
    shield: str = typer.Option("kinematic", help="shield name: none, kinematic, braking"),
    worlds: str = typer.Option("1,64,4096", help="comma-separated world counts"),
    device: str = typer.Option("cpu", help="Warp device"),
    task: str = typer.Option("reach", help="reach or velocity"),
    fidelity: str = typer.Option("kinematic", help="kinematic or dynamic"),
    seconds: float = typer.Option(1.0, help="minimum timed seconds per measurement"),
):
    """Environment steps per second, without and with policy inference."""
    from benchmark import machine
    from benchmark.perf import env as perf

    _check_scene(scene)
    rows = perf.run(scene, shield, _ints(worlds), device, seconds, task, fidelity)
    table = Table(title=f"Environment {scene}, task {task}, shield {shield}, fidelity {fidelity}\n"
                        f"{machine.describe(device)}")
    for col in ("worlds", "steps/s", "steps/s +inference"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(str(r.worlds), f"{r.steps_per_s:.3g}", f"{r.steps_per_s_with_inference:.3g}")
    console.print(table)


def _check_scene(name: str):
    import scenes

    if name not in scenes.names():
        raise typer.BadParameter(f"unknown scene {name!r}; valid scenes: {', '.join(scenes.names())}")


@app.command("render")
def render(
    scene: str = typer.Option(..., help="scene name"),
    out: Path = typer.Option(..., help="PNG file to write"),
    poses: int = typer.Option(3, min=1, help="collision-free sample poses to draw"),
    seed: int = typer.Option(0),
):
    """Draw a scene: all links and obstacles, with a few sample poses."""
    import scenes
    from scenes import render as draw

    _check_scene(scene)
    s = scenes.make(scene, fidelity="kinematic", seed=seed)
    if s.moving is not None:
        s.moving.reset()
    console.print(f"wrote {draw.render_png(s, out, poses=poses, seed=seed)}")


@app.command("braking-stats")
def braking_stats(
    scenes_: str = typer.Option("one_iiwa,two_iiwas,three_iiwas,armar6", "--scenes", help="comma-separated scenes"),
    episodes: int = typer.Option(900, min=1, help="episodes of 8 s per scene and configuration"),
    worlds: int = typer.Option(64, min=1, help="worlds run in parallel"),
    seed: int = typer.Option(0),
    device: str = typer.Option("cpu"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """Random agents through the braking shield (Table 4.2), without it (Table 4.4) and with torque limits at
    60 % (Table 4.5)."""
    from benchmark import random_agent

    names = [s for s in scenes_.split(",") if s]
    for name in names:
        _check_scene(name)
    thesis_adjustment = {"one_iiwa": "12.9 %", "two_iiwas": "8.1 %", "three_iiwas": "18.4-18.6 %",
                         "armar6": "5.4-5.6 %"}
    configs = [("braking", {}), ("kinematic", {}), ("braking", {"torque_scale": 0.6}),
               ("braking", {"torque_scale": 0.6, "torque_check": True})]
    table = Table(title=f"Random agent, {episodes} episodes of 8 s per row (collisions judged on setpoints at "
                        f"{random_agent.FINE_SAMPLES} points per step)")
    for col in ("scene", "shield", "torque limit", "episodes with collision", "closest distance",
                "mean closest", "adjustment rate", "thesis adj.", "torque violations"):
        table.add_column(col, justify="right")
    results = []
    with _progress() as progress:
        for name in names:
            for shield, opts in configs:
                if "torque_scale" in opts and name != "one_iiwa":
                    continue  # Table 4.5 is run on one iiwa here (add scenes with --scenes to extend)
                label = f"{name} {shield}" + (" torque" if opts else "")
                task = progress.add_task(label, total=1)
                stats = random_agent.run(name, shield, episodes=episodes, worlds=worlds, seed=seed, device=device,
                                         progress=lambda k, n, task=task: progress.update(task, completed=k,
                                                                                          total=n), **opts)
                results.append(stats.__dict__ | {"options": opts})
                torque = "-" if stats.torque_violation_rate is None else f"{stats.torque_violation_rate:.1%}"
                limit = "100 %" if "torque_scale" not in opts else (
                    "60 %, checked" if opts.get("torque_check") else "60 %, unchecked")
                table.add_row(name, shield if shield == "braking" else "none (kinematic only)", limit,
                              f"{stats.any_collision_rate:.1%}", f"{stats.closest_distance * 100:.2f} cm",
                              f"{stats.mean_closest_distance * 100:.2f} cm", f"{stats.adjustment_rate:.1%}",
                              thesis_adjustment.get(name, "-") if shield == "braking" and not opts else "-", torque)
    console.print(table)
    console.print("Thesis: no collisions with the braking shield, closest distance 0.46-0.93 cm (Table 4.2); ARMAR-6 "
                  "without it 75 % of episodes collide (Table 4.4); with tau_max -40 % 52.3 % (one iiwa) violate "
                  "without the torque check, 0 % with it (Table 4.5).")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"episodes": episodes, "seed": seed, "rows": results}, indent=2))


@app.command("record")
def record(
    scene: str = typer.Option(..., help="scene name"),
    out: Path = typer.Option(..., help="GIF file to write"),
    shield: str = typer.Option("braking", help="shield name"),
    policy: str = typer.Option("scripted_reach", help="random or scripted_reach"),
    seconds: float = typer.Option(4.0, min=0.1, help="length of the recorded episode"),
    seed: int = typer.Option(0),
):
    """Record a short episode of one world as an animated GIF (setpoints at every decision step)."""
    import scenes
    from scenes import render as draw
    from scenes.policies import make_policy

    _check_scene(scene)
    env = scenes.make_env(scene, shield=shield, num_worlds=1, seed=seed, episode_seconds=seconds)
    pol = make_policy(policy, env, seed=seed)
    obs = env.reset()
    robot, human = [env.q.numpy()[0].copy()], []
    steps = int(round(seconds / env.dt))
    for _ in range(steps - 1):
        obs, _, _, _, info = env.step(pol(obs))
        robot.append(env.q.numpy()[0].copy())
        if env.scene.human is not None:
            human.append(env.scene.moving.q.numpy()[0].copy())
    human_q = None
    if env.scene.human is not None:
        human_q = np.array([human[0]] + human)
    path = draw.render_gif(env.scene, np.array(robot), out, human_q=human_q, fps=int(round(1 / env.dt)))
    console.print(f"wrote {path} ({steps} frames)")


@app.command("scenes")
def scene_table():
    """The scenes with their pair counts beside the thesis' Table 4.1."""
    import scenes

    table = Table(title="Scenes: checked pairs (capsule pairs; link pairs) beside Table 4.1")
    for col in ("scene", "DOF", "obstacle-link", "thesis", "link-link", "thesis", "moving pairs", "description"):
        table.add_column(col)
    for name in scenes.names():
        s = scenes.make(name, fidelity="kinematic")
        c, t = s.pair_counts(), s.spec.thesis
        table.add_row(name, str(s.num_joints), f"{c['static']}; {c['obstacle_link']}",
                      str(t.get("obstacle_link_pairs", "-")), f"{c['self']}; {c['link_link']}",
                      str(t.get("link_link_pairs", "-")), str(c["moving"]), s.spec.description)
    console.print(table)
    console.print("Pairs are chosen per scene from 20000 random poses (scenes/collision.py): links less than three "
                  "joints apart, pairs touching in the home pose, pairs whose distance no joint changes and pairs "
                  "that never come within 5 cm are left out.")


@app.command("velocity-max")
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
    with _progress() as progress:
        for rate in _ints(rates):
            task = progress.add_task(f"{rate} Hz", total=int(round(seconds * rate)))
            res = vm.run(rate, trajectories, seconds, seed,
                         progress=lambda k, n, task=task: progress.update(task, completed=k))
            thesis_opt, thesis_map = vm.THESIS.get(rate, (None, None))
            fmt = lambda x: "-" if x is None else f"{x:.2f}"  # noqa: E731
            table.add_row(f"{rate} Hz", f"{res.mean_velocity:.3f}", fmt(thesis_map), fmt(res.optimal),
                          fmt(thesis_opt), f"{res.max_velocity:.9f}", f"{res.max_position:.9f}",
                          f"{res.violation_rate:.1%}")
    console.print(table)


SUITE_SCENES = "one_iiwa,two_iiwas,three_iiwas,armar6"
SUITE_SHIELDS = "none,kinematic,qp,braking"
SUITE_POLICIES = "random,scripted_reach"


def _names(text: str, valid, what: str) -> list[str]:
    names = [x for x in text.split(",") if x]
    for n in names:
        if n not in valid:
            raise typer.BadParameter(f"unknown {what} {n!r}; valid: {', '.join(valid)}")
    return names


@app.command("run")
def run_cmd(
    scene: str = typer.Option(SUITE_SCENES, help="comma-separated scenes"),
    shield: str = typer.Option(SUITE_SHIELDS, help="comma-separated shields"),
    policy: str = typer.Option(SUITE_POLICIES, help="comma-separated policies: random, scripted_reach"),
    task: str = typer.Option("reach", help="reach or velocity"),
    targets: str = typer.Option("single", help="single, alternating or simultaneous"),
    episodes: int = typer.Option(100, min=1, help="episodes per row"),
    seeds: str = typer.Option("0,1,2", help="comma-separated seeds: one row each"),
    worlds: int = typer.Option(50, min=1, help="worlds run in parallel"),
    device: str = typer.Option("cpu"),
    fidelity: str = typer.Option("kinematic", help="kinematic or dynamic"),
    out: Path = typer.Option(Path("results"), help="directory of the <scene>.csv files"),
    resume: bool = typer.Option(True, help="skip rows already in the CSV (same configuration and seed)"),
):
    """Run episodes and append one row per (scene, task, targets, shield, policy, seed) to OUT/<scene>.csv."""
    import scenes
    from benchmark import runner
    from scenes.policies import POLICIES
    from shields.registry import SHIELDS

    scene_list = _names(scene, scenes.names(), "scene")
    shield_list = _names(shield, SHIELDS, "shield")
    policy_list = _names(policy, POLICIES, "policy")
    seed_list = [int(s) for s in seeds.split(",") if s.strip()]
    configs = [runner.RunConfig(scene=s, shield=sh, policy=p, task=task, targets=targets, episodes=episodes,
                                worlds=worlds, device=device, fidelity=fidelity)
               for s in scene_list for sh in shield_list for p in policy_list]
    with _progress() as progress:
        overall = progress.add_task("rows", total=len(configs) * len(seed_list))
        current = {}

        def tick(cfg, seed, done, total):
            key = (cfg, seed)
            if key not in current:
                current[key] = progress.add_task(f"{cfg.scene} {cfg.shield} {cfg.policy} seed {seed}", total=total)
            progress.update(current[key], completed=done)

        for cfg in configs:
            written = runner.run(cfg, seed_list, out, resume=resume, progress=tick)
            progress.update(overall, advance=len(seed_list))
            for row in written:
                console.print(f"{row['scene']} {row['shield']} {row['policy']} seed {row['seed']}: "
                              f"{row['targets_per_second']:.2f} targets/s, collisions {row['collision_any']:.0%}, "
                              f"adjustment {row['adjustment_rate']:.1%}")
    leaderboard_cmd(scene=None, out=out, markdown=None)


@app.command("leaderboard")
def leaderboard_cmd(
    scene: str = typer.Option(None, help="one scene (default: all CSVs in OUT)"),
    out: Path = typer.Option(Path("results"), help="directory of the <scene>.csv files"),
    markdown: Path = typer.Option(None, help="also write the table as Markdown to this file"),
):
    """The leaderboard: mean and 95 % confidence interval over seeds, from the CSVs."""
    from benchmark import runner

    try:
        table = runner.leaderboard(runner.load_all(out, scene))
    except ValueError as err:
        raise typer.BadParameter(str(err)) from None
    if not table:
        console.print(f"no results in {out}")
        return
    if markdown is not None:
        markdown.write_text(_markdown_leaderboard(table))
    view = Table(title=f"Leaderboard ({out}): mean +- 95 % CI over seeds")
    for col in ("scene", "shield", "policy", "seeds", "episodes", "targets/s", "collisions", "adjustment",
                "closest (cm)", "kin. violations", "real-time"):
        view.add_column(col, justify="right")
    ci = lambda e, k, f="{:.2f}": (f.format(e[k]) + ("" if not np.isfinite(e[k + "_ci"])  # noqa: E731
                                                     else " +- " + f.format(e[k + "_ci"])))
    for e in table:
        view.add_row(e["scene"], e["shield"], e["policy"], str(e["seeds"]), str(e["episodes"]),
                     ci(e, "targets_per_second"), ci(e, "collision_any", "{:.0%}"), ci(e, "adjustment_rate", "{:.1%}"),
                     f"{e['closest_distance'] * 100:.2f}", f"{e['kinematic_violation_rate']:.1%}",
                     f"{e['real_time_ratio']:.2%}")
    console.print(view)


def _markdown_leaderboard(table) -> str:
    def ci(e, k, f):
        half = e[k + "_ci"]
        return f.format(e[k]) + ("" if not np.isfinite(half) else " ± " + f.format(half))

    lines = ["| scene | shield | policy | episodes | target points/s | episodes with collision | adjustment rate |"
             " closest distance | kinematic violations |", "|" + " --- |" * 9]
    for e in table:
        lines.append(f"| {e['scene']} | {e['shield']} | {e['policy']} | {e['episodes']} | "
                     f"{ci(e, 'targets_per_second', '{:.2f}')} | {ci(e, 'collision_any', '{:.0%}')} | "
                     f"{ci(e, 'adjustment_rate', '{:.1%}')} | {e['closest_distance'] * 100:.2f} cm | "
                     f"{e['kinematic_violation_rate']:.1%} |")
    return "\n".join(lines) + "\n"


@app.command("plot")
def plot_cmd(out: Path = typer.Option(Path("results"), help="directory of the <scene>.csv files")):
    """PNG figures of the leaderboard (OUT/plots/leaderboard.png)."""
    from benchmark import plots, runner

    table = runner.leaderboard(runner.load_all(out))
    for path in plots.plot_leaderboard(table, Path(out) / "plots"):
        console.print(f"wrote {path}")


@app.callback()
def default_suite(ctx: typer.Context):
    """Without a command: the default suite on the CPU: the static scenes x shields {none, kinematic, qp, braking}
    x policies {random, scripted_reach} (32 episodes of 8 s per row, results/suite/), then the leaderboard."""
    if ctx.invoked_subcommand is not None:
        return
    console.rule("shieldbench default suite")
    for old in Path("results/suite").glob("*.csv"):
        old.unlink()  # the suite's own scratch directory: a fresh table every time
    run_cmd(scene=SUITE_SCENES, shield=SUITE_SHIELDS, policy=SUITE_POLICIES, task="reach", targets="single",
            episodes=32, seeds="0", worlds=32, device="cpu", fidelity="kinematic", out=Path("results/suite"),
            resume=False)


if __name__ == "__main__":
    app()
