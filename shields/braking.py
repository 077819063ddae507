"""Thesis contribution B: the braking shield (section 4.5), batched over worlds (and candidates) in Warp kernels.

Before an action is executed, every world simulates it in the background, on setpoints: the candidate step
followed by a braking trajectory to standstill, sampled `checks_per_step` times per step. The rollout is safe if
every sample keeps `safety_distance` to the checked pairs (self, static, and predicted moving obstacles), the
robot comes to rest within `max_braking_time`, and, with `torque_check`, the inverse-dynamics torques of the
setpoints, sampled `torque_checks_per_step` times per step, stay within `torque_scale` x tau_max. Safe: the candidate is executed (and its braking trajectory is
the backup from then on). Unsafe: the next step of the backup braking trajectory is executed instead (eq. 4.1).

What it guarantees is the setpoints' safety distance. A robot that tracks its setpoints with drives (dynamic
fidelity) is covered only while it stays within that distance of them: with `torque_check` at tau_max no executed
setpoints need more torque than the drives have, and the tracked robot keeps to them (0.003 cm measured); without
it a saturated drive lags by up to 19 cm (results/diagnostics/dynamic_tracking_margin.txt, Table 4.4).

The braking trajectory is a feedback law of each joint's own state (the kinematic shield's braking step with the
braking limits, clipped into the full limits' safe range), so "the stored braking trajectory" needs no storage:
from any state on it, the law reproduces exactly the trajectory checked one step earlier.

Pipeline per decision (no Python loop over worlds, candidates or samples):
1. `_rollout_kernel` (dim worlds*candidates x joints): candidate step and braking steps, joint by joint (joints
   brake independently), writing the setpoints at every sample time and each rollout's braking duration;
2. `Scene.distances` over all samples (worlds*candidates, samples);
3. optionally `InverseDynamics` over all samples;
4. `_decide_kernel` (dim worlds*candidates): minimum distance up to rest, torque, time-out -> safe / reason.
"""

from __future__ import annotations

import dataclasses
import enum
import math

import numpy as np
import warp as wp

from scenes import collision
from scenes.scene import Scene
from shields import certified
from shields.base import ShieldConfig, ShieldResult
from shields.kinematic import KinematicShield
from shields.kinematic.kernels import kernels_for

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

K = kernels_for(wp.float32)



class Reason(enum.IntEnum):
    """Why a rollout was judged safe or not (`info["reason"]`, one per world)."""

    SAFE = 0
    SELF = 1  # a self-collision pair (or two robots) came closer than the safety distance
    STATIC = 2  # a static obstacle
    MOVING = 3  # a moving obstacle
    TORQUE = 4  # the inverse-dynamics torque exceeded torque_scale x tau_max
    TIMEOUT = 5  # not at rest within max_braking_time
    UNCERTIFIED = 6  # certified check: an interval's distance bound stayed below the safety distance at the
    # deepest subdivision (shields/certified.py)


REASONS = tuple(r.name.lower() for r in Reason)
# the codes as plain ints for the kernels
REASON_SAFE, REASON_SELF, REASON_STATIC, REASON_MOVING, REASON_TORQUE, REASON_TIMEOUT, REASON_UNCERTIFIED = (
    int(r) for r in Reason)
REST_VELOCITY = 0.01  # the reference code's standstill: |v| < 0.01 and |a| < 0.01 for all joints
REST_ACCELERATION = 0.01


@wp.func
def brake_step(p: float, v: float, a: float, brake: K.Joint, full: K.Joint, clip: int):
    """Next acceleration of the braking trajectory: braking limits, clipped into the full limits' safe range
    (needed only when the braking limits are narrower than the full ones)."""
    a1 = K.brake_acceleration(v, a, brake)
    if clip != 0:
        lo, hi, safe = K.acceleration_bounds(p, v, a, full)
        a1 = wp.clamp(a1, lo, hi)
    return a1


@wp.kernel
def _rollout_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                    qdd: wp.array2d(dtype=wp.float32), candidate: wp.array2d(dtype=wp.float32),
                    candidates: int, full: wp.array(dtype=K.Joint), brake: wp.array(dtype=K.Joint), clip: int,
                    steps: int, checks: int, torque_checks: int,
                    out_q: wp.array3d(dtype=wp.float32), out_qd: wp.array3d(dtype=wp.float32),
                    out_qdd: wp.array3d(dtype=wp.float32), torque_q: wp.array3d(dtype=wp.float32),
                    torque_qd: wp.array3d(dtype=wp.float32), torque_qdd: wp.array3d(dtype=wp.float32),
                    rest_step: wp.array(dtype=wp.int32)):
    """Rollout r = world * candidates + c, joint j: samples at t = dt (k + i / checks), i = 1..checks, of step k
    for the distance checks, and likewise `torque_checks` per step for the torque check (0: none)."""
    r, j = wp.tid()
    w = r / candidates
    p = q[w, j]
    v = qd[w, j]
    a = qdd[w, j]
    dt = full[j].dt
    rested = int(-1)
    for k in range(steps):
        a1 = candidate[r, j]
        if k > 0:
            a1 = brake_step(p, v, a, brake[j], full[j], clip)
        jerk = (a1 - a) / dt
        for i in range(checks):
            t = dt * float(i + 1) / float(checks)
            s = k * checks + i
            out_q[r, s, j] = K.position_at(p, v, a, jerk, t)
            out_qd[r, s, j] = v + a * t + 0.5 * jerk * t * t
            out_qdd[r, s, j] = a + jerk * t
        for i in range(torque_checks):
            t = dt * float(i) / float(torque_checks)  # from the start of the step: torques jump with the jerk
            s = k * torque_checks + i
            torque_q[r, s, j] = K.position_at(p, v, a, jerk, t)
            torque_qd[r, s, j] = v + a * t + 0.5 * jerk * t * t
            torque_qdd[r, s, j] = a + jerk * t
        p_next = K.step_position(p, v, a, a1, dt)
        v = K.step_velocity(v, a, a1, dt)
        p = p_next
        a = a1
        if rested < 0 and k > 0 and wp.abs(v) < REST_VELOCITY and wp.abs(a) < REST_ACCELERATION:
            rested = k
    if rested < 0:
        rested = steps  # still moving at the end: a time-out
    wp.atomic_max(rest_step, r, rested)


@wp.kernel
def _coefficients_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                         qdd: wp.array2d(dtype=wp.float32), candidate: wp.array2d(dtype=wp.float32),
                         candidates: int, full: wp.array(dtype=K.Joint), brake: wp.array(dtype=K.Joint), clip: int,
                         steps: int, coef: wp.array3d(dtype=wp.vec4)):
    """The rollouts of `_rollout_kernel` as polynomials: coef[r, k, j] = (p, v, a, jerk) at the start of step k,
    so that q_j(t) = position_at(p, v, a, jerk, t) on t in [0, dt] (the same float32 operations, hence the same
    numbers as the samples). Used by the certified check (shields/certified.py)."""
    r, j = wp.tid()
    w = r / candidates
    p = q[w, j]
    v = qd[w, j]
    a = qdd[w, j]
    dt = full[j].dt
    for k in range(steps):
        a1 = candidate[r, j]
        if k > 0:
            a1 = brake_step(p, v, a, brake[j], full[j], clip)
        jerk = (a1 - a) / dt
        coef[r, k, j] = wp.vec4(p, v, a, jerk)
        p_next = K.step_position(p, v, a, a1, dt)
        v = K.step_velocity(v, a, a1, dt)
        p = p_next
        a = a1


@wp.kernel
def _valid_samples_kernel(rest_step: wp.array(dtype=wp.int32), checks: int, steps: int,
                          valid: wp.array(dtype=wp.int32)):
    """Samples worth checking: up to and including the step that comes to rest."""
    r = wp.tid()
    valid[r] = wp.min(rest_step[r] + 1, steps) * checks


_CERTIFY_UNCERTIFIED = wp.constant(certified.UNCERTIFIED)
_REASON_UNCERTIFIED = wp.constant(int(Reason.UNCERTIFIED))


@wp.kernel
def _apply_certificate_kernel(ok: wp.array(dtype=wp.int32), why: wp.array(dtype=wp.int32),
                              safe: wp.array(dtype=wp.int32), reason: wp.array(dtype=wp.int32)):
    """A rollout the sampled check passed and the certified check did not becomes unsafe, with its reason."""
    r = wp.tid()
    if safe[r] != 0 and ok[r] == 0:
        safe[r] = 0
        if why[r] == _CERTIFY_UNCERTIFIED:
            reason[r] = _REASON_UNCERTIFIED
        else:
            reason[r] = why[r]


@wp.kernel
def _decide_kernel(distance: wp.array3d(dtype=wp.float32), rest_step: wp.array(dtype=wp.int32),
                   torque_excess: wp.array(dtype=wp.float32), checks: int, steps: int, safety: float,
                   check_moving: int, dt: float,
                   safe: wp.array(dtype=wp.int32), reason: wp.array(dtype=wp.int32),
                   min_distance: wp.array(dtype=wp.float32), braking_time: wp.array(dtype=wp.float32)):
    r = wp.tid()
    end = rest_step[r]
    last = wp.min(end + 1, steps) * checks  # samples up to and including the step that comes to rest
    best = float(1.0e3)
    why = int(REASON_SAFE)
    for s in range(last):
        for c in range(3):
            if c == 2 and check_moving == 0:
                continue
            d = distance[r, s, c]
            if d < best:
                best = d
                if d < safety:
                    why = REASON_SELF + c
    if why == REASON_SAFE and torque_excess[r] > 0.0:
        why = REASON_TORQUE
    if why == REASON_SAFE and end >= steps:
        why = REASON_TIMEOUT
    min_distance[r] = best
    braking_time[r] = float(end) * dt
    reason[r] = why
    safe[r] = int(why == REASON_SAFE)


@wp.kernel
def _torque_excess_kernel(tau: wp.array3d(dtype=wp.float32), tau_max: wp.array(dtype=wp.float32),
                          rest_step: wp.array(dtype=wp.int32), checks: int, steps: int,
                          excess: wp.array(dtype=wp.float32)):
    """Largest |tau| / tau_max - 1 over the samples up to rest, per rollout (atomic over joints)."""
    r, s, j = wp.tid()
    if s >= wp.min(rest_step[r] + 1, steps) * checks:
        return
    e = wp.abs(tau[r, s, j]) / tau_max[j] - 1.0
    if wp.isnan(e):
        e = 1.0e3  # fail closed: a torque that is not a number exceeds every limit
    wp.atomic_max(excess, r, e)


@wp.kernel
def _choose_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                   qdd: wp.array2d(dtype=wp.float32), candidate: wp.array2d(dtype=wp.float32),
                   lo_bound: wp.array2d(dtype=wp.float32), hi_bound: wp.array2d(dtype=wp.float32),
                   safe: wp.array(dtype=wp.int32), full: wp.array(dtype=K.Joint), brake: wp.array(dtype=K.Joint),
                   clip: int, qdd_next: wp.array2d(dtype=wp.float32), action: wp.array2d(dtype=wp.float32),
                   adjusted: wp.array(dtype=wp.int32)):
    """Safe candidate or the backup braking step; the executed action by eq. 4.8 (in the candidate's range)."""
    w, j = wp.tid()
    p = q[w, j]
    v = qd[w, j]
    a = qdd[w, j]
    a1 = candidate[w, j]
    if safe[w] == 0:
        a1 = brake_step(p, v, a, brake[j], full[j], clip)
        if j == 0:
            adjusted[w] = 1
    elif j == 0:
        adjusted[w] = 0
    qdd_next[w, j] = a1
    lo = lo_bound[w, j]
    width = hi_bound[w, j] - lo
    m = float(0.0)
    if width > 1.0e-9:
        m = wp.clamp(2.0 * (a1 - lo) / width - 1.0, -1.0, 1.0)
    action[w, j] = m


@dataclasses.dataclass
class Rollouts:
    """The background rollouts of one check: per rollout (world x candidate) safe, reason, minimum distance
    (m: the closest sampled distance; under the certified check without moving obstacles, where the samples are
    not evaluated, the certified lower bound, NaN where not certified) and braking duration (s); the sampled
    setpoints (rollouts, samples, J) stay on the device."""

    safe: wp.array
    reason: wp.array
    min_distance: wp.array
    braking_time: wp.array
    q: wp.array
    qd: wp.array
    qdd: wp.array
    # certified check only (None otherwise): per rollout the certified lower bound on the checked self/static
    # distances over the whole rollout (m; NaN where not certified), the rollout polynomials (R, steps, J) vec4
    # (p, v, a, jerk) and the intervals evaluated per subdivision level
    certified_bound: wp.array | None = None
    coefficients: wp.array | None = None
    certified_items: list | None = None


@dataclasses.dataclass(frozen=True)
class BrakingConfig(ShieldConfig):
    """The braking shield's options (section 4.5; defaults of the reference setup, Tables 4.2-4.5)."""

    safety_distance: float = 0.01  # m, for self, static and moving pairs
    checks_per_step: int = 3  # distance samples per decision step of the rollout (30 Hz at dt 0.1 s; thesis: 100 Hz)
    torque_check: bool = False  # also check the inverse-dynamics torques of the setpoints
    torque_scale: float = 1.0  # torques must stay within torque_scale x tau_max (Table 4.5: 0.6)
    brake_acceleration_scale: float = 1.0  # braking limits a_brake = scale x a_max (<= 1)
    brake_jerk_scale: float = 1.0  # j_brake = scale x j_max (<= 1)
    max_braking_time: float = 2.0  # s; a longer braking trajectory is unsafe (reference code)
    check_moving: bool = True  # include moving obstacles (their forecast) in the rollout's checks
    # torque samples per step, at t = dt i / n from the step's start: by default exactly where the dynamic
    # fidelity's drives evaluate their torques (Scene.SUBSTEPS sub-steps per decision), so that the drives' feedforward
    # is checked at every sub-step it is applied in (torques are smooth but peak between samples)
    torque_checks_per_step: int = Scene.SUBSTEPS
    # certified check (shields/certified.py): a conservative lower bound on every checked self/static pair's
    # distance over each whole interval between samples, refined by halving up to certify_depth levels; an
    # interval still uncertified there makes the rollout unsafe (Reason.UNCERTIFIED). Moving obstacles stay sampled.
    # On by default: it costs 1.4-2.9x the sampled check on a CPU core (results/perf/2026-12-15-cpu-certified.log)
    # and turns "no collision at the samples" into "no collision of the setpoints in continuous time".
    certified: bool = True
    certify_depth: int = 6

    def validate(self, dt: float) -> None:
        for name, value, ok in (("safety_distance", self.safety_distance, self.safety_distance >= 0),
                                ("checks_per_step", self.checks_per_step, int(self.checks_per_step) ==
                                 self.checks_per_step and self.checks_per_step >= 1),
                                ("torque_scale", self.torque_scale, 0 < self.torque_scale <= 1),
                                ("brake_acceleration_scale", self.brake_acceleration_scale,
                                 0 < self.brake_acceleration_scale <= 1),
                                ("brake_jerk_scale", self.brake_jerk_scale, 0 < self.brake_jerk_scale <= 1),
                                ("max_braking_time", self.max_braking_time, self.max_braking_time >= dt),
                                ("torque_checks_per_step", self.torque_checks_per_step,
                                 int(self.torque_checks_per_step) == self.torque_checks_per_step
                                 and self.torque_checks_per_step >= 1),
                                ("certify_depth", self.certify_depth, int(self.certify_depth) == self.certify_depth
                                 and 0 <= self.certify_depth <= 16)):
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
                raise ValueError(f"{name}: invalid value {value!r}" + (" (at least 1: the torque check samples "
                                                                      "every step; turn it off with torque_check)"
                                                                      if name == "torque_checks_per_step" else ""))
        for name in ("torque_check", "check_moving", "certified"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: expected True or False, got {getattr(self, name)!r}")


class BrakingShield:
    """The braking shield for a scene (`scenes.make(...)`), batched over its worlds, on the scene's device.

    Options come as a `BrakingConfig` and/or as its fields by keyword (keywords override the config)."""

    name = "braking"
    penalty = None
    reports_min_distance = True  # ShieldResult.info["min_distance"]: the candidate rollout's closest distance

    def __init__(self, scene, dt: float = 0.1, config: BrakingConfig | None = None, **options):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: invalid value {dt!r}")
        try:
            config = dataclasses.replace(config or BrakingConfig(), **options)
        except TypeError as err:
            raise ValueError(f"braking shield: {err}") from None
        config.validate(dt)
        self.config = config
        safety_distance, checks_per_step = config.safety_distance, config.checks_per_step
        torque_check, torque_scale = config.torque_check, config.torque_scale
        brake_acceleration_scale, brake_jerk_scale = config.brake_acceleration_scale, config.brake_jerk_scale
        max_braking_time, check_moving = config.max_braking_time, config.check_moving
        torque_checks_per_step = config.torque_checks_per_step
        self.certified = bool(config.certified)
        self.certify_depth = int(config.certify_depth)
        self.scene = scene
        self.device = scene.device
        self.dt = float(dt)
        self.safety_distance = float(safety_distance)
        self.checks_per_step = int(checks_per_step)
        self.torque_check = bool(torque_check)
        self.torque_checks_per_step = int(torque_checks_per_step)
        self.torque_scale = float(torque_scale)
        self.max_braking_time = float(max_braking_time)
        self.check_moving = bool(check_moving)
        # the candidate step plus the braking steps that max_braking_time allows
        self.steps = 1 + int(math.ceil(max_braking_time / dt - 1e-9))
        self.kinematic = KinematicShield(scene.limits, dt, device=self.device, dtype=np.float32)
        brake_limits = self.kinematic.limits.scaled(acceleration=brake_acceleration_scale, jerk=brake_jerk_scale)
        self._brake_shield = KinematicShield(brake_limits, dt, device=self.device, dtype=np.float32)
        self._full = self.kinematic.joints
        self._brake = self._brake_shield.joints
        self._clip = int(brake_acceleration_scale < 1.0 or brake_jerk_scale < 1.0)
        self._dynamics = None
        if self.torque_check:
            if scene.limits.torque_max is None:
                raise ValueError("torque_check needs torque limits for every joint")
            from scenes.dynamics import InverseDynamics

            self._dynamics = InverseDynamics(scene.model, device=self.device)
            self._tau_max = wp.array((scene.limits.torque_max * torque_scale).astype(np.float32),
                                     device=self.device)
            self._refuse_unstandable_torque_limits()
        self.last: Rollouts | None = None
        self._far_distances: dict[int, wp.array] = {}  # per rollout count, read-only (_no_sampled_distances)

    # ------------------------------------------------------------------------------------------------------
    @property
    def samples(self) -> int:
        return self.steps * self.checks_per_step

    def sample_times(self) -> np.ndarray:
        """Times (s, after the decision) of the rollout's samples."""
        k = np.arange(self.samples)
        return self.dt * (k // self.checks_per_step + (k % self.checks_per_step + 1) / self.checks_per_step)

    def check(self, q, qd, qdd, candidate_qdd) -> Rollouts:
        """Background rollouts of candidate next accelerations (W, C, J) (or (W, J)) from setpoints (W, J)."""
        w, j = q.shape
        cand = candidate_qdd if candidate_qdd.ndim == 3 else candidate_qdd.reshape((w, 1, j))
        c = cand.shape[1]
        rollouts = w * c
        cand2 = cand.reshape((rollouts, j))
        shape = (rollouts, self.samples, j)
        out_q, out_qd, out_qdd = (wp.empty(shape, dtype=wp.float32, device=self.device) for _ in range(3))
        torque_checks = self.torque_checks_per_step if self.torque_check else 0
        torque_shape = (rollouts, self.steps * torque_checks, j)
        t_q, t_qd, t_qdd = (wp.empty(torque_shape, dtype=wp.float32, device=self.device) for _ in range(3))
        rest = wp.zeros(rollouts, dtype=wp.int32, device=self.device)
        wp.launch(_rollout_kernel, dim=(rollouts, j),
                  inputs=[q, qd, qdd, cand2, c, self._full, self._brake, self._clip, self.steps,
                          self.checks_per_step, torque_checks], outputs=[out_q, out_qd, out_qdd, t_q, t_qd, t_qdd,
                                                                         rest], device=self.device)
        moving = None
        human_q = None
        scene = self.scene
        if self.check_moving and scene.moving is not None:
            if scene.moving.num_rigid:
                moving = _repeat_candidates(scene.moving.rigid_capsules_at(self.sample_times()), c)
            if scene.human is not None:
                human_q = _repeat_candidates((scene.moving.current_joint_poses(self.samples),), c)[0]
        valid = wp.empty(rollouts, dtype=wp.int32, device=self.device)
        wp.launch(_valid_samples_kernel, dim=rollouts, inputs=[rest, self.checks_per_step, self.steps],
                  outputs=[valid], device=self.device)
        # The certified check bounds every self and static pair over every whole interval up to rest (the sample
        # times included) for every rollout the other checks pass, so with no moving pair to sample the sampled
        # distances would decide nothing more: they are skipped (the decisions are the same; `min_distance`
        # becomes the certified lower bound).
        certificate_only = self.certified and not (self.check_moving and scene.moving is not None)
        if certificate_only:
            dist = self._no_sampled_distances(rollouts)
        else:
            dist = scene.distances(out_q, human_q=human_q, moving=moving, include_moving=self.check_moving,
                                   valid_samples=valid).distance
        excess = wp.full(rollouts, -1.0, dtype=wp.float32, device=self.device)
        if self.torque_check:
            tau = self._dynamics.torques(t_q, t_qd, t_qdd)
            wp.launch(_torque_excess_kernel, dim=torque_shape, inputs=[tau, self._tau_max, rest, torque_checks,
                                                                       self.steps], outputs=[excess],
                      device=self.device)
        safe = wp.empty(rollouts, dtype=wp.int32, device=self.device)
        reason, min_d, braking = (wp.empty(rollouts, dtype=t, device=self.device)
                                  for t in (wp.int32, wp.float32, wp.float32))
        wp.launch(_decide_kernel, dim=rollouts,
                  inputs=[dist, rest, excess, self.checks_per_step, self.steps, self.safety_distance,
                          int(self.check_moving), self.dt], outputs=[safe, reason, min_d, braking],
                  device=self.device)
        self.last = Rollouts(safe, reason, min_d, braking, out_q, out_qd, out_qdd)
        if self.certified:
            self._certify(self.last, q, qd, qdd, cand2, c, valid)
            if certificate_only:
                self.last.min_distance = self.last.certified_bound
        return self.last

    def _no_sampled_distances(self, rollouts: int) -> wp.array:
        """Distances of FAR at every sample (R, samples, 3 categories): nothing for `_decide_kernel` to reject."""
        if rollouts not in self._far_distances:
            self._far_distances[rollouts] = wp.full((rollouts, self.samples, 3), collision.FAR, dtype=wp.float32,
                                                    device=self.device)
        return self._far_distances[rollouts]

    def coefficients(self, q, qd, qdd, candidates: wp.array, num_candidates: int = 1) -> wp.array:
        """The rollouts' polynomials (rollouts, steps, J) vec4 (p, v, a, jerk) per step (`_coefficients_kernel`);
        candidates (rollouts, J) with rollout r = world * num_candidates + c."""
        rollouts, j = candidates.shape
        coef = wp.empty((rollouts, self.steps, j), dtype=wp.vec4, device=self.device)
        wp.launch(_coefficients_kernel, dim=(rollouts, j),
                  inputs=[q, qd, qdd, candidates, num_candidates, self._full, self._brake, self._clip, self.steps],
                  outputs=[coef], device=self.device)
        return coef

    def _certify(self, roll: Rollouts, q, qd, qdd, cand2, c: int, intervals: wp.array):
        """The certified check (shields/certified.py) of the rollouts the sampled check passed, over the same
        horizon (intervals: the sample intervals up to and including the step that comes to rest); a rollout that
        fails it becomes unsafe. On the device throughout (one host read per subdivision level)."""
        coef = self.coefficients(q, qd, qdd, cand2, c)
        cert = certified.certify_device(self.scene, coef, intervals, roll.safe, self.checks_per_step, self.dt,
                                        self.safety_distance, self.certify_depth)
        wp.launch(_apply_certificate_kernel, dim=roll.safe.shape[0], inputs=[cert.ok, cert.why],
                  outputs=[roll.safe, roll.reason], device=self.device)
        roll.certified_bound = cert.bound
        roll.coefficients = coef
        roll.certified_items = cert.items_per_level

    # ------------------------------------------------------------------------------------------------------
    REST_TORQUE_POSES = 64  # random poses over which the torques needed to stand still are looked at

    def _rest_torque_ratio(self, q: np.ndarray) -> np.ndarray:
        """Per pose (N, J) and joint: |tau| at rest (gravity and passive terms) / (torque_scale x tau_max)."""
        q3 = wp.array(np.asarray(q, np.float32)[:, None, :], device=self.device)
        zero = wp.zeros_like(q3)
        tau = self._dynamics.torques(q3, zero, zero).numpy()[:, 0]
        return np.abs(tau) / self._tau_max.numpy()

    def _refuse_unstandable_torque_limits(self):
        """A torque limit that no pose can stand still within makes every start infeasible: refuse it."""
        rng = np.random.default_rng(0)
        low, high = self.scene.position_range()
        q = np.vstack([np.clip(0.0, low, high), rng.uniform(low, high, (self.REST_TORQUE_POSES, len(low)))])
        need = self._rest_torque_ratio(q).max(axis=1)  # per pose: the joint that needs the most
        best = int(np.argmin(need))
        if need[best] > 1.0:
            j = int(np.argmax(self._rest_torque_ratio(q[best:best + 1])[0]))
            scale_needed = self.torque_scale * need[best]
            raise ValueError(f"torque_scale {self.torque_scale}: {self.scene.name} cannot stand still within it in "
                             f"any of {len(q)} poses (joint {self.scene.limits.names[j]} needs at least "
                             f"{scale_needed:.3f} of its limit even in the most favourable pose); no start state "
                             "would be feasible")

    def accepts_start(self, q, worlds=None) -> np.ndarray:
        """Per world in `worlds` (default all): whether a start at rest in pose q (W, J) passes every check of
        `reset`: finite, within the joint limits, the safety distance to every checked pair (moving obstacles
        where they are now, if checked) and, with the torque check, the torques needed to stand still."""
        return self._start_problems(q, worlds)[0]

    def _start_problems(self, q, worlds):
        qn = q.numpy() if isinstance(q, wp.array) else np.asarray(q, np.float32)
        rows = _rows(qn.shape[0], worlds)
        ok = np.ones(rows.size, bool)
        why = [""] * rows.size
        finite = np.isfinite(qn[rows]).all(axis=1)
        for k in np.nonzero(~finite)[0]:
            ok[k], why[k] = False, "its pose is not finite"
        safe_q = np.where(np.isfinite(qn), qn, 0.0)
        zero = np.zeros_like(safe_q)
        feasible = np.asarray(self.kinematic.is_feasible(safe_q[rows], zero[rows], zero[rows]))
        for k in np.nonzero(~feasible & ok)[0]:
            ok[k], why[k] = False, "its pose is outside the joint limits"
        include_moving = self.check_moving and self.scene.moving is not None and qn.shape[0] == self.scene.num_worlds
        d = self.scene.distances(wp.array(qn.astype(np.float32), device=self.device),
                                 include_moving=include_moving).distance.numpy()[rows, 0]
        categories = 3 if include_moving else 2
        close = d[:, :categories].min(axis=1) < self.safety_distance
        for k in np.nonzero(close & ok)[0]:
            ok[k] = False
            why[k] = (f"it starts in collision or closer than the safety distance ({self.safety_distance} m): "
                      + ", ".join(f"{c} {d[k, i]:.4f} m" for i, c in enumerate(("self", "static", "moving")[
                          :categories])))
        if self.torque_check:
            ratio = self._rest_torque_ratio(safe_q[rows]).max(axis=1)
            for k in np.nonzero((ratio > 1.0) & ok)[0]:
                ok[k] = False
                why[k] = f"standing still there needs {ratio[k]:.2f} x the checked torque limits"
        return ok, why, rows

    def reset(self, q, qd=None, qdd=None, worlds=None):
        """Check that the worlds' setpoints are at rest and pass every check (the initial background check,
        section 4.4; see `accepts_start`); raises ValueError naming the first world that does not."""
        qn = q.numpy() if isinstance(q, wp.array) else np.asarray(q)
        rows = _rows(qn.shape[0], worlds)
        for name, x in (("qd", qd), ("qdd", qdd)):
            if x is not None:
                xn = x.numpy() if isinstance(x, wp.array) else np.asarray(x)
                moving = ~np.all(xn[rows] == 0.0, axis=1)  # NaN is not rest either
                if moving.any():
                    raise ValueError(f"reset: world {rows[np.argmax(moving)]} does not start at rest ({name} != 0)")
        ok, why, rows = self._start_problems(qn, rows)
        if not ok.all():
            k = int(np.argmin(ok))
            raise ValueError(f"reset: world {rows[k]} cannot start: {why[k]}")

    def filter(self, state, action) -> ShieldResult:
        """The shield's decision for setpoints state = (q, qd, qdd) and actions (W, J).

        info: `min_distance` and `braking_time` of the candidate's rollout, `reason` (`Reason` codes); with
        `certified`, also `certified_bound` (the rollout's certified lower bound on the self/static distances)."""
        q, qd, qdd = state
        candidate, lo, hi = self.kinematic.next_acceleration_and_bounds(action, q, qd, qdd)
        roll = self.check(q, qd, qdd, candidate)
        w, j = q.shape
        qdd_next = wp.empty((w, j), dtype=wp.float32, device=self.device)
        executed = wp.empty((w, j), dtype=wp.float32, device=self.device)
        adjusted = wp.empty(w, dtype=wp.int32, device=self.device)
        wp.launch(_choose_kernel, dim=(w, j),
                  inputs=[q, qd, qdd, candidate, lo, hi, roll.safe, self._full, self._brake, self._clip],
                  outputs=[qdd_next, executed, adjusted], device=self.device)
        info = {"min_distance": roll.min_distance, "braking_time": roll.braking_time, "reason": roll.reason}
        if self.certified:
            info["certified_bound"] = roll.certified_bound
        return ShieldResult(executed, adjusted, qdd_next, info)


def _rows(num_worlds: int, worlds) -> np.ndarray:
    """The world indices `worlds` names (None: all; a boolean mask or indices)."""
    rows = np.arange(num_worlds) if worlds is None else np.asarray(worlds).reshape(-1)
    return np.nonzero(rows)[0] if rows.dtype == bool else rows


@wp.kernel
def _repeat_vec3_kernel(src: wp.array3d(dtype=wp.vec3), candidates: int, out: wp.array3d(dtype=wp.vec3)):
    r, s, m = wp.tid()
    out[r, s, m] = src[r / candidates, s, m]


@wp.kernel
def _repeat_float_kernel(src: wp.array3d(dtype=wp.float32), candidates: int, out: wp.array3d(dtype=wp.float32)):
    r, s, m = wp.tid()
    out[r, s, m] = src[r / candidates, s, m]


def _repeat_candidates(arrays, candidates: int):
    """Per-world arrays (W, S, M) repeated for each candidate: (W * C, S, M)."""
    if candidates == 1:
        return tuple(arrays)
    out = []
    for a in arrays:
        shape = (a.shape[0] * candidates, a.shape[1], a.shape[2])
        b = wp.empty(shape, dtype=a.dtype, device=a.device)
        kernel = _repeat_vec3_kernel if a.dtype == wp.vec3 else _repeat_float_kernel
        wp.launch(kernel, dim=shape, inputs=[a, candidates], outputs=[b], device=a.device)
        out.append(b)
    return tuple(out)


def sampling_tolerance(scene, dt: float = 0.1, checks_per_step: int = 3, poses: int = 2000, seed: int = 0) -> float:
    """How far (m) a checked pair's distance can fall between two of the shield's samples, at most.

    Between samples dt / checks apart, every pose is within dt / (2 checks) of a sampled one, and the distance
    of a pair changes at most as fast as its two capsules' surface points move. A point on a capsule moves at
    most sum_j |v_j| r_j, over the joints j that carry it, with r_j its largest distance from joint j's axis
    (prismatic: 1). So the tolerance is dt / (2 checks) x max over pairs of the two capsules' speed bounds,
    with |v_j| <= v_max_j and r_j maximised over `poses` random poses. It is a bound, loose by design; the
    benchmark reports the closest distances actually reached beside it."""
    from scenes.kinematics import JointType, link_transforms_reference

    tree, caps = scene.tree, scene.capsules
    rng = np.random.default_rng(seed)
    low, high = scene.position_range()
    q = np.zeros((poses, tree.num_q))
    q[:, : scene.num_joints] = rng.uniform(low, high, (poses, scene.num_joints))
    tf = link_transforms_reference(tree, q)
    v_max = np.maximum(scene.limits.velocity_max, -scene.limits.velocity_min)
    speed = np.zeros(len(caps.link))
    for c, link in enumerate(caps.link):
        if caps.moving[c]:
            continue
        ends = np.stack([tf[:, link, :3, :3] @ caps.p0[c] + tf[:, link, :3, 3],
                         tf[:, link, :3, :3] @ caps.p1[c] + tf[:, link, :3, 3]], axis=1)  # (P, 2, 3)
        node = link
        while node >= 0:
            col = tree.q_column[node]
            if 0 <= col < scene.num_joints:
                if tree.joint_type[node] == JointType.PRISMATIC:
                    speed[c] += v_max[col]
                elif tree.joint_type[node] == JointType.REVOLUTE:
                    axis = tf[:, node, :3, :3] @ tree.axis[node]
                    rel = ends - tf[:, node, None, :3, 3]
                    off_axis = rel - (rel @ axis[:, :, None]) * axis[:, None, :]
                    speed[c] += v_max[col] * (np.linalg.norm(off_axis, axis=-1).max() + caps.radius[c])
            node = tree.parent[node]
    pairs = scene.pairs
    fastest = 0.0
    for (i, j), cat in zip(pairs.capsule_capsule, pairs.capsule_capsule_category):
        fastest = max(fastest, speed[i] + speed[j])
    for i in np.concatenate([pairs.capsule_box[:, 0], pairs.capsule_floor[:, 0]]).astype(int):
        fastest = max(fastest, speed[i])
    return dt / (2 * checks_per_step) * fastest
