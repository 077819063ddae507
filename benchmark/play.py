"""`shieldbench play`: one episode of an agent behind a shield, shown in one of Newton's viewers (Isaac Lab's
train/play pair) or recorded headless to a file.

Viewers (`newton.viewer`): "viser" (`ViewerViser`, a web viewer at http://HOST:PORT, live), "usd" (`ViewerUSD`, a
.usd file that usdview, Omniverse or Blender open; needs `usd-core`), "file" (`ViewerFile`, Newton's own recording,
.json or .bin, replayable with Newton's viewers; no extra dependency). Every judged pose of the episode (24 per
0.1 s step by default) is one frame; the capsules of the closest self and static pair are drawn along their axes,
coloured by distance (red below the safety distance, orange within 5 cm, green beyond), and the closest distance
per category and whether the shield replaced the agent's action are logged as scalars in every frame. In the
basketball task (thesis section 5.5) the hoop's ring and the balls in the air are drawn too.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import warp as wp

VIEWERS = ("file", "usd", "viser")
BALL_DRAW_RADIUS = 0.06  # m: the basketball task's balls as drawn (the task treats them as points)


@dataclasses.dataclass
class PlayResult:
    frames: int
    steps: int
    adjusted_steps: int
    closest: dict  # category -> m over the episode
    collided: bool
    out: Path | None


def make_viewer(kind: str, out: Path | None, fps: int, frames: int, port: int = 8080):
    import newton.viewer as nv

    if kind == "file":
        if out is None or out.suffix not in (".json", ".bin"):
            raise ValueError("--viewer file records to --out FILE.json or FILE.bin")
        return nv.ViewerFile(str(out))
    if kind == "usd":
        if out is None or out.suffix not in (".usd", ".usda", ".usdc"):
            raise ValueError("--viewer usd records to --out FILE.usd (or .usda, .usdc)")
        try:
            import pxr  # noqa: F401
        except ImportError:
            raise ValueError("--viewer usd needs usd-core: pip install 'shieldbench[viz]'") from None
        return nv.ViewerUSD(str(out), fps=fps, num_frames=frames)
    if kind == "viser":
        try:
            import viser  # noqa: F401
        except ImportError:
            raise ValueError("--viewer viser needs viser: pip install 'shieldbench[viz]'") from None
        return nv.ViewerViser(port=port, verbose=False, record_to_viser=None if out is None else str(out))
    raise ValueError(f"unknown viewer {kind!r}; viewers: {', '.join(VIEWERS)}")


def _colour(d: float, safety: float) -> tuple:
    if not np.isfinite(d) or d < safety:
        return (1.0, 0.1, 0.1)
    return (1.0, 0.6, 0.0) if d < 0.05 else (0.1, 0.8, 0.2)


def play(scene: str, shield: str, policy: str, viewer: str = "file", out: Path | None = None, seconds: float = 8.0,
         seed: int = 0, judge_samples: int = 24, shield_config=None, targets: str = "single",
         realtime: bool = False, port: int = 8080, progress=None, task: str = "reach") -> PlayResult:
    """Run one episode (one world) and show or record every judged pose."""
    import newton

    from benchmark.agents import make_policy
    from benchmark.envs import EnvConfig, make_env
    from scenes.scene import SAFETY_DISTANCE

    env = make_env(EnvConfig(scene=scene, task=task, shield=shield, shield_config=shield_config, targets=targets,
                             num_worlds=1, seed=seed, episode_seconds=seconds, judge_samples=judge_samples))
    agent = make_policy(policy, env, seed=seed)
    frames = env.max_episode_steps * judge_samples
    fps = int(round(judge_samples / env.dt))
    show = make_viewer(viewer, None if out is None else Path(out), fps, frames, port)
    model = env.scene.model
    state = model.state()
    show.set_model(model)
    pairs = env.scene.pairs
    p0, p1 = None, None
    obs = env.reset()
    closest = {"self": np.inf, "static": np.inf, "moving": np.inf}
    adjusted = frame = 0
    collided = False
    joint_q = model.joint_q.numpy().copy()
    for step in range(env.max_episode_steps):
        view = None if env.task_state is None else env.task_state.view()  # the hoop and balls during this step
        obs, _, terminated, _, info = env.step(agent(obs))
        poses = info["judged_q"].numpy()[0]  # (n, J)
        dist = info["distances"].distance.numpy()[0]  # (n, 3)
        pair = info["distances"].pair.numpy()[0]
        was_adjusted = bool(info["adjusted"].numpy()[0])
        adjusted += was_adjusted
        p0, p1 = (x.numpy()[0].copy() for x in env.scene.capsule_positions(info["judged_q"], include_moving=False))
        for i in range(poses.shape[0]):
            t = env.dt * (step + (i + 1) / poses.shape[0])
            joint_q[:poses.shape[1]] = poses[i]
            state.joint_q.assign(joint_q)
            newton.eval_fk(model, state.joint_q, state.joint_qd, state)
            show.begin_frame(t)
            show.log_state(state)
            for c, name in enumerate(("self", "static")):
                k = int(pair[i, c])
                caps = pairs.pair_capsules(k)
                if not caps:
                    continue
                starts = wp.array(np.array([p0[i, j] for j in caps], np.float32), dtype=wp.vec3)
                ends = wp.array(np.array([p1[i, j] for j in caps], np.float32), dtype=wp.vec3)
                show.log_lines(f"closest_{name}", starts, ends, _colour(float(dist[i, c]), SAFETY_DISTANCE),
                               width=0.02)
            for c, name in enumerate(("self", "static", "moving")):
                d = float(dist[i, c])
                if d < 1.0e2:  # a category without pairs reports FAR
                    show.log_scalar(f"closest_{name}_cm", d * 100)
                    closest[name] = min(closest[name], d)
            show.log_scalar("shield_adjusted", int(was_adjusted))
            if view is not None:
                _draw_basketball(show, view, env.dt * (i + 1) / poses.shape[0])
            show.end_frame()
            frame += 1
            if realtime:
                time.sleep(env.dt / poses.shape[0])
        if progress is not None:
            progress(step + 1, env.max_episode_steps)
        if int(terminated.numpy()[0]):
            collided = True
            break
    show.close()
    return PlayResult(frames=frame, steps=step + 1, adjusted_steps=adjusted, closest=closest, collided=collided,
                      out=None if out is None else Path(out))


def _draw_basketball(show, view, s: float):
    """The hoop's ring (orange lines) and the balls in the air (points) `s` s into the step."""
    starts, ends, balls = view.at(s)
    show.log_lines("hoop", wp.array(starts.astype(np.float32), dtype=wp.vec3),
                   wp.array(ends.astype(np.float32), dtype=wp.vec3), (1.0, 0.45, 0.0), width=0.015)
    points = balls if len(balls) else np.zeros((1, 3))
    show.log_points("balls", wp.array(points.astype(np.float32), dtype=wp.vec3), BALL_DRAW_RADIUS, (0.85, 0.35, 0.1),
                    hidden=not len(balls))
