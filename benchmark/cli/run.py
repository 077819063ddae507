"""`shieldbench run`, `leaderboard`, `plot`, and the default suite (bare `shieldbench`).

Bad input (names, seeds, devices, --out, a malformed CSV) is one line "error: ..." on stderr and exit code 2,
before anything is run or written."""

from __future__ import annotations

import datetime
from pathlib import Path

import typer

from benchmark.cli.common import (
    check_device,
    check_out_dir,
    check_scene,
    console,
    fail,
    parse_names,
    parse_options,
    parse_seeds,
    progress_bar,
)

SUITE_SCENES = "one_iiwa,two_iiwas,three_iiwas,armar6"
SUITE_SHIELDS = "none,kinematic,qp,braking"
SUITE_POLICIES = "random,scripted_reach,bang_bang"  # bang_bang: an adversary, not only uniform noise
SUITE_DIR = Path("results/suite")


def register(app: typer.Typer):
    app.command("run")(run_cmd)
    app.command("leaderboard")(leaderboard_cmd)
    app.command("plot")(plot_cmd)
    app.callback()(default_suite)
    from benchmark.cli.qp import qp_sweep_cmd

    app.command("qp-sweep")(qp_sweep_cmd)


def run_cmd(
    scene: str = typer.Option(SUITE_SCENES, help="comma-separated scenes"),
    shield: str = typer.Option(SUITE_SHIELDS, help="comma-separated shields"),
    policy: str = typer.Option(SUITE_POLICIES, help="comma-separated policies: random, scripted_reach, bang_bang, or ppo:PATH (a trained policy file)"),
    task: str = typer.Option("reach", help="reach or velocity"),
    targets: str = typer.Option("single", help="single, alternating or simultaneous"),
    episodes: int = typer.Option(100, min=1, help="episodes per row"),
    seeds: str = typer.Option("0,1,2", help="comma-separated distinct seeds (non-negative integers): one row each"),
    worlds: int = typer.Option(50, min=1, help="worlds run in parallel"),
    device: str = typer.Option("cpu", help="Warp device: cpu, cuda, cuda:0, ..."),
    fidelity: str = typer.Option("kinematic", help="kinematic or dynamic"),
    judge_samples: int = typer.Option(24, help="poses the judge checks per 0.1 s step (24: the thesis' 240 Hz); "
                                             "actual positions under dynamic fidelity, setpoints under kinematic"),
    episode_seconds: float = typer.Option(8.0, help="length of an episode in seconds"),
    shield_option: list[str] = typer.Option([], "--shield-option",
                                            help="NAME=VALUE: a field of the shields' configs (repeatable), e.g. "
                                                 "torque_check=true or certified=false"),
    measure_torque: bool = typer.Option(None, "--measure-torque/--no-measure-torque",
                                        help="judge torques (default: only under dynamic fidelity; under kinematic "
                                             "fidelity the inverse dynamics of the setpoints)"),
    torque_limit_scale: float = typer.Option(1.0, help="the judge's torque limits as a share of tau_max (Table 4.5: "
                                                       "0.6; match the braking shield's torque_scale)"),
    out: Path = typer.Option(Path("results"), help="directory of the <scene>.csv files"),
    resume: bool = typer.Option(True, help="skip rows already in the CSV (same configuration, benchmark version "
                                           "and seed); --no-resume reruns them and replaces their rows"),
):
    """Run episodes and write one row per (scene, task, targets, shield, policy, seed) to OUT/<scene>.csv.

    A row's key is its configuration hash, the benchmark version and the seed; a file holds each key once, also
    with several runs on one OUT at the same time (they lock the file while writing)."""
    import scenes
    from benchmark import registry, runner

    scene_list = parse_names(scene, scenes.names(), "scene")
    shield_list = parse_names(shield, registry.SHIELDS, "shield")
    policy_list = [p for p in policy.split(",") if p]
    try:
        for p in policy_list:
            registry.check_policy(p)
    except ValueError as err:
        fail(f"--policy: {err}")
    if not policy_list:
        fail("--policy: no policy given")
    seed_list = parse_seeds(seeds)
    check_device(device)
    options = parse_options(shield_option, "--shield-option")
    try:
        shield_configs = {sh: registry.shield_config(sh, **options) if options else None for sh in shield_list}
        configs = [runner.RunConfig.make(scene=s, shield=sh, policy=p, task=task, targets=targets, episodes=episodes,
                                         worlds=worlds, device=device, fidelity=fidelity,
                                         judge_samples=judge_samples, episode_seconds=episode_seconds,
                                         shield_config=shield_configs[sh], measure_torque=measure_torque,
                                         torque_limit_scale=torque_limit_scale)
                   for s in scene_list for sh in shield_list for p in policy_list]
    except ValueError as err:
        fail(str(err))
    check_out_dir(out)
    if fidelity == "dynamic" and any(c.shield == "braking" and not c.env.resolved_shield_config.torque_check
                                     for c in configs):
        console.print("note: the braking shield checks the setpoints; under dynamic fidelity a saturated drive can "
                      "carry the actual robot past its safety distance (results/thesis/table_4_4.md). "
                      "--shield-option torque_check=true executes only setpoints the drives can follow.",
                      markup=False, highlight=False)
    for s in scene_list:  # a malformed or old CSV: refused before anything runs
        try:
            runner.read_rows(out / f"{s}.csv")
        except ValueError as err:
            fail(str(err))
    with progress_bar() as progress:
        overall = progress.add_task("rows", total=len(configs) * len(seed_list))
        current = {}

        def tick(cfg, seed, done, total):
            key = (cfg, seed)
            if key not in current:
                current[key] = progress.add_task(f"{cfg.scene} {cfg.shield} {cfg.policy} seed {seed}", total=total)
            progress.update(current[key], completed=done)

        def note(text):
            console.print(text, markup=False, highlight=False)

        for cfg in configs:
            try:
                written = runner.run(cfg, seed_list, out, resume=resume, progress=tick, on_note=note)
            except (ValueError, OSError) as err:  # a file changed or broke under us: stop, say which
                fail(str(err))
            progress.update(overall, advance=len(seed_list))
            for row in written:
                console.print(f"{row['scene']} {row['shield']} {row['policy']} seed {row['seed']}: "
                              f"{row['targets_per_second']:.2f} targets/s, collisions {row['collision_any']:.0%}, "
                              f"adjustment {row['adjustment_rate']:.1%}", markup=False, highlight=False)
    leaderboard_cmd(scene=None, out=out, markdown=None)


def _table(out: Path, scene: str | None = None):
    from benchmark import leaderboard, runner

    if scene is not None:
        check_scene(scene)
    try:
        table = leaderboard.aggregate(runner.load_all(out, scene))
    except ValueError as err:
        fail(str(err))
    if not table:
        fail(f"no results in {out}" + ("" if table.note is None else f" ({table.note})"))
    return table


def leaderboard_cmd(
    scene: str = typer.Option(None, help="one scene (default: all CSVs in OUT)"),
    out: Path = typer.Option(Path("results"), help="directory of the <scene>.csv files"),
    markdown: Path = typer.Option(None, help="also write the table as Markdown to this file"),
):
    """The leaderboard from the CSVs: estimates and 95 % intervals.

    Rates: Wilson over the pooled episodes; continuous metrics: t over seeds. Only rows of this benchmark version
    count; the others are left out, with a line saying how many."""
    from benchmark import leaderboard

    table = _table(out, scene)
    if markdown is not None:
        if markdown.is_dir() or not markdown.parent.is_dir():
            fail(f"--markdown {markdown}: not a file in an existing directory")
        try:
            markdown.write_text(leaderboard.markdown(table))
        except OSError as err:
            fail(f"--markdown {markdown}: cannot be written ({err.strerror})")
    console.print(leaderboard.rich_table(table, title=f"Leaderboard ({out}): estimate [95 % interval]"))


def plot_cmd(out: Path = typer.Option(Path("results"), help="directory of the <scene>.csv files")):
    """PNG figures of the leaderboard (OUT/plots/leaderboard.png)."""
    from benchmark import plots

    table = _table(out)
    check_out_dir(Path(out) / "plots")
    try:
        written = plots.plot_leaderboard(table, Path(out) / "plots")
    except OSError as err:
        fail(f"{Path(out) / 'plots'}: cannot be written ({err.strerror})")
    for path in written:
        console.print(f"wrote {path}", markup=False, highlight=False)


def suite_dir(root: Path | None = None) -> Path:
    """A new folder root/<UTC date and time> (root: SUITE_DIR; a suffix -2, -3, ... where that exists already),
    created here, so that two suites started in the same second get a folder each."""
    root = check_out_dir(SUITE_DIR if root is None else Path(root))
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    for n in range(1, 1000):
        path = root / (stamp if n == 1 else f"{stamp}-{n}")
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            continue
    fail(f"{root}: no new folder for {stamp}")


def default_suite(ctx: typer.Context):
    """Without a command: the default suite on the CPU: the static scenes x shields {none, kinematic, qp, braking}
    x policies {random, scripted_reach, bang_bang} (32 episodes of 8 s per row), then the leaderboard. Each suite run writes
    to a new folder results/suite/<UTC date and time>/ and deletes nothing."""
    if ctx.invoked_subcommand is not None:
        return
    console.rule("shieldbench default suite")
    out = suite_dir()
    console.print(f"writing to {out}", markup=False, highlight=False)
    run_cmd(scene=SUITE_SCENES, shield=SUITE_SHIELDS, policy=SUITE_POLICIES, task="reach", targets="single",
            episodes=32, seeds="0", worlds=32, device="cpu", fidelity="kinematic", judge_samples=24,
            episode_seconds=8.0, shield_option=[], measure_torque=None, torque_limit_scale=1.0, out=out,
            resume=True)
