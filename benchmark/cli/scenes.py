"""`shieldbench scenes`, `render`, `record`: the scenes, drawn and animated."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from benchmark.cli.common import check_scene, console


def register(app: typer.Typer):
    app.command("render")(render)
    app.command("record")(record)
    app.command("scenes")(scene_table)


def render(
    scene: str = typer.Option(..., help="scene name"),
    out: Path = typer.Option(..., help="PNG file to write"),
    poses: int = typer.Option(3, min=1, help="collision-free sample poses to draw"),
    seed: int = typer.Option(0),
):
    """Draw a scene: all links and obstacles, with a few sample poses."""
    import scenes
    from scenes import render as draw

    check_scene(scene)
    s = scenes.make(scene, fidelity="kinematic", seed=seed)
    if s.moving is not None:
        s.moving.reset()
    console.print(f"wrote {draw.render_png(s, out, poses=poses, seed=seed)}")



def record(
    scene: str = typer.Option(..., help="scene name"),
    out: Path = typer.Option(..., help="GIF file to write"),
    shield: str = typer.Option("braking", help="shield name"),
    policy: str = typer.Option("scripted_reach", help="random or scripted_reach"),
    seconds: float = typer.Option(4.0, min=0.1, help="length of the recorded episode"),
    seed: int = typer.Option(0),
):
    """Record a short episode of one world as an animated GIF (setpoints at every decision step)."""
    from benchmark.agents import make_policy
    from benchmark.envs import make_env
    from scenes import render as draw

    check_scene(scene)
    env = make_env(scene, shield=shield, num_worlds=1, seed=seed, episode_seconds=seconds)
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

