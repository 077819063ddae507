"""`shieldbench train` (PPO with rsl-rl behind a shield) and `shieldbench perf train` (env steps/s with updates)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from benchmark.cli.common import check_device, check_scene, console, fail, parse_ints, parse_options

# rsl-rl prints a block per iteration to stdout, which the trainer sends to RUN/train.log: the bar goes to stderr
_bar_console = Console(file=sys.stderr, width=None if Console(file=sys.stderr).is_terminal else 120)


def register(app: typer.Typer, perf_app: typer.Typer):
    app.command("train")(train_cmd)
    app.command("thesis")(thesis_cmd)
    app.command("play")(play_cmd)
    perf_app.command("train")(perf_train)


def _env_config(scene, task, targets, shield, shield_option, penalty, worlds, device, seed, fidelity, reward_on,
                judge_samples, episode_seconds, bookkeeping="auto", backup_continue=0.0,
                backup_observation="thesis", shaping=None):
    from benchmark import registry
    from benchmark.envs import EnvConfig
    from benchmark.training import training_bookkeeping

    check_scene(scene)
    check_device(device)
    options = parse_options(shield_option, "--shield-option")
    try:
        shield_config = registry.shield_config(shield, **options) if options else None
        return EnvConfig(scene=scene, task=task, targets=targets, shield=shield, shield_config=shield_config,
                         penalty=penalty, num_worlds=worlds, device=device, seed=seed, fidelity=fidelity,
                         reward_on=reward_on, judge_samples=judge_samples, episode_seconds=episode_seconds,
                         backup_continue=backup_continue, backup_observation=backup_observation,
                         bookkeeping=training_bookkeeping(scene, bookkeeping, task), **(shaping or {}))
    except ValueError as err:
        fail(str(err))


def train_cmd(
    scene: str = typer.Option("one_iiwa", help="scene name"),
    task: str = typer.Option("reach", help="reach or velocity"),
    targets: str = typer.Option("single", help="single, alternating or simultaneous"),
    shield: str = typer.Option("braking", help="the shield the agent learns behind"),
    shield_option: list[str] = typer.Option([], "--shield-option", help="NAME=VALUE of the shield's config"),
    penalty: str = typer.Option(None, help="soft or hard: the penalty baselines of Table 3.1 (default: none)"),
    worlds: int = typer.Option(512, min=1, help="worlds trained in parallel"),
    device: str = typer.Option("cpu", help="cpu or cuda (Warp and torch)"),
    seed: int = typer.Option(0, min=0, help="seed of the environment, the policy's initialisation and its noise"),
    fidelity: str = typer.Option("kinematic", help="kinematic or dynamic (the actual robot tracked in Newton)"),
    reward_on: str = typer.Option("actual", help="actual or setpoints: the tips the reach reward measures"),
    judge_samples: int = typer.Option(24, help="poses the judge checks per step (collisions end episodes)"),
    episode_seconds: float = typer.Option(8.0, help="episode length (s)"),
    bookkeeping: str = typer.Option("auto", help="auto, host or device: where the per-step bookkeeping runs (auto: "
                                                 "on the device in static scenes, no host read per step)"),
    backup_continue: float = typer.Option(0.0, help="backup task: the share of episodes without a collision after "
                                                   "which the next goes on from where it ended (0: random starts)"),
    backup_observation: str = typer.Option("thesis", help="backup task: thesis, or relative (also each robot "
                                                          "capsule's vector to the nearest rigid moving obstacle)"),
    reach_bonus: float = typer.Option(0.0, help="reach task: reward per target reached (the thesis' agents: 5)"),
    action_penalty: float = typer.Option(0.0, help="reach task: penalty weight for actions near +-1 (thesis' 0.4)"),
    braking_penalty: float = typer.Option(0.0, help="reach task: penalty weight for a braking rollout within 5 cm "
                                                    "of a collision (braking shield; the thesis' agents: 0.5)"),
    iterations: int = typer.Option(300, min=1, help="PPO iterations in total"),
    steps_per_iteration: int = typer.Option(24, min=1, help="env steps per world and iteration"),
    learning_rate: float = typer.Option(1e-3, help="initial learning rate (adaptive schedule)"),
    entropy_coef: float = typer.Option(0.005, help="entropy bonus"),
    save_every: int = typer.Option(25, min=1, help="iterations between checkpoints"),
    out: Path = typer.Option(None, help="the run directory (default runs/<scene>-<targets>-<shield>-s<seed>)"),
    resume: bool = typer.Option(False, help="continue the run in --out from its latest checkpoint"),
    init_from: Path = typer.Option(None, help="start the actor from this policy file (results/policies/<name>/"
                                              "policy.pt); critic, optimiser and noise afresh"),
):
    """Train a PPO task agent (rsl-rl's OnPolicyRunner) behind a shield: TensorBoard logs, checkpoints, resume,
    and the exported policy RUN/policy.pt (use it as --policy ppo:RUN/policy.pt)."""
    from benchmark.training import TrainConfig, train

    env = _env_config(scene, task, targets, shield, shield_option, penalty, worlds, device, seed, fidelity,
                      reward_on, judge_samples, episode_seconds, bookkeeping, backup_continue,
                      backup_observation, shaping={"reach_bonus": reach_bonus, "action_penalty": action_penalty,
                                                   "braking_penalty": braking_penalty})
    try:
        cfg = TrainConfig(env=env, iterations=iterations, steps_per_iteration=steps_per_iteration,
                          learning_rate=learning_rate, entropy_coef=entropy_coef, save_every=save_every,
                          init_from="" if init_from is None else str(init_from))
    except ValueError as err:
        fail(str(err))
    out = out or Path("runs") / f"{scene}-{targets if task == 'reach' else task}-{shield}-s{seed}"
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total} it"),
               TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=_bar_console) as bar:
        task_id = bar.add_task(f"train {scene} {shield}", total=iterations, info="")

        def progress(done, total, r):
            rate = r["env_steps"] / max(r["wall_clock_s"], 1e-9)
            info = f"{r['env_steps']:.2e} steps, {rate:.2e} steps/s, reward {r['mean_reward']:+.4f}"
            if "targets_per_second" in r:
                info += f", {r['targets_per_second']:.2f} targets/s, collisions {r['collision']:.1%}"
            bar.update(task_id, completed=done, total=total, info=info)

        try:
            result = train(cfg, out, resume=resume, progress=progress)
        except ValueError as err:
            fail(str(err))
    console.print(f"{result.iterations} iterations, {result.env_steps:.3e} env steps in {result.wall_clock_s:.0f} s; "
                  f"policy: {result.policy} (--policy ppo:{result.policy}); TensorBoard: {out / 'tensorboard'}",
                  markup=False, highlight=False)


def perf_train(
    scene: str = typer.Option("one_iiwa", help="scene name"),
    shield: str = typer.Option("braking", help="shield"),
    worlds: str = typer.Option("1,1024,4096,16384", help="comma-separated world counts"),
    device: str = typer.Option("cpu", help="Warp and torch device"),
    iterations: int = typer.Option(3, min=1, help="timed PPO iterations per world count (after one warm-up)"),
    fidelity: str = typer.Option("kinematic", help="kinematic or dynamic"),
    judge_samples: int = typer.Option(24, help="poses the training environment's judge checks per step"),
    bookkeeping: str = typer.Option("auto", help="auto, host or device (see `shieldbench train`)"),
    shield_option: list[str] = typer.Option([], "--shield-option", help="NAME=VALUE of the shield's config, e.g. "
                                                                        "certified=false (the sampled check)"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """Training throughput: env steps per second including PPO updates (rsl-rl), per world count."""
    import json
    import tempfile

    from rich.table import Table

    from benchmark import machine
    from benchmark.training import TrainConfig, train

    rows = []
    for w in parse_ints(worlds):
        env = _env_config(scene, "reach", "single", shield, shield_option, None, w, device, 0, fidelity, "actual",
                          judge_samples, 8.0, bookkeeping)
        cfg = TrainConfig(env=env, iterations=1 + iterations, save_every=10**6)
        with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as tmp:
            stamps = []
            train(cfg, Path(tmp), progress=lambda d, n, r: stamps.append(time.perf_counter()))
        # timed: the iterations after the first (which compiles kernels and allocates)
        seconds = stamps[-1] - stamps[0]
        steps = iterations * cfg.env_steps_per_iteration
        rows.append({"worlds": w, "env_steps_per_s": steps / seconds, "seconds_per_iteration": seconds / iterations})
    where = machine.describe(device)
    table = Table(title=f"PPO training throughput, {scene}, {shield} shield {' '.join(shield_option)}, {fidelity} "
                        f"fidelity, judge {judge_samples} per step, {env.bookkeeping} bookkeeping, updates included"
                        f"\n{where}")
    for col in ("worlds", "env steps/s", "s per iteration"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(str(r["worlds"]), f"{r['env_steps_per_s']:.3e}", f"{r['seconds_per_iteration']:.3f}")
    console.print(table)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"scene": scene, "shield": shield, "shield_options": shield_option,
                                   "device": device, "fidelity": fidelity, "judge_samples": judge_samples,
                                   "bookkeeping": env.bookkeeping,
                                   "machine": where, "rows": rows}, indent=1) + "\n")


def thesis_cmd(
    table: str = typer.Option("4.3", help="the thesis table: 3.1 (velocity maximisation: mapping vs penalties), "
                                          "4.3 (trained agents behind the braking shield), 4.4 "
                                          "(ARMAR-6 with and without the shield), 4.5 (torque limits at 60 %), 4.7 "
                                          "(learned backup policies), 4.8 (with 4.9: the learned-backup shield), 5.1 "
                                          "(reaching trained behind the risk shield), 5.3 (risk shield vs QP layer)"),
    publish: Path = typer.Option(None, help="first copy this finished training run to results/policies/<row>/"),
    device: str = typer.Option("cpu", help="Warp device for the evaluation"),
    worlds: int = typer.Option(300, min=1, help="worlds evaluated in parallel"),
    out: Path = typer.Option(Path("results/thesis"), help="where the evaluation rows and the table go"),
    scene: list[str] = typer.Option([], "--scene", help="Tables 4.7 / 4.8: evaluate only these scenes' rows "
                                                       "(repeatable; the others' stored rows are kept)"),
):
    """The thesis' trained-agent table beside ours: every committed policy evaluated on 900 episodes of 8 s,
    written to OUT/table_<N>.md (rows without a policy say "not trained yet")."""
    from benchmark import backup_study, thesis
    from benchmark.cli.common import progress_bar

    from benchmark.risk import study as risk_study

    if table not in thesis.TABLES and table not in backup_study.TABLES and table not in risk_study.TABLES:
        fail(f"--table: {table!r}; tables: {', '.join((*thesis.TABLES, *backup_study.TABLES, *risk_study.TABLES))}")
    check_device(device)
    if table in risk_study.TABLES:  # the risk shield's study (chapter 5.5)
        with progress_bar() as bar:
            task = bar.add_task(f"table {table}", total=1)
            run, show = {"5.1": (risk_study.table_5_1, risk_study.markdown_table_5_1),
                         "5.3": (risk_study.table_5_3, risk_study.markdown_table_5_3)}[table]
            rows = run(out, device=device, progress=lambda done, total: bar.update(task, completed=done, total=total))
        text = show(rows)
        (out / f"table_{table.replace('.', '_')}.md").write_text(text)
        console.print(text, markup=False, highlight=False)
        return
    if scene and table not in backup_study.TABLES:
        fail(f"--scene: only Tables {', '.join(backup_study.TABLES)} are evaluated per scene")
    if table in backup_study.TABLES:  # the learned backup's study (section 4.6.2)
        unknown = [s for s in scene if s not in backup_study.SCENES]
        if unknown:
            fail(f"--scene: {', '.join(map(repr, unknown))}; Table {table} has the scenes "
                 f"{', '.join(backup_study.SCENES)}")
        with progress_bar() as bar:
            task = bar.add_task(f"table {table}", total=1)
            rows = backup_study.evaluate(table, out, device=device, scenes=tuple(scene) or backup_study.SCENES,
                                         progress=lambda done, total: bar.update(task, completed=done, total=total))
        text = backup_study.markdown(table, rows)
        (out / f"table_{table.replace('.', '_')}.md").write_text(text)
        console.print(text, markup=False, highlight=False)
        return
    if publish is not None:
        try:
            console.print(f"published {thesis.publish(publish)}", markup=False, highlight=False)
        except (ValueError, OSError) as err:
            fail(f"--publish: {err}")
    with progress_bar() as bar:
        task = bar.add_task(f"table {table}", total=1)
        results = thesis.evaluate(table, out, device=device, worlds=worlds,
                                  progress=lambda cfg, seed, done, total: bar.update(task, completed=done,
                                                                                    total=total))
    text = thesis.markdown(table, results)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"table_{table.replace('.', '_')}.md").write_text(text)
    console.print(text, markup=False, highlight=False)


def play_cmd(
    policy: str = typer.Option("random", help="random, scripted_reach, bang_bang or ppo:PATH"),
    scene: str = typer.Option("one_iiwa", help="scene name"),
    shield: str = typer.Option("braking", help="shield"),
    shield_option: list[str] = typer.Option([], "--shield-option", help="NAME=VALUE of the shield's config"),
    targets: str = typer.Option("single", help="single, alternating or simultaneous"),
    task_name: str = typer.Option("reach", "--task", help="reach, velocity, backup or basketball (draws the hoop and "
                                                        "balls)"),
    viewer: str = typer.Option("file", help="file (Newton's recording, .json/.bin), usd (.usd file) or viser "
                                            "(live web viewer)"),
    out: Path = typer.Option(None, help="the recording (file, usd; optional for viser: a .viser recording)"),
    seconds: float = typer.Option(8.0, help="episode length (s)"),
    seed: int = typer.Option(0, min=0),
    port: int = typer.Option(8080, help="viser: the web viewer's port"),
):
    """Watch one episode of an agent behind a shield in Newton's viewers, or record it headless to a file; the
    closest pairs are drawn (red below the safety distance) and the shield's interventions logged per frame."""
    from benchmark import play, registry
    from benchmark.cli.common import progress_bar

    check_scene(scene)
    options = parse_options(shield_option, "--shield-option")
    try:
        registry.check_policy(policy)
        config = registry.shield_config(shield, **options) if options else None
        with progress_bar() as bar:
            task = bar.add_task(f"play {scene} {shield} {policy}", total=1)
            result = play.play(scene, shield, policy, viewer, out, seconds=seconds, seed=seed, shield_config=config,
                               targets=targets, realtime=viewer == "viser", port=port, task=task_name,
                               progress=lambda k, n: bar.update(task, completed=k, total=n))
    except ValueError as err:
        fail(str(err))
    closest = ", ".join(f"{k} {v * 100:.2f} cm" for k, v in result.closest.items() if v < 1e2)
    console.print(f"{result.steps} steps ({result.frames} frames), shield adjusted {result.adjusted_steps}, closest "
                  f"{closest}, {'collided' if result.collided else 'no collision'}"
                  + (f"; recorded to {result.out}" if result.out else ""), markup=False, highlight=False)
