"""`shieldbench run`, `leaderboard`, `plot`, and the default suite (bare `shieldbench`)."""

from __future__ import annotations

from pathlib import Path

import typer

from benchmark.cli.common import console, parse_names, progress_bar

SUITE_SCENES = "one_iiwa,two_iiwas,three_iiwas,armar6"
SUITE_SHIELDS = "none,kinematic,qp,braking"
SUITE_POLICIES = "random,scripted_reach"
SUITE_DIR = Path("results/suite")


def register(app: typer.Typer):
    app.command("run")(run_cmd)
    app.command("leaderboard")(leaderboard_cmd)
    app.command("plot")(plot_cmd)
    app.callback()(default_suite)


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
    from benchmark import registry, runner

    scene_list = parse_names(scene, scenes.names(), "scene")
    shield_list = parse_names(shield, registry.SHIELDS, "shield")
    policy_list = parse_names(policy, registry.POLICIES, "policy")
    seed_list = [int(s) for s in seeds.split(",") if s.strip()]
    try:
        configs = [runner.RunConfig.make(scene=s, shield=sh, policy=p, task=task, targets=targets, episodes=episodes,
                                         worlds=worlds, device=device, fidelity=fidelity)
                   for s in scene_list for sh in shield_list for p in policy_list]
    except ValueError as err:
        raise typer.BadParameter(str(err)) from None
    with progress_bar() as progress:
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


def leaderboard_cmd(
    scene: str = typer.Option(None, help="one scene (default: all CSVs in OUT)"),
    out: Path = typer.Option(Path("results"), help="directory of the <scene>.csv files"),
    markdown: Path = typer.Option(None, help="also write the table as Markdown to this file"),
):
    """The leaderboard: mean and 95 % confidence interval over seeds, from the CSVs."""
    from benchmark import leaderboard, runner

    try:
        table = leaderboard.aggregate(runner.load_all(out, scene))
    except ValueError as err:
        raise typer.BadParameter(str(err)) from None
    if not table:
        console.print(f"no results in {out}")
        return
    if markdown is not None:
        markdown.write_text(leaderboard.markdown(table))
    console.print(leaderboard.rich_table(table, title=f"Leaderboard ({out}): mean +- 95 % CI over seeds"))


def plot_cmd(out: Path = typer.Option(Path("results"), help="directory of the <scene>.csv files")):
    """PNG figures of the leaderboard (OUT/plots/leaderboard.png)."""
    from benchmark import leaderboard, plots, runner

    table = leaderboard.aggregate(runner.load_all(out))
    for path in plots.plot_leaderboard(table, Path(out) / "plots"):
        console.print(f"wrote {path}")


def default_suite(ctx: typer.Context):
    """Without a command: the default suite on the CPU: the static scenes x shields {none, kinematic, qp, braking}
    x policies {random, scripted_reach} (32 episodes of 8 s per row, results/suite/), then the leaderboard."""
    if ctx.invoked_subcommand is not None:
        return
    console.rule("shieldbench default suite")
    for old in SUITE_DIR.glob("*.csv"):
        old.unlink()  # the suite's own scratch directory: a fresh table every time
    run_cmd(scene=SUITE_SCENES, shield=SUITE_SHIELDS, policy=SUITE_POLICIES, task="reach", targets="single",
            episodes=32, seeds="0", worlds=32, device="cpu", fidelity="kinematic", out=SUITE_DIR, resume=False)
