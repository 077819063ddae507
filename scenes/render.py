"""Pictures of a scene: its capsules, obstacles and a few sample poses, drawn with matplotlib (no display needed).

`render_png(scene, path)` draws one world with a few collision-free sample poses (the first opaque, the others
faint); `render_gif(scene, frames, path)` animates robot poses over time (e.g. a short episode).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from scenes.catalog import box_rotation  # noqa: E402

ROBOT_COLOURS = ("#e3702b", "#2b7de3", "#3aa655")
HUMAN_COLOUR = "#c9a27e"
MOVING_COLOUR = "#9b59b6"


def _capsule_surface(p0, p1, radius, n=14):
    """Vertices (3, n, 2n) of a capsule's surface as one closed parametric patch."""
    axis = p1 - p0
    length = np.linalg.norm(axis)
    z = axis / length if length > 1e-9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(z, [1.0, 0.0, 0.0])
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    phi = np.linspace(0, 2 * np.pi, 2 * n)
    theta = np.linspace(-np.pi / 2, np.pi / 2, n)
    ct, st = np.cos(theta)[:, None], np.sin(theta)[:, None]
    along = np.where(st >= 0, length, 0.0) + radius * st
    pts = (p0[:, None, None] + z[:, None, None] * along[None] + radius * ct[None]
           * (x[:, None, None] * np.cos(phi)[None, None] + y[:, None, None] * np.sin(phi)[None, None]))
    return pts


def _box_faces(box):
    rot, c, h = box_rotation(box), np.array(box.center), np.array(box.half_extents)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    corners = corners @ rot.T + c
    faces = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [corners[list(f)] for f in faces]


ELEVATION, AZIMUTH = 22.0, -60.0
_VIEW = np.array([np.cos(np.radians(ELEVATION)) * np.cos(np.radians(AZIMUTH)),
                  np.cos(np.radians(ELEVATION)) * np.sin(np.radians(AZIMUTH)), np.sin(np.radians(ELEVATION))])


def _depth_order(point) -> float:
    """matplotlib has no depth buffer: objects are drawn far to near, by their centre along the view."""
    return 10.0 + float(np.dot(point, _VIEW))


def _draw_static(ax, scene):
    for box in scene.boxes:
        colour = "#8d6e63" if box.name == "table" else ("#37474f" if box.name == "monitor" else "#90a4ae")
        alpha = 0.9 if box.name in ("table", "monitor") else 0.12
        # the table lies under everything: draw it first; walls and the monitor by depth
        order = 0.0 if box.name == "table" else _depth_order(box.center)
        ax.add_collection3d(Poly3DCollection(_box_faces(box), facecolor=colour, edgecolor="none", alpha=alpha,
                                             zorder=order))
    for floor in scene.floors:
        g = np.linspace(-1.0, 1.0, 2)
        xx, yy = np.meshgrid(g, g)
        ax.plot_surface(xx, yy, np.full_like(xx, floor.height), color="#bdbdbd", alpha=0.4, zorder=0.0)


def _draw_capsules(ax, scene, p0, p1, alpha):
    owners = scene.capsules.owner
    for c in range(p0.shape[0]):
        colour = HUMAN_COLOUR if scene.capsules.moving[c] else ROBOT_COLOURS[owners[c] % len(ROBOT_COLOURS)]
        x, y, z = _capsule_surface(p0[c].astype(float), p1[c].astype(float), scene.capsules.radius[c])
        ax.plot_surface(x, y, z, color=colour, alpha=alpha, linewidth=0, shade=True,
                        zorder=_depth_order(0.5 * (p0[c] + p1[c])))


def _draw_moving(ax, scene, world: int):
    if scene.moving is None or not scene.moving.num_rigid:
        return
    m0, m1, mr = (x.numpy()[world, 0] for x in scene.moving.rigid_capsules_now(1))
    for k in range(m0.shape[0]):
        x, y, z = _capsule_surface(m0[k].astype(float), m1[k].astype(float), float(mr[k]))
        ax.plot_surface(x, y, z, color=MOVING_COLOUR, alpha=0.9, linewidth=0, zorder=_depth_order(m0[k]))


def _frame(ax, scene, title):
    ax.set_title(title, fontsize=9)
    ground = [f.height for f in scene.floors] + ([scene.human.placement.position[2]] if scene.human else [])
    lo = np.array([-0.9, -0.9, min(ground, default=-0.2)])
    hi = np.array([0.9, 0.9, 1.6])
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.view_init(elev=ELEVATION, azim=AZIMUTH)


def render_png(scene, path, poses: int = 3, seed: int = 0) -> Path:
    """A picture of world 0 with `poses` collision-free sample poses (needs a scene with >= 1 world)."""
    q = scene.sample_poses(count=poses, seed=seed)
    p0, p1 = (x.numpy()[:, 0] for x in scene.capsule_positions(q, include_moving=False if scene.human is None
                                                                 else True))
    fig = plt.figure(figsize=(7, 6), dpi=110)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    _draw_static(ax, scene)
    _draw_moving(ax, scene, 0)
    for k in range(poses):
        _draw_capsules(ax, scene, p0[k], p1[k], alpha=0.95 if k == 0 else 0.18)
    counts = scene.pair_counts()
    _frame(ax, scene, f"{scene.name}: {scene.spec.description}\n{poses} sample poses; checked pairs: "
                      f"{counts['self']} self, {counts['static']} static, {counts['moving']} moving")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def render_gif(scene, robot_q: np.ndarray, path, human_q: np.ndarray | None = None, fps: int = 10) -> Path:
    """An animation of world 0: robot_q of shape (T, J) (and the human's (T, 8)), one frame per row."""
    frames = robot_q.shape[0]
    q = robot_q[None].astype(np.float32)
    hq = None if human_q is None else human_q[None].astype(np.float32)
    p0, p1 = (x.numpy()[0] for x in scene.capsule_positions(q, hq, include_moving=hq is not None))
    fig = plt.figure(figsize=(6, 5), dpi=90)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)

    def draw(t):
        ax.cla()
        _draw_static(ax, scene)
        _draw_capsules(ax, scene, p0[t], p1[t], alpha=0.95)
        _frame(ax, scene, f"{scene.name}, t = {t / fps:.1f} s")

    anim = animation.FuncAnimation(fig, draw, frames=frames)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(path, writer=animation.PillowWriter(fps=fps))
    plt.close(fig)
    return path
