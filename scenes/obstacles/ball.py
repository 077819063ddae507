"""Ball (section 4.6, Fig. 4.7): balls thrown at 6 m/s at the robot from a random point on a sphere around it,
aimed at a random point of the robot; a new ball once the last has flown past (stochastic, ballistic flight)."""

from __future__ import annotations

import numpy as np
import warp as wp

from scenes.obstacles import MovingObstacles, world_mask

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})


BALL_RADIUS = 0.12
BALL_SPEED = 6.0
THROW_SPHERE_CENTRE = wp.constant(wp.vec3(0.0, 0.0, 0.5))
THROW_SPHERE_RADIUS = 2.5
THROW_MIN_HEIGHT = 0.2  # throws start above the table top
MISS_MARGIN_TIME = 0.3  # s after the planned hit without a collision: missed
GRAVITY = 9.81


@wp.func
def ball_position(start: wp.vec3, velocity: wp.vec3, t: float):
    return start + velocity * t - wp.vec3(0.0, 0.0, 0.5 * GRAVITY * t * t)


@wp.kernel
def _ball_throw_kernel(seed: int, counter: wp.array(dtype=wp.int32), need: wp.array(dtype=wp.int32),
                       targets: wp.array(dtype=wp.vec3), band: int, band_low: float, band_high: float,
                       start: wp.array(dtype=wp.vec3),
                       velocity: wp.array(dtype=wp.vec3), aim: wp.array(dtype=wp.vec3),
                       flight: wp.array(dtype=wp.float32), time: wp.array(dtype=wp.float32)):
    """A new throw for every world with need[w] = 1: a start on the sphere (anywhere above THROW_MIN_HEIGHT, or
    with `band` in the band of heights [band_low, band_high] about the sphere's centre, uniform on its area), a
    target from the pool, and the low-arc launch velocity of speed BALL_SPEED that hits it (redrawn until one
    exists)."""
    w = wp.tid()
    if need[w] == 0:
        return
    state = wp.rand_init(seed, w * 104729 + counter[w])
    counter[w] = counter[w] + 1
    centre = THROW_SPHERE_CENTRE
    v = float(BALL_SPEED)
    for attempt in range(64):
        if band != 0:  # uniform in height is uniform on a sphere's area (Archimedes)
            height = band_low + (band_high - band_low) * wp.randf(state)
            phi = 2.0 * wp.pi * wp.randf(state)
            r = wp.sqrt(THROW_SPHERE_RADIUS * THROW_SPHERE_RADIUS - height * height)
            s = centre + wp.vec3(r * wp.cos(phi), r * wp.sin(phi), height)
        else:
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


@wp.kernel
def _offset_kernel(counter: wp.array(dtype=wp.int32), offset: int):
    w = wp.tid()
    counter[w] = counter[w] + offset


EVADING_LINKS = ("link_4", "link_5", "link_6", "link_7")  # what a throw is aimed at (see Ball._target_points)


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
        """Points on the robot's capsule axes in TARGET_POSES random collision-free poses: where a throw is aimed.
        Only the links an evasive motion can move out of the way are aimed at (the iiwa's links 4-7, from the
        elbow on): a ball aimed at the base or the shoulder, which no joint motion moves far, could not be evaded,
        and the scene is there to make evasion necessary and possible (section 4.6, Table 4.7)."""
        if self._targets is None:
            q = self.scene.sample_poses(count=self.TARGET_POSES, seed=self.scene.seed + 1)
            p0, p1 = (x.numpy()[:, 0] for x in self.scene.capsule_positions(q, include_moving=False))
            movable = np.array([name.endswith(EVADING_LINKS) for name in self.scene.capsules.names])
            rng = np.random.default_rng(self.scene.seed)
            idx = rng.choice(np.nonzero(movable)[0], size=self.TARGET_POSES)
            frac = rng.uniform(0, 1, self.TARGET_POSES)[:, None]
            rows = np.arange(self.TARGET_POSES)
            points = p0[rows, idx] + frac * (p1[rows, idx] - p0[rows, idx])
            self._targets = wp.array(points.astype(np.float32), dtype=wp.vec3, device=self.device)
        return self._targets

    @property
    def throw_counter(self) -> wp.array:
        """(W,) int32, read-only: the counter that numbers each world's throws (one up per throw drawn; `reseed`
        moves it on by its offset), for callers that count throws between two steps (scripts/ball_throws.py)."""
        return self._counter

    def reset(self, worlds=None):
        mask = world_mask(worlds, self.num_worlds, self.device)
        wp.copy(self.need, mask)
        self._throw()

    def _throw(self):
        band = self.scene.spec.throw_heights
        wp.launch(_ball_throw_kernel, dim=self.num_worlds,
                  inputs=[self.scene.seed, self._counter, self.need, self._target_points(), int(band is not None),
                          *(band or (0.0, 0.0))],
                  outputs=[self.start, self.velocity, self.aim, self.flight, self.time], device=self.device)

    def reseed(self, offset: int):
        """Other throws from the next one on (the flight under way is physics: it stays)."""
        wp.launch(_offset_kernel, dim=self.num_worlds, inputs=[self._counter, int(offset)], device=self.device)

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

