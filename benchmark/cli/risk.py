"""`shieldbench risk ...`: the data-based risk estimators of thesis chapter 5 (`benchmark.risk`): generate the
rollout data, train the networks, calibrate the risk shield's threshold, sweep it (Figure 5.3)."""

from __future__ import annotations

from pathlib import Path

import typer

from benchmark.cli.common import check_device, check_scene, console, fail, progress_bar

risk_app = typer.Typer(help="Data-based risk estimators (thesis chapter 5): data, networks, threshold, Figure 5.3",
                       no_args_is_help=True)


def _moving_scene(scene: str):
    from scenes.catalog import scene_spec

    check_scene(scene)
    if not scene_spec(scene).moving:
        fail(f"--scene {scene}: no moving obstacles (the risk estimators are for space, ball, human)")


@risk_app.command("data")
def data_cmd(
    scene: str = typer.Option(..., help="space, ball or human"),
    points: int = typer.Option(327680, min=1, help="tuples (s_t, a_t, s_t+1, q) to generate (whole chunks)"),
    out: Path = typer.Option(None, help="the dataset's folder (default runs/risk-data/SCENE)"),
    horizon: int = typer.Option(None, min=1, help="N backup steps after the random action (default: 20 for space "
                                                  "and ball, 30 for human, as the thesis)"),
    worlds: int = typer.Option(1024, min=1, help="worlds rolled out at once"),
    steps_per_chunk: int = typer.Option(16, min=1, help="decision steps per chunk (a chunk: worlds x steps)"),
    seed: int = typer.Option(0, min=0),
    device: str = typer.Option("cpu", help="Warp device"),
    backup: Path = typer.Option(None, help="the backup policy whose rollouts label the tuples (a policy.pt; default "
                                           "the scene's results/policies/SCENE-backup-s0/policy.pt)"),
    agent: Path = typer.Option(None, help="a trained task policy (policy.pt): its states and its actions plus noise "
                                          "instead of the backup task's starts and random actions (not the thesis')"),
    agent_noise: float = typer.Option(0.3, help="std of the Gaussian noise on the agent's actions (with --agent)"),
):
    """Generate (or complete: finished chunks are kept) the rollout dataset of a scene (section 5.3.1)."""
    from benchmark.risk import dataset

    _moving_scene(scene)
    check_device(device)
    out = out or Path("runs/risk-data") / scene
    if backup is not None and not backup.is_file():
        fail(f"risk data: --backup {backup} is not a file (a backup policy's policy.pt)")
    if agent is not None and not agent.is_file():
        fail(f"risk data: --agent {agent} is not a file (a trained task policy's policy.pt)")
    try:
        with progress_bar() as bar:
            task = bar.add_task(f"risk data {scene}", total=1)
            meta = dataset.generate(scene, out, points, horizon=horizon, seed=seed, device=device, worlds=worlds,
                                    steps_per_chunk=steps_per_chunk, backup=backup, agent=agent,
                                    agent_noise=agent_noise,
                                    progress=lambda done, total: bar.update(task, completed=done, total=total))
    except ValueError as err:
        fail(str(err))
    n = sum(c["points"] for c in meta["chunks"].values())
    pos = sum(c["positives"] for c in meta["chunks"].values())
    console.print(f"{out}: {n} tuples, {100 * pos / max(n, 1):.1f} % with q = 1 (N = {meta['horizon']})",
                  markup=False, highlight=False)


@risk_app.command("train")
def train_cmd(
    data: list[Path] = typer.Option(..., help="a dataset folder (shieldbench risk data); repeat it to train on "
                                              "several together (same scene, horizon and backup policy)"),
    network: str = typer.Option(..., help="action (variant A) or state (variants B1, B2a, B2b)"),
    out: Path = typer.Option(None, help="where network.pt and metrics.json go (default results/risk/SCENE-NETWORK)"),
    epochs: int = typer.Option(20, min=1),
    seed: int = typer.Option(0, min=0),
):
    """Train a risk network on a dataset (section 5.3.2); prints its held-out accuracy, precision and recall."""
    from benchmark.risk import dataset, training

    try:
        meta = dataset.read_meta(data[0])
        out = out or Path("results/risk") / f"{meta['scene']}-{network}"
        with progress_bar() as bar:
            task = bar.add_task(f"risk network {meta['scene']} {network}", total=epochs)
            metrics = training.train(data, network, out, training.RiskTrainConfig(epochs=epochs, seed=seed),
                                     progress=lambda done, total, loss: bar.update(task, completed=done))
    except ValueError as err:
        fail(str(err))
    for variant, m in metrics.items():
        console.print(f"{variant}: accuracy {m['accuracy']:.3f} precision {m['precision']:.3f} recall "
                      f"{m['recall']:.3f} AUC {m['auc']:.3f} ({m['points']} held-out tuples, "
                      f"{100 * m['positive_share']:.1f} % q = 1)", markup=False, highlight=False)
    if len(data) > 1:
        import json

        for folder, per_variant in json.loads((out / "metrics.json").read_text())["held_out_per_dataset"].items():
            console.print(f"  {folder}: " + ", ".join(f"{v} AUC {m['auc']:.3f} ({m['points']} tuples, "
                                                      f"{100 * m['positive_share']:.1f} % q = 1)"
                                                      for v, m in per_variant.items()), markup=False, highlight=False)
    console.print(f"wrote {out}/network.pt", markup=False, highlight=False)


@risk_app.command("calibrate")
def calibrate_cmd(
    scene: str = typer.Option(..., help="space, ball or human"),
    variant: str = typer.Option("A", help="A, B1, B2a or B2b"),
    rate: float = typer.Option(..., help="the initial adjustment rate asked for, in % (Table 5.1: e.g. 14.0)"),
    worlds: int = typer.Option(64, min=1),
    steps: int = typer.Option(40, min=1, help="decisions per world from the episodes' starts"),
    seed: int = typer.Option(0, min=0),
    device: str = typer.Option("cpu"),
    network: Path = typer.Option(None, help="the risk network (default the scene's results/risk/SCENE-*/network.pt)"),
    backup: Path = typer.Option(None, help="the backup policy (default results/policies/SCENE-backup-s0/policy.pt)"),
):
    """The threshold q_Th at which a random agent's initial adjustment rate is RATE (Table 5.1's operating points)."""
    from benchmark.risk import study

    _moving_scene(scene)
    check_device(device)
    if not 0 < rate < 100:
        fail(f"--rate must be a percentage in (0, 100), got {rate}")
    for name, path in (("--network", network), ("--backup", backup)):
        if path is not None and not path.is_file():
            fail(f"risk calibrate: {name} {path} is not a file")
    try:
        with progress_bar() as bar:
            task = bar.add_task(f"calibrate {scene} {variant}", total=10)
            cal = study.calibrate(scene, variant, rate / 100, worlds=worlds, steps=steps, seed=seed, device=device,
                                  network=str(network or ""), policy=str(backup or ""),
                                  progress=lambda done, total: bar.update(task, completed=done, total=total))
    except ValueError as err:
        fail(str(err))
    for t, r in cal.history:
        console.print(f"q_Th {t:.5f}: adjustment rate {100 * r:.2f} %", markup=False, highlight=False)
    console.print(f"threshold {cal.threshold:.5f} (rate {100 * cal.rate:.2f} %, asked {rate:.2f} %)", markup=False,
                  highlight=False)


@risk_app.command("sweep")
def sweep_cmd(
    scene: list[str] = typer.Option(["space", "ball", "human"], "--scene", help="scenes (repeatable)"),
    worlds: int = typer.Option(64, min=1),
    seconds: float = typer.Option(60.0, min=1.0, help="episode length: the longest time until collision observed"),
    device: str = typer.Option("cpu"),
    out: Path = typer.Option(Path("results/thesis")),
):
    """Figure 5.3: a random agent's time until collision against its adjustment rate over a sweep of thresholds,
    per scene and variant; OUT/figure_5_3.{json,md,png} (rows already in the json are kept)."""
    from benchmark.risk import study

    for s in scene:
        _moving_scene(s)
    check_device(device)
    with progress_bar() as bar:
        task = bar.add_task("figure 5.3", total=1)
        rows = study.figure_5_3(out, scenes=tuple(scene), worlds=worlds, seconds=seconds, device=device,
                                progress=lambda done, total: bar.update(task, completed=done, total=total))
    study.plot_figure_5_3(rows, out / "figure_5_3.png")
    text = study.markdown_figure_5_3(rows)
    (out / "figure_5_3.md").write_text(text)
    console.print(text, markup=False, highlight=False)
