"""The basketball task (thesis section 5.5, Figure 5.5, Table 5.2): a hoop moves around the robot, a tube on the
last link throws balls, and the policy is rewarded for baskets. Every per-world buffer is a Warp array on the
scene's device; a step is a few launches over all worlds (no Python loop over worlds).

- The hoop: a horizontal ring (radius `hoop.ring_radius`) whose centre moves on a horizontal circle around the
  robot's base, of random radius and height, at a random constant angular velocity (random sign), drawn at every
  episode start and drawn afresh at the end of a step in which a basket was scored.
- The tube: an exit point and an axis fixed in the last link's frame. The task action a_Ta (section 5.4, one
  column after the J joint actions) in [-1, 1] maps linearly to the exit speed [v_min, v_max]. Release rule: a ball
  leaves the tube at the end of every `release_every`-th decision step, from the new setpoints, with velocity =
  exit speed along the tube's axis + the exit point's velocity under the setpoints' joint velocities (a central
  difference of the forward kinematics along qd). Several balls fly at once (one slot per ball, as many as can be
  in the air: `max_flight` / (release_every dt) + 1); a ball whose task action is not a number is not thrown.
- Flight: ballistic under gravity, in closed form (p0 + v0 a - g a^2 / 2 at age a). In each step the balls in the
  air are evaluated at the judge's sample times (t = dt k / n, k = 0..n). A basket: the ball crosses the hoop's
  plane downward within the ring radius of the hoop's centre, in the moving hoop's frame. The plane is horizontal
  at a constant height, so the crossing time has a closed form (the later root of z(a) = h) and the hoop is put
  where it is at that time: exact, where a linear interpolation between samples would misplace the crossing by up
  to g (dt / n)^2 / 8 plus the hoop's own motion. A ball ends when it scores (it is removed), when it falls
  below `landing_height` while descending, or after `max_flight` s.
- Reward terms (benchmark.envs.tasks.term_names): `basket` (+1 per basket) and `aim` (per ball that ends,
  aim_weight * max(0, 1 - d / aim_distance), d its closest approach to the hoop's centre over its flight, at the
  samples and at its plane crossing): a dense shaping term, since a random agent scores about once a minute.
- Observation (s_Ta of section 5.4): the hoop's centre (3, m) and its angular velocity (1, rad/s), after the robot's
  joints and the moving obstacles. The balls in the air are not observed: nothing the policy does reaches them.
- Metric: baskets per episode second (`Episodes.baskets_per_second`, also the row's targets_per_second: the hoop
  is the basketball task's target); a basket in the step of a collision does not count, as a target reached in it
  does not for reach.

`basketball_reference.py` holds the float64 NumPy reference of the flight, the crossing and the hoop's motion.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import warp as wp

from scenes.kinematics import TreeArrays, link_transform

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

wp.set_module_options({"enable_backward": False})

SPEC_FILE = Path(__file__).resolve().parent / "basketball.toml"
FK_STEP = 0.01  # s: the central difference of the tube's exit point along qd (error ~ (FK_STEP |qd|)^2 / 6 x lever)
HOOP_STREAM = 7919  # random streams: one per (world, draw), numbered w * HOOP_STREAM + draw
OBSERVATION_BLOCKS = (("hoop", 3), ("hoop_angular_velocity", 1))


@dataclasses.dataclass(frozen=True)
class BasketballSpec:
    """The task's figures (basketball.toml)."""

    ring_radius: float
    circle_radius: tuple[float, float]
    height: tuple[float, float]
    angular_speed: tuple[float, float]
    tube_link: str
    tube_exit: tuple[float, float, float]
    tube_axis: tuple[float, float, float]
    exit_speed: tuple[float, float]
    release_every: int
    gravity: float
    landing_height: float
    max_flight: float
    basket_reward: float
    aim_weight: float
    aim_distance: float

    def __post_init__(self):
        def positive(name, value):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"basketball: {name} must be a positive number, got {value!r}")

        for name in ("ring_radius", "gravity", "max_flight", "aim_distance"):
            positive(name, getattr(self, name))
        for name in ("circle_radius", "height", "angular_speed", "exit_speed"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"basketball: {name} must be a range [min, max] with min <= max, got {[lo, hi]}")
        if self.circle_radius[0] <= 0 or self.angular_speed[0] < 0 or self.exit_speed[0] < 0:
            raise ValueError("basketball: circle_radius must be > 0, angular_speed and exit_speed >= 0")
        if not (isinstance(self.release_every, int) and self.release_every >= 1):
            raise ValueError(f"basketball: release_every must be a positive integer, got {self.release_every!r}")
        if self.landing_height > self.height[0]:
            raise ValueError(f"basketball: landing_height {self.landing_height} lies above the lowest hoop "
                             f"{self.height[0]}: a ball could be removed before it reaches a hoop")
        if not np.isclose(np.linalg.norm(self.tube_axis), 1.0, atol=1e-6):
            raise ValueError(f"basketball: tube axis must be a unit vector, got {self.tube_axis}")
        if self.aim_weight < 0 or self.basket_reward <= 0:
            raise ValueError("basketball: aim_weight must be >= 0 and basket > 0")

    def slots(self, dt: float) -> int:
        """Balls that can be in the air at once in one world."""
        return int(math.ceil(self.max_flight / (self.release_every * dt) - 1e-9)) + 1


def load_spec(path: Path | None = None) -> BasketballSpec:
    data = tomllib.loads(Path(path or SPEC_FILE).read_text())
    hoop, tube, ball, reward = data["hoop"], data["tube"], data["ball"], data["reward"]
    pair = lambda x: (float(x[0]), float(x[1]))  # noqa: E731
    return BasketballSpec(
        ring_radius=float(hoop["ring_radius"]), circle_radius=pair(hoop["circle_radius"]),
        height=pair(hoop["height"]), angular_speed=pair(hoop["angular_speed"]), tube_link=str(tube["link"]),
        tube_exit=tuple(float(x) for x in tube["exit"]), tube_axis=tuple(float(x) for x in tube["axis"]),
        exit_speed=pair(tube["exit_speed"]), release_every=tube["release_every"], gravity=float(ball["gravity"]),
        landing_height=float(ball["landing_height"]), max_flight=float(ball["max_flight"]),
        basket_reward=float(reward["basket"]), aim_weight=float(reward["aim_weight"]),
        aim_distance=float(reward["aim_distance"]))


@wp.struct
class Params:
    centre: wp.vec3  # the robot's base: the centre of the hoop's circles (its z unused)
    ring_radius: float
    radius_lo: float
    radius_hi: float
    height_lo: float
    height_hi: float
    speed_lo: float
    speed_hi: float
    exit_lo: float
    exit_hi: float
    tube_exit: wp.vec3
    tube_axis: wp.vec3
    gravity: float
    landing_height: float
    max_flight: float
    basket_reward: float
    aim_weight: float
    aim_distance: float


# --------------------------------------------------------------------------------------------------------------
# building blocks
@wp.func
def ball_at(p0: wp.vec3, v0: wp.vec3, age: float, gravity: float):
    """A ball's position at `age` s after it left the tube at p0 with velocity v0 (exact ballistic flight)."""
    return p0 + v0 * age - wp.vec3(0.0, 0.0, 0.5 * gravity * age * age)


@wp.func
def hoop_at(p: Params, radius: float, height: float, angle: float):
    """The hoop's centre at the angle `angle` on its circle."""
    return wp.vec3(p.centre[0] + radius * wp.cos(angle), p.centre[1] + radius * wp.sin(angle), height)


@wp.func
def plane_crossing(p0: wp.vec3, v0: wp.vec3, height: float, gravity: float):
    """The age at which a ball crosses the plane z = height downward (the later root of z(a) = height), or -1 if
    its flight never reaches that height."""
    disc = v0[2] * v0[2] + 2.0 * gravity * (p0[2] - height)
    if disc < 0.0:
        return -1.0
    return (v0[2] + wp.sqrt(disc)) / gravity


# --------------------------------------------------------------------------------------------------------------
# kernels
@wp.kernel
def draw_hoops_kernel(seed: int, mask: wp.array(dtype=wp.int32), p: Params, draws: wp.array(dtype=wp.int32),
                      radius: wp.array(dtype=wp.float32), height: wp.array(dtype=wp.float32),
                      omega: wp.array(dtype=wp.float32), angle: wp.array(dtype=wp.float32)):
    """A new hoop circle in every world with mask[w] != 0: radius, height, |omega| uniform in their ranges, a random
    sign and a uniform start angle (world w's draw k from random stream w * HOOP_STREAM + k)."""
    w = wp.tid()
    if mask[w] == 0:
        return
    state = wp.rand_init(seed, w * HOOP_STREAM + draws[w])
    draws[w] = draws[w] + 1
    radius[w] = p.radius_lo + wp.randf(state) * (p.radius_hi - p.radius_lo)
    height[w] = p.height_lo + wp.randf(state) * (p.height_hi - p.height_lo)
    speed = p.speed_lo + wp.randf(state) * (p.speed_hi - p.speed_lo)
    if wp.randf(state) < 0.5:
        speed = -speed
    omega[w] = speed
    angle[w] = (2.0 * wp.randf(state) - 1.0) * wp.pi


@wp.kernel
def clear_balls_kernel(mask: wp.array(dtype=wp.int32), active: wp.array2d(dtype=wp.int32),
                       next_slot: wp.array(dtype=wp.int32), baskets: wp.array(dtype=wp.int32)):
    w = wp.tid()
    if mask[w] == 0:
        return
    for b in range(active.shape[1]):
        active[w, b] = 0
    next_slot[w] = 0
    baskets[w] = 0


@wp.kernel
def flight_kernel(p: Params, dt: float, samples: int, p0: wp.array2d(dtype=wp.vec3),
                  v0: wp.array2d(dtype=wp.vec3), age: wp.array2d(dtype=wp.float32),
                  active: wp.array2d(dtype=wp.int32), closest: wp.array2d(dtype=wp.float32),
                  radius: wp.array(dtype=wp.float32), height: wp.array(dtype=wp.float32),
                  omega: wp.array(dtype=wp.float32), angle: wp.array(dtype=wp.float32),
                  terminated: wp.array(dtype=wp.int32), reward: wp.array(dtype=wp.float32),
                  term_sums: wp.array2d(dtype=wp.float32), scored: wp.array(dtype=wp.int32),
                  baskets: wp.array(dtype=wp.int32)):
    """One decision step of every ball in the air of world w (in slot order, so the sums are deterministic): the
    judge's samples and the exact crossing of the hoop's plane, baskets, the reward terms of the balls that end,
    then the hoop moves on by omega dt (scored[w] > 0: it is drawn afresh after this kernel)."""
    w = wp.tid()
    r_basket = float(0.0)
    r_aim = float(0.0)
    hits = int(0)
    for b in range(active.shape[1]):
        if active[w, b] == 0:
            continue
        a0 = age[w, b]
        best = closest[w, b]
        for k in range(samples + 1):
            s = dt * float(k) / float(samples)
            d = wp.length(ball_at(p0[w, b], v0[w, b], a0 + s, p.gravity) -
                          hoop_at(p, radius[w], height[w], angle[w] + omega[w] * s))
            best = wp.min(best, d)
        hit = int(0)
        cross = plane_crossing(p0[w, b], v0[w, b], height[w], p.gravity)
        if cross > a0 and cross <= a0 + dt:
            ball = ball_at(p0[w, b], v0[w, b], cross, p.gravity)
            hoop = hoop_at(p, radius[w], height[w], angle[w] + omega[w] * (cross - a0))
            off = wp.length(wp.vec3(ball[0] - hoop[0], ball[1] - hoop[1], 0.0))
            best = wp.min(best, off)
            if off < p.ring_radius:
                hit = 1
        a1 = a0 + dt
        z1 = ball_at(p0[w, b], v0[w, b], a1, p.gravity)[2]
        vz1 = v0[w, b][2] - p.gravity * a1
        ended = hit
        if a1 >= p.max_flight or (z1 < p.landing_height and vz1 < 0.0):
            ended = 1
        if ended == 1:
            active[w, b] = 0
            r_aim += p.aim_weight * wp.max(0.0, 1.0 - best / p.aim_distance)
            if hit == 1:
                r_basket += p.basket_reward
                hits += 1
        else:
            age[w, b] = a1
            closest[w, b] = best
    reward[w] = r_basket + r_aim
    term_sums[w, 0] = term_sums[w, 0] + r_basket
    term_sums[w, 1] = term_sums[w, 1] + r_aim
    scored[w] = hits
    if terminated[w] == 0:
        baskets[w] = baskets[w] + hits
    a = angle[w] + omega[w] * dt
    if a > wp.pi:
        a = a - 2.0 * wp.pi
    elif a < -wp.pi:
        a = a + 2.0 * wp.pi
    angle[w] = a


@wp.kernel
def tube_poses_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32), step: float,
                      out: wp.array2d(dtype=wp.float32)):
    """Rows 3w, 3w + 1, 3w + 2 of out: q - step qd, q, q + step qd of world w."""
    w, j = wp.tid()
    out[3 * w, j] = q[w, j] - step * qd[w, j]
    out[3 * w + 1, j] = q[w, j]
    out[3 * w + 2, j] = q[w, j] + step * qd[w, j]


@wp.kernel
def tube_kernel(tree: TreeArrays, q: wp.array2d(dtype=wp.float32), tube_link: int, p: Params,
                links: wp.array2d(dtype=wp.transform), exit_point: wp.array(dtype=wp.vec3),
                axis: wp.array(dtype=wp.vec3)):
    """Forward kinematics of one pose per thread up to the tube's link; the tube's exit point and axis (world)."""
    pose = wp.tid()
    for link in range(tube_link + 1):
        parent = tree.parent[link]
        parent_tf = wp.transform_identity()
        if parent >= 0:
            parent_tf = links[pose, parent]
        links[pose, link] = link_transform(tree, link, q, pose, parent_tf)
    tf = links[pose, tube_link]
    exit_point[pose] = wp.transform_point(tf, p.tube_exit)
    axis[pose] = wp.transform_vector(tf, p.tube_axis)


@wp.kernel
def release_kernel(p: Params, every: int, step: float, steps: wp.array(dtype=wp.int32),
                   task_action: wp.array2d(dtype=wp.float32), exit_point: wp.array(dtype=wp.vec3),
                   axis: wp.array(dtype=wp.vec3), next_slot: wp.array(dtype=wp.int32),
                   p0: wp.array2d(dtype=wp.vec3), v0: wp.array2d(dtype=wp.vec3), age: wp.array2d(dtype=wp.float32),
                   active: wp.array2d(dtype=wp.int32), closest: wp.array2d(dtype=wp.float32)):
    """A ball leaves the tube of world w at the end of every `every`-th step of its episode, at the exit speed of
    its task action (column 0), plus the exit point's own velocity."""
    w = wp.tid()
    if steps[w] % every != 0:
        return
    a = task_action[w, 0]
    if wp.isnan(a):
        return  # no speed, no ball
    a = wp.clamp(a, -1.0, 1.0)
    speed = p.exit_lo + 0.5 * (a + 1.0) * (p.exit_hi - p.exit_lo)
    point_velocity = (exit_point[3 * w + 2] - exit_point[3 * w]) / (2.0 * step)
    b = next_slot[w]
    next_slot[w] = (b + 1) % active.shape[1]
    p0[w, b] = exit_point[3 * w + 1]
    v0[w, b] = axis[3 * w + 1] * speed + point_velocity
    age[w, b] = 0.0
    active[w, b] = 1
    closest[w, b] = 1.0e9


@wp.kernel
def observe_hoop_kernel(p: Params, radius: wp.array(dtype=wp.float32), height: wp.array(dtype=wp.float32),
                        omega: wp.array(dtype=wp.float32), angle: wp.array(dtype=wp.float32), offset: int,
                        out: wp.array2d(dtype=wp.float32)):
    w = wp.tid()
    c = hoop_at(p, radius[w], height[w], angle[w])
    for i in range(3):
        out[w, offset + i] = c[i]
    out[w, offset + 3] = omega[w]


# --------------------------------------------------------------------------------------------------------------
class BasketballTask:
    """The basketball task's state and phases for one batched environment (one arm; W worlds on its device)."""

    num_task_actions = 1
    observation_size = 4

    def __init__(self, scene, dt: float, samples: int, seed: int, spec: BasketballSpec | None = None):
        self.spec = spec = spec or load_spec()
        if len(scene.agents) != 1:
            raise ValueError(f"basketball: the task throws from one robot's tube; scene {scene.name} has "
                             f"{len(scene.agents)} robots")
        agent = scene.agents[0]
        self.tube_link = scene.tree.index(f"{agent.name}/{spec.tube_link}")
        chain = scene.tree.q_column[: self.tube_link + 1]
        if chain.max(initial=-1) >= scene.num_joints:
            raise ValueError(f"basketball: the tube's link {spec.tube_link} hangs below joints the robot does not "
                             "control")
        self.scene, self.dt, self.samples, self.seed = scene, float(dt), int(samples), int(seed)
        self.device = scene.device
        W, M = scene.num_worlds, spec.slots(dt)
        self.num_worlds, self.num_slots = W, M
        p = Params()
        base = agent.placement.position
        p.centre = wp.vec3(float(base[0]), float(base[1]), float(base[2]))
        p.ring_radius = spec.ring_radius
        p.radius_lo, p.radius_hi = spec.circle_radius
        # heights are above the table top (z = 0); the base stands on it
        p.height_lo, p.height_hi = spec.height
        p.speed_lo, p.speed_hi = spec.angular_speed
        p.exit_lo, p.exit_hi = spec.exit_speed
        p.tube_exit, p.tube_axis = wp.vec3(*spec.tube_exit), wp.vec3(*spec.tube_axis)
        p.gravity, p.landing_height, p.max_flight = spec.gravity, spec.landing_height, spec.max_flight
        p.basket_reward, p.aim_weight, p.aim_distance = spec.basket_reward, spec.aim_weight, spec.aim_distance
        self.params = p

        def zeros(shape, dtype=wp.float32):
            return wp.zeros(shape, dtype=dtype, device=self.device)

        # the hoop: circle radius, height, angular velocity, current angle; draws so far (random streams)
        self.radius, self.height, self.omega, self.angle = zeros(W), zeros(W), zeros(W), zeros(W)
        self.draws = zeros(W, wp.int32)
        # the balls in the air: release point and velocity, age, in the air?, closest approach so far
        self.p0, self.v0 = zeros((W, M), wp.vec3), zeros((W, M), wp.vec3)
        self.age, self.active, self.closest = zeros((W, M)), zeros((W, M), wp.int32), zeros((W, M))
        self.next_slot = zeros(W, wp.int32)
        self.baskets = zeros(W, wp.int32)  # this episode's baskets (not in a terminating step)
        self.scored = zeros(W, wp.int32)  # baskets in the last step
        # the tube's forward kinematics: 3 poses per world (q -+ FK_STEP qd, q)
        self._poses = zeros((3 * W, scene.num_joints))
        self._links = wp.empty((3 * W, self.tube_link + 1), dtype=wp.transform, device=self.device)
        self._exit, self._axis = zeros(3 * W, wp.vec3), zeros(3 * W, wp.vec3)

    # ----------------------------------------------------------------------------------------------------------
    def reset(self, mask: wp.array):
        """Worlds with mask[w] != 0 (int32, (W,)) start an episode: a new hoop, no ball in the air, no basket."""
        wp.launch(draw_hoops_kernel, dim=self.num_worlds, inputs=[self.seed, mask, self.params, self.draws],
                  outputs=[self.radius, self.height, self.omega, self.angle], device=self.device)
        wp.launch(clear_balls_kernel, dim=self.num_worlds, inputs=[mask],
                  outputs=[self.active, self.next_slot, self.baskets], device=self.device)

    def step(self, q: wp.array, qd: wp.array, steps: wp.array, task_action: wp.array, terminated: wp.array,
             reward: wp.array, term_sums: wp.array):
        """After the robot's step: the balls in the air fly through it (reward terms into reward (W,) and term_sums
        columns 0, 1), the hoop moves on (drawn afresh where a basket was scored), and a new ball leaves the tube
        at the new setpoints q, qd (W, J) with the speed of task_action (W, 1). `steps`: each world's steps this
        episode, this one included."""
        W = self.num_worlds
        wp.launch(flight_kernel, dim=W,
                  inputs=[self.params, self.dt, self.samples, self.p0, self.v0, self.age, self.active, self.closest,
                          self.radius, self.height, self.omega, self.angle, terminated],
                  outputs=[reward, term_sums, self.scored, self.baskets], device=self.device)
        wp.launch(draw_hoops_kernel, dim=W, inputs=[self.seed, self.scored, self.params, self.draws],
                  outputs=[self.radius, self.height, self.omega, self.angle], device=self.device)
        self._tube(q, qd)
        wp.launch(release_kernel, dim=W,
                  inputs=[self.params, self.spec.release_every, FK_STEP, steps, task_action, self._exit, self._axis],
                  outputs=[self.next_slot, self.p0, self.v0, self.age, self.active, self.closest],
                  device=self.device)

    def _tube(self, q: wp.array, qd: wp.array):
        wp.launch(tube_poses_kernel, dim=q.shape, inputs=[q, qd, FK_STEP], outputs=[self._poses], device=self.device)
        wp.launch(tube_kernel, dim=3 * self.num_worlds,
                  inputs=[self.scene.device_tree, self._poses, self.tube_link, self.params],
                  outputs=[self._links, self._exit, self._axis], device=self.device)

    def tube(self, q: wp.array, qd: wp.array) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(exit point, axis, exit point velocity) of the tube at setpoints q, qd (W, J), as host arrays (W, 3)."""
        self._tube(q, qd)
        e, a = self._exit.numpy().reshape(-1, 3, 3), self._axis.numpy().reshape(-1, 3, 3)
        return e[:, 1], a[:, 1], (e[:, 2] - e[:, 0]) / (2 * FK_STEP)

    def observe(self, out: wp.array, offset: int):
        """Write s_Ta (hoop centre, angular velocity) into columns offset .. offset + 3 of out (W, obs_size)."""
        wp.launch(observe_hoop_kernel, dim=self.num_worlds,
                  inputs=[self.params, self.radius, self.height, self.omega, self.angle, offset], outputs=[out],
                  device=self.device)

    def hoop_centres(self) -> np.ndarray:
        """(W, 3) the hoops' centres now."""
        out = wp.empty((self.num_worlds, 4), dtype=wp.float32, device=self.device)
        self.observe(out, 0)
        return out.numpy()[:, :3]

    def view(self, world: int = 0) -> TaskView:
        """The hoop and the balls in the air of one world now, on the host: what a viewer draws during the next
        step (`TaskView.at(s)`, s in [0, dt] from the step's start)."""
        return TaskView(spec=self.spec, centre=np.array(self.params.centre), radius=float(self.radius.numpy()[world]),
                        height=float(self.height.numpy()[world]), omega=float(self.omega.numpy()[world]),
                        angle=float(self.angle.numpy()[world]), p0=self.p0.numpy()[world].astype(np.float64),
                        v0=self.v0.numpy()[world].astype(np.float64), age=self.age.numpy()[world].astype(np.float64),
                        active=self.active.numpy()[world] != 0)


@dataclasses.dataclass
class TaskView:
    """One world's hoop and balls at a step's start (host arrays), for drawing."""

    spec: BasketballSpec
    centre: np.ndarray
    radius: float
    height: float
    omega: float
    angle: float
    p0: np.ndarray  # (M, 3)
    v0: np.ndarray
    age: np.ndarray  # (M,)
    active: np.ndarray  # (M,) bool

    def at(self, s: float, segments: int = 32) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`s` s into the step: the ring as line segments (starts, ends: (segments, 3)) and the balls in the air
        (n, 3)."""
        a = self.angle + self.omega * s
        c = np.array([self.centre[0] + self.radius * np.cos(a), self.centre[1] + self.radius * np.sin(a),
                      self.height])
        phi = np.linspace(0, 2 * np.pi, segments + 1)
        ring = c + self.spec.ring_radius * np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
        age = self.age[self.active] + s
        balls = self.p0[self.active] + self.v0[self.active] * age[:, None]
        balls[:, 2] -= 0.5 * self.spec.gravity * age ** 2
        return ring[:-1], ring[1:], balls
