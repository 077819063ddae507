"""`shieldbench qp-sweep`: the QP safety layer's tuning sweep (benchmark.qp_sweep), with a progress bar; finished
rows are kept and a rerun continues."""

from __future__ import annotations

from pathlib import Path

import typer

from benchmark.cli.common import check_device, check_out_dir, check_scene, console, fail, progress_bar


def _floats(text: str, what: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        values = []
    if not values or any(not v >= 0 for v in values):
        fail(f"--{what}: expected comma-separated non-negative numbers, got {text!r}")
    return values


def qp_sweep_cmd(
    scene: str = typer.Option(..., help="scene name (the static scenes: one_iiwa, two_iiwas, three_iiwas, armar6)"),
    dampings: str = typer.Option("0.5,1,2,4", help="comma-separated dampings xi"),
    influence: str = typer.Option("0.2,0.3,0.5", help="comma-separated influence distances d_i (m)"),
    safety: str = typer.Option("0.01,0.03", help="comma-separated safety distances d_s (m)"),
    episodes: int = typer.Option(64, min=1, help="episodes per setting and policy"),
    worlds: int = typer.Option(64, min=1, help="worlds run in parallel"),
    episode_seconds: float = typer.Option(8.0, help="length of an episode in seconds"),
    seed: int = typer.Option(0, min=0),
    device: str = typer.Option("cpu", help="Warp device: cpu, cuda, ..."),
    out: Path = typer.Option(Path("results/qp_sweep"), help="directory of <scene>.csv and <scene>.png"),
):
    """Tune the QP layer: damping x influence distance x safety distance, random and scripted agent; one CSV row
    per setting and policy, the plot, and the best setting (fewest collision episodes, then target points/s)."""
    from benchmark import qp_sweep

    check_scene(scene)
    check_device(device)
    check_out_dir(out)
    settings = qp_sweep.grid(_floats(dampings, "dampings"), _floats(influence, "influence"),
                             _floats(safety, "safety"))
    if not settings:
        fail("no setting with safety distance < influence distance in the grid")
    with progress_bar() as progress:
        task = progress.add_task(f"qp sweep {scene}", total=len(settings) * len(qp_sweep.POLICIES))

        def tick(done, total, row):
            progress.update(task, completed=done)
            if row is not None:
                console.print(f"damping {row['damping']:g}, d_i {row['influence_distance']:g} m, d_s "
                              f"{row['safety_distance']:g} m, {row['policy']}: collisions "
                              f"{row['collision_share']:.0%}, {row['targets_per_second']:.2f} targets/s, adjustment "
                              f"{row['adjustment_rate']:.1%}, infeasible {row['infeasible_share']:.2%} "
                              f"({row['seconds']:.0f} s)", markup=False, highlight=False)

        rows = qp_sweep.sweep(scene, settings, out, episodes=episodes, worlds=worlds,
                              episode_seconds=episode_seconds, seed=seed, device=device, progress=tick)
    chosen = [r for r in rows if r["episodes"] == episodes and r["worlds"] == worlds
              and r["episode_seconds"] == episode_seconds and r["seed"] == seed]
    png = qp_sweep.plot(chosen, scene, out / f"{scene}.png")
    top, base = qp_sweep.best(chosen), qp_sweep.old_default(chosen)
    console.print(f"wrote {out / (scene + '.csv')} and {png}", markup=False, highlight=False)
    for label, s in (("best", top), ("old default", base)):
        if s is not None:
            console.print(f"{label}: damping {s['damping']:g}, influence {s['influence_distance']:g} m, safety "
                          f"{s['safety_distance']:g} m: {s['collision_episodes']}/{s['episodes']} episodes with a "
                          f"collision (random {s['collision_random']:.0%}, scripted {s['collision_scripted_reach']:.0%}"
                          f"), {s['targets_per_second']:.2f} targets/s", markup=False, highlight=False)
