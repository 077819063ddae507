"""Moving obstacles of the thesis' scenes (section 4.6, Fig. 4.7), one independent instance per world.

- `Space` (deterministic): a space station and an asteroid on fixed elliptic orbits around the robot; their
  position at any future time is known exactly.
- `Ball` (stochastic): a ball thrown at 6 m/s from a random point on a sphere around the robot, aimed at a
  point of the robot in a random collision-free pose; a new ball once it has missed. Until then its flight is
  ballistic and predictable.
- `Human` (stochastic): the human model next to the table, both arms driven through its own kinematic shield by
  a scripted reaching controller towards random targets. Its future is not predictable: background rollouts
  see it where it is now.

Rigid obstacles are capsules (a sphere is a capsule of zero length), given per world and sample time as three
arrays (p0, p1, radius) of shape (W, S, M). All state lives on the scene's device; randomness comes from
per-world counters and the scene's seed, so the same seed gives the same obstacles on every device.
"""

from __future__ import annotations

import numpy as np
import warp as wp

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

# ---------------------------------------------------------------------------------------------------------------
# Space: FACTS "Moving obstacles" (centre, radii, tilt, period, lag)
# ---------------------------------------------------------------------------------------------------------------
ORBIT_CENTRE = wp.constant(wp.vec3(-0.1, 0.0, 0.8))
# semi-axes along x and y before the tilt, and the tilt about the x axis (rad)
STATION_ORBIT_A, STATION_ORBIT_B, STATION_TILT = 0.65, 0.8, 0.35
ASTEROID_ORBIT_A, ASTEROID_ORBIT_B, ASTEROID_TILT = 0.75, 0.8, -0.35
ORBIT_PERIOD = 5.0  # s
ASTEROID_LAG = 2.0  # s behind the station
STATION_HALF_LENGTH = 0.15  # a 0.3 m truss of radius 0.06 (0.42 m across with its caps)
STATION_RADIUS = 0.06
ASTEROID_RADIUS = 0.17

# Ball
BALL_RADIUS = 0.12
BALL_SPEED = 6.0
THROW_SPHERE_CENTRE = wp.constant(wp.vec3(0.0, 0.0, 0.5))
THROW_SPHERE_RADIUS = 2.5
THROW_MIN_HEIGHT = 0.2  # throws start above the table top
MISS_MARGIN_TIME = 0.3  # s after the planned hit without a collision: missed
GRAVITY = 9.81


class MovingObstacles:
    """Interface: `reset(worlds)`, `step(dt)`, `rigid_capsules_at(times)`, `observation()`."""

    num_rigid = 0  # rigid capsules per world (the human's capsules come from the scene's kinematic tree)
    observation_size = 0

    def __init__(self, scene):
        self.scene = scene
        self.device = scene.device
        self.num_worlds = scene.num_worlds
        self.time = wp.zeros(self.num_worlds, dtype=wp.float32, device=self.device)

    def rigid_capsules_now(self, samples: int):
        return self.rigid_capsules_at(np.zeros(samples))


# ---------------------------------------------------------------------------------------------------------------
@wp.func
def orbit_point(k: int, t: float, phase: float):
    """Position of orbiting object k at time t (the station's phase offset `phase`)."""
    omega = 2.0 * wp.pi / ORBIT_PERIOD
    angle = omega * t + phase
    a = float(STATION_ORBIT_A)
    b = float(STATION_ORBIT_B)
    tilt = float(STATION_TILT)
    if k == 1:
        angle = angle - omega * ASTEROID_LAG
        a = float(ASTEROID_ORBIT_A)
        b = float(ASTEROID_ORBIT_B)
        tilt = float(ASTEROID_TILT)
    local = wp.vec3(a * wp.cos(angle), b * wp.sin(angle), 0.0)
    tangent = wp.normalize(wp.vec3(-a * wp.sin(angle), b * wp.cos(angle), 0.0))
    rot = wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), tilt)
    return ORBIT_CENTRE + wp.quat_rotate(rot, local), wp.quat_rotate(rot, tangent)


@wp.kernel
def _space_capsules_kernel(time: wp.array(dtype=wp.float32), phase: wp.array(dtype=wp.float32),
                           ahead: wp.array(dtype=wp.float32), p0: wp.array3d(dtype=wp.vec3),
                           p1: wp.array3d(dtype=wp.vec3), radius: wp.array3d(dtype=wp.float32)):
    w, s = wp.tid()
    t = time[w] + ahead[s]
    centre, tangent = orbit_point(0, t, phase[w])
    p0[w, s, 0] = centre - tangent * STATION_HALF_LENGTH
    p1[w, s, 0] = centre + tangent * STATION_HALF_LENGTH
    radius[w, s, 0] = STATION_RADIUS
    centre1, tangent1 = orbit_point(1, t, phase[w])
    p0[w, s, 1] = centre1
    p1[w, s, 1] = centre1
    radius[w, s, 1] = ASTEROID_RADIUS


@wp.kernel
def _space_reset_kernel(seed: int, counter: wp.array(dtype=wp.int32), mask: wp.array(dtype=wp.int32),
                        phase: wp.array(dtype=wp.float32), time: wp.array(dtype=wp.float32)):
    w = wp.tid()
    if mask[w] == 0:
        return
    state = wp.rand_init(seed, w * 7919 + counter[w])
    counter[w] = counter[w] + 1
    phase[w] = 2.0 * wp.pi * wp.randf(state)
    time[w] = 0.0


@wp.kernel
def _advance_time_kernel(time: wp.array(dtype=wp.float32), dt: float):
    w = wp.tid()
    time[w] = time[w] + dt


@wp.kernel
def _space_observation_kernel(time: wp.array(dtype=wp.float32), phase: wp.array(dtype=wp.float32),
                              out: wp.array2d(dtype=wp.float32)):
    w = wp.tid()
    for k in range(2):
        p, tangent = orbit_point(k, time[w], phase[w])
        for i in range(3):
            out[w, 3 * k + i] = p[i]
    # where along the orbit (the thesis' environment-specific observation)
    omega = 2.0 * wp.pi / ORBIT_PERIOD
    out[w, 6] = wp.cos(omega * time[w] + phase[w])
    out[w, 7] = wp.sin(omega * time[w] + phase[w])


class Space(MovingObstacles):
    """A station and an asteroid on fixed orbits; each world starts at a random point of the orbit."""

    num_rigid = 2
    observation_size = 8

    def __init__(self, scene):
        super().__init__(scene)
        self.phase = wp.zeros(self.num_worlds, dtype=wp.float32, device=self.device)
        self._counter = wp.zeros(self.num_worlds, dtype=wp.int32, device=self.device)
        self.reset()

    def reset(self, worlds=None):
        mask = _mask(worlds, self.num_worlds, self.device)
        wp.launch(_space_reset_kernel, dim=self.num_worlds, inputs=[self.scene.seed, self._counter, mask],
                  outputs=[self.phase, self.time], device=self.device)

    def step(self, dt: float):
        wp.launch(_advance_time_kernel, dim=self.num_worlds, inputs=[self.time, float(dt)], device=self.device)

    def rigid_capsules_at(self, times_ahead):
        ahead = wp.array(np.asarray(times_ahead, np.float32), dtype=wp.float32, device=self.device)
        shape = (self.num_worlds, ahead.shape[0], self.num_rigid)
        p0, p1 = wp.empty(shape, dtype=wp.vec3, device=self.device), wp.empty(shape, dtype=wp.vec3, device=self.device)
        radius = wp.empty(shape, dtype=wp.float32, device=self.device)
        wp.launch(_space_capsules_kernel, dim=shape[:2], inputs=[self.time, self.phase, ahead],
                  outputs=[p0, p1, radius], device=self.device)
        return p0, p1, radius

    def observation(self) -> wp.array:
        out = wp.empty((self.num_worlds, self.observation_size), dtype=wp.float32, device=self.device)
        wp.launch(_space_observation_kernel, dim=self.num_worlds, inputs=[self.time, self.phase], outputs=[out],
                  device=self.device)
        return out


# ---------------------------------------------------------------------------------------------------------------
@wp.func
def ball_position(start: wp.vec3, velocity: wp.vec3, t: float):
    return start + velocity * t - wp.vec3(0.0, 0.0, 0.5 * GRAVITY * t * t)


@wp.kernel
def _ball_throw_kernel(seed: int, counter: wp.array(dtype=wp.int32), need: wp.array(dtype=wp.int32),
                       targets: wp.array(dtype=wp.vec3), start: wp.array(dtype=wp.vec3),
                       velocity: wp.array(dtype=wp.vec3), aim: wp.array(dtype=wp.vec3),
                       flight: wp.array(dtype=wp.float32), time: wp.array(dtype=wp.float32)):
    """A new throw for every world with need[w] = 1: a start on the sphere, a target from the pool, and the
    low-arc launch velocity of speed BALL_SPEED that hits it (redrawn until one exists)."""
    w = wp.tid()
    if need[w] == 0:
        return
    state = wp.rand_init(seed, w * 104729 + counter[w])
    counter[w] = counter[w] + 1
    centre = THROW_SPHERE_CENTRE
    v = float(BALL_SPEED)
    for attempt in range(64):
        direction = wp.normalize(wp.vec3(wp.randn(state), wp.randn(state), wp.randn(state)))
        s = centre + direction * THROW_SPHERE_RADIUS
        if s[2] < THROW_MIN_HEIGHT:
            continue
        target = targets[wp.randi(state, 0, targets.shape[0])]
        d = target - s
        horizontal = wp.vec3(d[0], d[1], 0.0)
        dh = wp.length(horizontal)
        dz = d[2]
        disc = v * v * v * v - GRAVITY * (GRAVITY * dh * dh + 2.0 * dz * v * v)
        if disc < 0.0 or dh < 1.0e-3:
            continue
        theta = wp.atan((v * v - wp.sqrt(disc)) / (GRAVITY * dh))  # the low arc
        h = horizontal / dh
        start[w] = s
        velocity[w] = h * (v * wp.cos(theta)) + wp.vec3(0.0, 0.0, v * wp.sin(theta))
        aim[w] = target
        flight[w] = dh / (v * wp.cos(theta))
        time[w] = 0.0
        need[w] = 0
        return


@wp.kernel
def _ball_step_kernel(dt: float, start: wp.array(dtype=wp.vec3), velocity: wp.array(dtype=wp.vec3),
                      flight: wp.array(dtype=wp.float32), time: wp.array(dtype=wp.float32),
                      need: wp.array(dtype=wp.int32)):
    w = wp.tid()
    t = time[w] + dt
    time[w] = t
    if t > flight[w] + MISS_MARGIN_TIME:  # it flew past without being stopped: missed
        need[w] = 1


@wp.kernel
def _ball_capsules_kernel(start: wp.array(dtype=wp.vec3), velocity: wp.array(dtype=wp.vec3),
                          time: wp.array(dtype=wp.float32), ahead: wp.array(dtype=wp.float32),
                          p0: wp.array3d(dtype=wp.vec3), p1: wp.array3d(dtype=wp.vec3),
                          radius: wp.array3d(dtype=wp.float32)):
    w, s = wp.tid()
    p = ball_position(start[w], velocity[w], time[w] + ahead[s])
    p0[w, s, 0] = p
    p1[w, s, 0] = p
    radius[w, s, 0] = BALL_RADIUS


@wp.kernel
def _ball_observation_kernel(start: wp.array(dtype=wp.vec3), velocity: wp.array(dtype=wp.vec3),
                             time: wp.array(dtype=wp.float32), out: wp.array2d(dtype=wp.float32)):
    w = wp.tid()
    t = time[w]
    p = ball_position(start[w], velocity[w], t)
    vel = velocity[w] - wp.vec3(0.0, 0.0, GRAVITY * t)
    for i in range(3):
        out[w, i] = p[i]
        out[w, 3 + i] = vel[i]


class Ball(MovingObstacles):
    """Balls thrown at the robot; a new one as soon as the last has flown past."""

    num_rigid = 1
    observation_size = 6
    TARGET_POSES = 256

    def __init__(self, scene):
        super().__init__(scene)
        n = self.num_worlds
        self.start = wp.zeros(n, dtype=wp.vec3, device=self.device)
        self.velocity = wp.zeros(n, dtype=wp.vec3, device=self.device)
        self.aim = wp.zeros(n, dtype=wp.vec3, device=self.device)
        self.flight = wp.zeros(n, dtype=wp.float32, device=self.device)
        self.need = wp.ones(n, dtype=wp.int32, device=self.device)
        self._counter = wp.zeros(n, dtype=wp.int32, device=self.device)
        self._targets = None  # built on first use: points of the robot in random collision-free poses

    def _target_points(self) -> wp.array:
        """Points on the robot's capsule axes (links that can move) in TARGET_POSES random collision-free poses:
        where a throw is aimed."""
        if self._targets is None:
            q = self.scene.sample_poses(count=self.TARGET_POSES, seed=self.scene.seed + 1)
            p0, p1 = (x.numpy()[:, 0] for x in self.scene.capsule_positions(q, include_moving=False))
            movable = np.array([not name.endswith(("link_0", "link_1")) for name in self.scene.capsules.names])
            rng = np.random.default_rng(self.scene.seed)
            idx = rng.choice(np.nonzero(movable)[0], size=self.TARGET_POSES)
            frac = rng.uniform(0, 1, self.TARGET_POSES)[:, None]
            rows = np.arange(self.TARGET_POSES)
            points = p0[rows, idx] + frac * (p1[rows, idx] - p0[rows, idx])
            self._targets = wp.array(points.astype(np.float32), dtype=wp.vec3, device=self.device)
        return self._targets

    def reset(self, worlds=None):
        mask = _mask(worlds, self.num_worlds, self.device)
        wp.copy(self.need, mask)
        self._throw()

    def _throw(self):
        wp.launch(_ball_throw_kernel, dim=self.num_worlds,
                  inputs=[self.scene.seed, self._counter, self.need, self._target_points()],
                  outputs=[self.start, self.velocity, self.aim, self.flight, self.time], device=self.device)

    def step(self, dt: float):
        wp.launch(_ball_step_kernel, dim=self.num_worlds,
                  inputs=[float(dt), self.start, self.velocity, self.flight, self.time, self.need],
                  device=self.device)
        self._throw()

    def rigid_capsules_at(self, times_ahead):
        ahead = wp.array(np.asarray(times_ahead, np.float32), dtype=wp.float32, device=self.device)
        shape = (self.num_worlds, ahead.shape[0], 1)
        p0, p1 = wp.empty(shape, dtype=wp.vec3, device=self.device), wp.empty(shape, dtype=wp.vec3, device=self.device)
        radius = wp.empty(shape, dtype=wp.float32, device=self.device)
        wp.launch(_ball_capsules_kernel, dim=shape[:2], inputs=[self.start, self.velocity, self.time, ahead],
                  outputs=[p0, p1, radius], device=self.device)
        return p0, p1, radius

    def observation(self) -> wp.array:
        out = wp.empty((self.num_worlds, self.observation_size), dtype=wp.float32, device=self.device)
        wp.launch(_ball_observation_kernel, dim=self.num_worlds, inputs=[self.start, self.velocity, self.time],
                  outputs=[out], device=self.device)
        return out


def _mask(worlds, n: int, device) -> wp.array:
    mask = np.zeros(n, np.int32)
    if worlds is None:
        mask[:] = 1
    else:
        mask[np.asarray(worlds)] = 1
    return wp.array(mask, dtype=wp.int32, device=device)


def make(scene) -> MovingObstacles:
    kinds = {"space": Space, "ball": Ball}
    if scene.spec.moving == "human":
        from scenes.human import Human

        return Human(scene)
    return kinds[scene.spec.moving](scene)


NUM_RIGID = {"space": Space.num_rigid, "ball": Ball.num_rigid, "human": 0}
