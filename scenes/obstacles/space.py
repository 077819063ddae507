"""Space (section 4.6, Fig. 4.7): a space station and an asteroid on fixed elliptic orbits around the robot
(deterministic; each world starts at a random point of the orbit)."""

from __future__ import annotations

import numpy as np
import warp as wp

from scenes.obstacles import MovingObstacles, world_mask

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})


# The orbits of the reference configuration (section 4.6, Fig. 4.7): centre, radii, tilt, period, lag.
ORBIT_CENTRE = wp.constant(wp.vec3(-0.1, 0.0, 0.8))
# semi-axes along x and y before the tilt, and the tilt about the x axis (rad)
STATION_ORBIT_A, STATION_ORBIT_B, STATION_TILT = 0.65, 0.8, 0.35
ASTEROID_ORBIT_A, ASTEROID_ORBIT_B, ASTEROID_TILT = 0.75, 0.8, -0.35
ORBIT_PERIOD = 5.0  # s
ASTEROID_LAG = 2.0  # s behind the station
STATION_HALF_LENGTH = 0.15  # a 0.3 m truss of radius 0.06 (0.42 m across with its caps)
STATION_RADIUS = 0.06
ASTEROID_RADIUS = 0.17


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
        mask = world_mask(worlds, self.num_worlds, self.device)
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

