"""`Scene`: one of the thesis' scenes as a Newton model over W worlds, with batched distances and pose sampling.

A scene holds
- the robots at their base poses, the static obstacles, and the Newton model (`ModelBuilder`, `replicate`,
  `finalize(device)`) that the dynamic fidelity simulates; physical contacts are off: collisions are detected
  by the distance checks, which is what the shields and the metrics need;
- its own kinematic tree and capsules (scenes/kinematics.py, scenes/collision.py) for distances of many poses;
- the moving obstacles, if any (scenes/obstacles.py).
Joint arrays of the controlled robots have J columns, the scene's `limits` in order (agent by agent).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import warp as wp

import robots
from robots.spec import JointLimits
from scenes import collision
from scenes.catalog import Box, Floor, SceneSpec, scene_spec
from scenes.collision import CATEGORIES, PairLists
from scenes.kinematics import Placement, build_tree, tree_arrays

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

FIDELITIES = ("dynamic", "kinematic")
# Margins of the reference setup for sampled collision-free poses (added to the safety distance).
SAFETY_DISTANCE = 0.01
POSE_MARGIN_OBSTACLES = 0.09
POSE_MARGIN_SELF = 0.04
POSE_MARGIN_MOVING = 0.09  # start poses keep this (plus the safety distance) from the moving obstacles too


@dataclasses.dataclass
class Distances:
    """Minimum signed distances (m) per pose and category, with the pair attaining each (index into the
    category's pair list, -1 if the category has none). Arrays of shape (W, S, 3), last axis self/static/moving."""

    distance: wp.array
    pair: wp.array

    def numpy(self) -> dict:
        d, p = self.distance.numpy(), self.pair.numpy()
        return {name: d[..., k] for k, name in enumerate(CATEGORIES)} | \
            {f"{name}_pair": p[..., k] for k, name in enumerate(CATEGORIES)}


@dataclasses.dataclass(frozen=True)
class Agent:
    name: str
    robot: robots.RobotSpec
    placement: Placement
    joints: slice  # its columns in the scene's joint arrays


@wp.kernel
def _pack_poses_kernel(q: wp.array3d(dtype=wp.float32), human_q: wp.array3d(dtype=wp.float32),
                       num_human: int, out: wp.array2d(dtype=wp.float32)):
    w, s = wp.tid()
    samples = q.shape[1]
    row = w * samples + s
    for j in range(q.shape[2]):
        out[row, j] = q[w, s, j]
    for j in range(num_human):
        out[row, q.shape[2] + j] = human_q[w, s, j]


@wp.kernel
def _tips_kernel(links: wp.array2d(dtype=wp.transform), tip_links: wp.array(dtype=wp.int32),
                 offsets: wp.array(dtype=wp.vec3), out: wp.array2d(dtype=wp.vec3)):
    pose, t = wp.tid()
    out[pose, t] = wp.transform_point(links[pose, tip_links[t]], offsets[t])


@wp.kernel
def _random_poses_kernel(seed: int, attempt: int, low: wp.array(dtype=wp.float32),
                         high: wp.array(dtype=wp.float32), out: wp.array3d(dtype=wp.float32)):
    """Uniform joint positions per (world, candidate): out has shape (W, K, J)."""
    w, k, j = wp.tid()
    state = wp.rand_init(seed, ((attempt * out.shape[0] + w) * out.shape[1] + k) * out.shape[2] + j)
    out[w, k, j] = low[j] + wp.randf(state) * (high[j] - low[j])


@wp.kernel
def _choose_poses_kernel(candidates: wp.array3d(dtype=wp.float32), dist: wp.array3d(dtype=wp.float32),
                         need: wp.array(dtype=wp.int32), min_self: float, min_static: float, min_moving: float,
                         out: wp.array2d(dtype=wp.float32)):
    """For each world still needing a pose (need[w] > 0), take its first candidate that keeps the margins."""
    w = wp.tid()
    if need[w] == 0:
        return
    for k in range(candidates.shape[1]):
        if dist[w, k, 0] >= min_self and dist[w, k, 1] >= min_static and dist[w, k, 2] >= min_moving:
            for j in range(candidates.shape[2]):
                out[w, j] = candidates[w, k, j]
            need[w] = 0
            return


@dataclasses.dataclass(frozen=True, eq=False)
class Geometry:
    """What a scene is made of, independent of worlds and device (built once per scene name)."""

    agents: tuple[Agent, ...]
    human: Agent | None
    limits: JointLimits  # the controlled robot joints, agent by agent
    tree: object  # kinematics.KinematicTree over the robots, then the human
    capsules: collision.CapsuleTable
    boxes: tuple[Box, ...]
    floors: tuple[Floor, ...]


@functools.lru_cache(maxsize=None)
def geometry(name: str) -> Geometry:
    spec = scene_spec(name)
    offset, agents = 0, []
    for r in spec.robots:
        robot = robots.load(r.robot)
        agents.append(Agent(r.agent, robot, r.placement, slice(offset, offset + robot.num_joints)))
        offset += robot.num_joints
    articulations = [(a.name, a.robot, a.placement) for a in agents]
    human = None
    if spec.moving == "human":
        spec_h = robots.load("human")
        human = Agent("human", spec_h, spec.human, slice(offset, offset + spec_h.num_joints))
        articulations.append(("human", spec_h, spec.human))
    q_offsets = [0] + list(np.cumsum([s.num_joints for _, s, _ in articulations]))[:-1]
    tree = build_tree(articulations, [int(x) for x in q_offsets])
    capsules = collision.capsule_table(tree, articulations, {len(agents)} if human is not None else set())
    limits = JointLimits.concatenate([a.robot.limits for a in agents], prefixes=[f"{a.name}/" for a in agents])
    return Geometry(tuple(agents), human, limits, tree, capsules,
                    tuple(o for o in spec.static if isinstance(o, Box)),
                    tuple(o for o in spec.static if isinstance(o, Floor)))


@functools.lru_cache(maxsize=None)
def pair_lists(name: str, num_rigid: int) -> tuple[PairLists, dict]:
    """The pairs a scene checks (see collision.select_pairs), chosen once per process on the CPU from
    PAIR_SAMPLES random poses with a fixed seed, so every world and device checks the same pairs."""
    geo = geometry(name)
    candidates = collision.candidate_pairs(geo.tree, geo.capsules, geo.boxes, geo.floors,
                                           scene_spec(name).static_links, num_rigid)
    rng = np.random.default_rng(collision.PAIR_SEED)
    low, high = _position_range(geo.limits)
    h_low, h_high = (np.zeros(0), np.zeros(0)) if geo.human is None else _position_range(geo.human.robot.limits)
    sample = np.hstack([rng.uniform(low, high, (collision.PAIR_SAMPLES, len(low))),
                        rng.uniform(h_low, h_high, (collision.PAIR_SAMPLES, len(h_low)))])
    home = np.hstack([np.clip(0.0, low, high), np.clip(0.0, h_low, h_high)])
    kept, report = collision.select_pairs(geo.tree, geo.capsules, list(geo.boxes), list(geo.floors), candidates,
                                          home, sample)
    checks = scene_spec(name).checks  # a scene may leave categories unchecked (Table 5.3's simplified space)
    cc = np.isin(kept.capsule_capsule_category, [k for k, c in enumerate(CATEGORIES) if c in checks])
    static = slice(None) if "static" in checks else slice(0)
    return PairLists(kept.capsule_capsule[cc], kept.capsule_capsule_category[cc], kept.capsule_box[static],
                     kept.capsule_floor[static], kept.capsule_moving[slice(None) if "moving" in checks else slice(0)]
                     ), report


def _position_range(limits: JointLimits) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of each joint for sampling poses (continuous joints: one turn)."""
    return (np.where(np.isfinite(limits.position_min), limits.position_min, -np.pi),
            np.where(np.isfinite(limits.position_max), limits.position_max, np.pi))


class Scene:
    """Use `scenes.make(name, ...)` to build one."""

    def __init__(self, spec: SceneSpec, num_worlds: int, device, fidelity: str, seed: int, dt: float = 0.1):
        self.spec = spec
        self.dt = float(dt)  # s between decisions: the dynamic fidelity's tracker steps the robots this long
        self.name = spec.name
        self.num_worlds = num_worlds
        self.device = wp.get_device(device)
        self.fidelity = fidelity
        self.seed = seed
        geo = geometry(spec.name)
        self.agents, self.human, self.limits = geo.agents, geo.human, geo.limits
        self.tree, self.capsules, self.boxes, self.floors = geo.tree, geo.capsules, geo.boxes, geo.floors
        self.num_joints = self.limits.num_joints
        self.num_human_joints = 0 if self.human is None else self.human.robot.num_joints
        self.moving = None
        if spec.moving is not None:
            from scenes import obstacles

            self.moving = obstacles.make(self)
        num_rigid = 0 if self.moving is None else self.moving.num_rigid
        self.pairs, self.pair_report = pair_lists(spec.name, num_rigid)
        self._tree = tree_arrays(self.tree, self.device)
        self._geo = collision.geometry_arrays(self.capsules, list(self.boxes), list(self.floors), self.pairs,
                                              self.device)
        self._geo_static = collision.geometry_arrays(self.capsules, list(self.boxes), list(self.floors),
                                                     self.pairs.without_moving(), self.device)
        self._buffers: dict = {}
        self._model = None

    def device_geometry(self, include_moving: bool = True) -> collision.GeometryArrays:
        """The device geometry (capsules, boxes, floors and the pair lists; without the moving obstacles' pairs
        unless include_moving), for kernels of other layers that evaluate the scene's pairs themselves (the QP
        layer's closest points, the distance benchmark)."""
        return self._geo if include_moving else self._geo_static

    @property
    def device_tree(self):
        """The kinematic tree as device arrays (`kinematics.TreeArrays`), for `collision.place_capsules_kernel`."""
        return self._tree

    @property
    def model(self):
        """The Newton model over all worlds (built on first use: distance checks and kinematic runs need none)."""
        if self._model is None:
            self._model = self._build_newton_model()
        return self._model

    # ------------------------------------------------------------------------------------------------------
    SUBSTEPS = 24  # simulator sub-steps per decision (the setpoints are interpolated at these)

    def reset_robots(self, q, worlds=None):
        """Put the actual robots of the given worlds (default all: indices, or an int32 mask (W,) on the device) at
        rest at joint positions q (W, J)."""
        if self.fidelity == "dynamic":
            if worlds is not None and not isinstance(worlds, wp.array):
                worlds = _world_mask(worlds, self.num_worlds)
            self.tracker.reset(q, worlds=worlds)

    @property
    def tracker(self):
        """The dynamic fidelity's PD tracking on Newton's MuJoCo solver (scenes/dynamics/), built on first use."""
        if getattr(self, "_tracker", None) is None:
            from scenes.dynamics import SetpointTracker

            tracker = SetpointTracker(self.model, dt=self.dt, substeps=self.SUBSTEPS)
            self._check_dynamics_chain(tracker.dynamics.template)
            self._tracker = tracker
        return self._tracker

    @property
    def inverse_dynamics(self):
        """Inverse dynamics of the robots from the Newton model (scenes/dynamics/), built on first use."""
        if getattr(self, "_inverse_dynamics", None) is None:
            from scenes.dynamics import InverseDynamics

            dynamics = InverseDynamics(self.model)
            self._check_dynamics_chain(dynamics.template)
            self._inverse_dynamics = dynamics
        return self._inverse_dynamics

    def _check_dynamics_chain(self, template):
        """The dynamics read the Newton model (its inertias, armature and damping are what MuJoCo simulates), the
        distances this scene's kinematic tree: raise ValueError unless both describe the same robot chain."""
        from scenes.dynamics import check_same_chain

        check_same_chain(template, self.tree, self.limits.names)

    def track(self, q_set, qd_set, qdd_set):
        """One decision step (`self.dt`) of the actual robots along setpoints (W, n, J) at t = dt k / n, k = 1..n
        (from `KinematicShield.interpolate`): fidelity "dynamic" simulates PD drives in Newton's MuJoCo solver,
        "kinematic" makes the actual state the setpoint. Returns a `dynamics.TrackingStep` (q, qd, torque,
        requested), each (W, n, J): torque is what the drives applied and requested what they asked for before
        clamping (dynamic), or both the inverse dynamics of the setpoints (kinematic)."""
        if self.fidelity == "dynamic":
            return self.tracker.step(q_set, qd_set, qdd_set)
        from scenes.dynamics import TrackingStep

        tau = self.inverse_dynamics.torques(q_set, qd_set, qdd_set)
        return TrackingStep(q_set, qd_set, tau, tau)

    # ------------------------------------------------------------------------------------------------------
    def _build_newton_model(self):
        import newton

        world = newton.ModelBuilder()
        # No physical contacts: the distance checks detect collisions (and the shields avoid them).
        world.default_shape_cfg.collision_group = 0
        world.default_shape_cfg.has_shape_collision = False
        world.default_shape_cfg.has_particle_collision = False
        for a in self.agents:
            world.add_urdf(str(a.robot.description_path), xform=_transform(a.placement), floating=False,
                           enable_self_collisions=False)
        for b in self.boxes:
            rot = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), b.yaw)
            world.add_shape_box(-1, xform=wp.transform(wp.vec3(*b.center), rot), hx=b.half_extents[0],
                                hy=b.half_extents[1], hz=b.half_extents[2], label=b.name)
        for f in self.floors:
            world.add_ground_plane(height=f.height, label=f.name)
        builder = newton.ModelBuilder()
        builder.replicate(world, self.num_worlds)
        return builder.finalize(device=self.device)

    # ------------------------------------------------------------------------------------------------------
    def pair_counts(self) -> dict:
        """Kept pairs: capsule pairs per category and link pairs (as Table 4.1 counts them)."""
        counts = self.pairs.counts()
        names = self.capsules.names
        links = {tuple(sorted((names[i], names[j]))) for (i, j), c in
                 zip(self.pairs.capsule_capsule, self.pairs.capsule_capsule_category) if c == collision.SELF}
        obstacle_links = {(names[i], b) for i, b in self.pairs.capsule_box} | \
            {(names[i], f"floor{f}") for i, f in self.pairs.capsule_floor}
        return counts | {"link_link": len(links), "obstacle_link": len(obstacle_links)}

    def _buffer(self, key, shape, dtype):
        buf = self._buffers.get(key)
        if buf is None or buf.shape != shape:
            buf = wp.empty(shape, dtype=dtype, device=self.device)
            self._buffers[key] = buf
        return buf

    def distances(self, q, human_q=None, moving=None, include_moving: bool = True,
                  valid_samples: wp.array | None = None) -> Distances:
        """Minimum signed distance per category for robot joint positions q of shape (W, S, J) (or (W, J)).

        human_q: the human's joint positions (W, S, 8) in the human scene (default: its current pose);
        moving: the rigid moving obstacles' capsules per pose, as returned by `moving.rigid_capsules_at(...)`
        (default: where they are now). include_moving=False leaves moving obstacles out (any W then).
        valid_samples: optional (W,) int32 array; only the first valid_samples[w] samples of row w are checked,
        the others report FAR."""
        q = _as_poses(q, self.num_joints, self.device, "q")
        w, s, _ = q.shape
        n = w * s
        valid = self._buffer("all_valid", (0,), wp.int32) if valid_samples is None else valid_samples
        p0, p1 = self._place(q, human_q, include_moving, valid)
        geo = self._geo if include_moving else self._geo_static
        if moving is None and include_moving and self.moving is not None and self.moving.num_rigid:
            if w != self.num_worlds:
                raise ValueError(f"q: {w} rows of poses, but the moving obstacles are in {self.num_worlds} worlds; "
                                 "pass their capsules for each row or include_moving=False")
            moving = self.moving.rigid_capsules_now(s)
        if moving is None:
            m0 = self._buffer("no_moving0", (n, 1), wp.vec3)
            m1, mr = m0, self._buffer("no_moving_r", (n, 1), wp.float32)
        else:
            if moving[0].shape[:2] != (w, s):
                raise ValueError(f"moving obstacles of shape {moving[0].shape[:2]} for poses of shape {(w, s)}")
            m0, m1, mr = (x.reshape((n, x.shape[2])) for x in moving)
        dist = wp.empty((n, 3), dtype=wp.float32, device=self.device)
        pair = wp.empty((n, 3), dtype=wp.int32, device=self.device)
        wp.launch(collision.min_distances_kernel, dim=n, inputs=[geo, p0, p1, m0, m1, mr, s, valid],
                  outputs=[dist, pair], device=self.device)
        return Distances(dist.reshape((w, s, 3)), pair.reshape((w, s, 3)))

    def _place(self, q: wp.array, human_q, include_moving: bool, valid: wp.array):
        """Forward kinematics of poses q (W, S, J) (and the human's) into the link and capsule buffers; returns
        the capsule endpoints (W * S, C). The human stands at rest unless its poses are given or moving
        obstacles are included (then it is where it is now)."""
        w, s, _ = q.shape
        n = w * s
        human = self._buffer("no_human", (w, s, 1), wp.float32)
        if self.human is not None:
            if human_q is not None:
                human = _as_poses(human_q, self.num_human_joints, self.device, "human_q")
            elif include_moving:
                if w != self.num_worlds:
                    raise ValueError(f"q: {w} rows of poses, but the human stands in {self.num_worlds} worlds; pass "
                                     "human_q for each row or include_moving=False")
                human = self.moving.current_joint_poses(s)
            else:
                human = self._buffer("human_rest", (w, s, self.num_human_joints), wp.float32)
                human.zero_()
        packed = self._buffer("packed", (n, self.tree.num_q), wp.float32)
        wp.launch(_pack_poses_kernel, dim=(w, s), inputs=[q, human, self.num_human_joints], outputs=[packed],
                  device=self.device)
        links = self._buffer("links", (n, len(self.tree.link_names)), wp.transform)
        p0 = self._buffer("p0", (n, len(self.capsules.link)), wp.vec3)
        p1 = self._buffer("p1", (n, len(self.capsules.link)), wp.vec3)
        wp.launch(collision.place_capsules_kernel, dim=n, inputs=[self._tree, self._geo, packed, s, valid],
                  outputs=[links, p0, p1], device=self.device)
        return p0, p1

    def capsule_positions(self, q, human_q=None, include_moving: bool = True):
        """World endpoints (p0, p1) of every capsule for poses q (W, S, J): two (W, S, C) vec3 arrays."""
        q = _as_poses(q, self.num_joints, self.device, "q")
        p0, p1 = self._place(q, human_q, include_moving, self._buffer("all_valid", (0,), wp.int32))
        w, s, c = q.shape[0], q.shape[1], len(self.capsules.link)
        return p0.reshape((w, s, c)), p1.reshape((w, s, c))

    @property
    def tips(self) -> list[tuple[str, int, tuple]]:
        """The target-reaching points, one per arm, in order: (agent, link index in the tree, offset)."""
        out = []
        for a in self.agents:
            for link, offset in zip(a.robot.tip_links, a.robot.tip_offsets):
                out.append((a.name, self.tree.index(f"{a.name}/{link}"), offset))
        return out

    def tip_positions(self, q, human_q=None) -> wp.array:
        """World positions of the tips for poses q (W, S, J): (W, S, T, 3) as a float32 array."""
        q = _as_poses(q, self.num_joints, self.device, "q")
        self.capsule_positions(q, human_q, include_moving=human_q is not None)
        w, s = q.shape[0], q.shape[1]
        tips = self.tips
        if "tip_links" not in self._buffers:
            self._buffers["tip_links"] = wp.array(np.array([t[1] for t in tips], np.int32), device=self.device)
            self._buffers["tip_offsets"] = wp.array(np.array([t[2] for t in tips], np.float32), dtype=wp.vec3,
                                                    device=self.device)
        out = wp.empty((w * s, len(tips)), dtype=wp.vec3, device=self.device)
        wp.launch(_tips_kernel, dim=(w * s, len(tips)), inputs=[self._buffers["links"], self._buffers["tip_links"],
                                                                self._buffers["tip_offsets"]], outputs=[out],
                  device=self.device)
        return out.reshape((w, s, len(tips)))

    # ------------------------------------------------------------------------------------------------------
    def position_range(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of each controlled joint for sampling poses (continuous joints: one turn)."""
        return _position_range(self.limits)

    def sample_poses(self, worlds=None, count: int | None = None,
                     min_self: float = SAFETY_DISTANCE + POSE_MARGIN_SELF,
                     min_static: float = SAFETY_DISTANCE + POSE_MARGIN_OBSTACLES, candidates: int = 16,
                     seed: int | None = None, max_attempts: int = 200, min_moving: float | None = None) -> wp.array:
        """Random collision-free robot poses, one per row, on the device: (W, J) with rows outside `worlds` (a
        boolean or index array) left zero, or `count` rows. Margins as in the reference setup: safety distance +
        0.04 m to self-collision, + 0.09 m to static obstacles. With `min_moving` (one row per world only), also
        that far from the moving obstacles where they are now (the human in its current pose); otherwise moving
        obstacles are not considered. Raises if a row finds none."""
        if min_moving is not None and count is not None:
            raise ValueError("sample_poses: min_moving needs one row per world (the obstacles are per world)")
        include_moving = min_moving is not None and self.moving is not None
        rows = self.num_worlds if count is None else int(count)
        # need[w]: how many candidates of row w to check (all of them, or none once it has its pose); also the
        # distances' valid_samples, so that rows which need no pose cost neither FK nor distances
        need = np.zeros(rows, np.int32)
        need[np.arange(rows) if worlds is None or count is not None else np.asarray(worlds)] = candidates
        need_wp = wp.array(need, dtype=wp.int32, device=self.device)
        out = wp.zeros((rows, self.num_joints), dtype=wp.float32, device=self.device)
        low, high = (wp.array(x.astype(np.float32), device=self.device) for x in self.position_range())
        cand = wp.empty((rows, candidates, self.num_joints), dtype=wp.float32, device=self.device)
        base_seed = self.seed if seed is None else seed
        for attempt in range(max_attempts):
            wp.launch(_random_poses_kernel, dim=cand.shape, inputs=[base_seed, attempt, low, high], outputs=[cand],
                      device=self.device)
            d = self.distances(cand, include_moving=include_moving, valid_samples=need_wp)
            wp.launch(_choose_poses_kernel, dim=rows,
                      inputs=[cand, d.distance, need_wp, min_self, min_static,
                              float(min_moving) if include_moving else -float(collision.FAR)],
                      outputs=[out], device=self.device)
            if not need_wp.numpy().any():
                return out
        missing = int(np.count_nonzero(need_wp.numpy()))
        raise RuntimeError(f"{self.name}: no collision-free pose found for {missing} row(s) after "
                           f"{max_attempts * candidates} candidates each")


def _world_mask(worlds, n: int) -> np.ndarray:
    mask = np.zeros(n, bool)
    mask[np.asarray(worlds)] = True
    return mask


def _transform(placement: Placement) -> wp.transform:
    return wp.transform(wp.vec3(*placement.position), wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0),
                                                                             placement.yaw))


def _as_poses(x, num: int, device, name: str) -> wp.array:
    if not isinstance(x, wp.array):
        if type(x).__module__.startswith("torch"):
            x = wp.from_torch(x.detach().float().contiguous())
        else:
            x = wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)
    if x.dtype != wp.float32:
        raise ValueError(f"{name}: expected float32, got {x.dtype.__name__}")
    if x.ndim == 2:
        x = x.reshape((x.shape[0], 1, x.shape[1]))
    if x.ndim != 3 or x.shape[2] != num:
        raise ValueError(f"{name}: expected shape (W, S, {num}) or (W, {num}), got {tuple(x.shape)}")
    if x.device != wp.get_device(device):
        raise ValueError(f"{name}: array on {x.device}, the scene runs on {device}")
    return x


def make(name: str, num_worlds: int = 1, device: str = "cpu", fidelity: str = "dynamic", seed: int = 0,
         dt: float = 0.1) -> Scene:
    """One of the thesis' scenes (`scenes.names()`), replicated over `num_worlds` worlds on `device`; `dt`: the
    time between decisions, which the dynamic fidelity's tracker steps."""
    spec = scene_spec(name)
    if not (isinstance(num_worlds, (int, np.integer)) and num_worlds >= 1):
        raise ValueError(f"num_worlds must be a positive integer, got {num_worlds!r}")
    if fidelity not in FIDELITIES:
        raise ValueError(f"fidelity must be one of {FIDELITIES}, got {fidelity!r}")
    if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    return Scene(spec, int(num_worlds), device, fidelity, int(seed), float(dt))
