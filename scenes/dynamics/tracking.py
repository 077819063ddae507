"""Setpoint tracking, the "dynamic" fidelity: `SetpointTracker` steps `newton.solvers.SolverMuJoCo` over one
decision step split into sub-steps, with a joint-space PD drive plus the inverse-dynamics feedforward of the
setpoints (scenes/dynamics/inverse.py), clamped to the effort limits and applied as `control.joint_f`. The applied
torques are therefore known exactly; they are reported per sub-step (`TrackingStep`). Why the drive is this
explicit PD + feedforward and not Newton's joint-target PD: see the package docstring (scenes/dynamics/__init__.py).

Sub-step timing: sub-step k (k = 1..n) runs from t_{k-1} to t_k = k dt / n. Its torque is evaluated at the
state of t_{k-1}; the positions and velocities reported for it are those at t_k. MuJoCo's Euler step is
semi-implicit (v_k = v_{k-1} + h qdd, q_k = q_{k-1} + h v_k), so the velocity it carries is the secant velocity of
the step (about qd_set(t_k - h/2)); the feedforward uses the secant velocity and the central second difference of
the position setpoints, which makes the setpoint positions an exact solution of the discrete dynamics.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from scenes.arrays import ArrayKind, as_warp, hand_back
from scenes.dynamics.inverse import InverseDynamics

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

# Tracking drive: per-joint stiffness kp = I w^2 and damping kd = 2 zeta I w, with I the smallest effective
# inertia of the joint over reference poses and w = 2 pi x bandwidth, by default w = TRACKING_OMEGA_H / h. The drive
# is explicit (evaluated at the start of each sub-step), so a mode of the coupled arm that sees lambda times its
# joints' gains is stable if lambda (x^2 + 4 zeta x) < 4 with x = w h. With x = 0.2 (7.6 Hz at h = 0.1 s / 24) and
# lambda, the largest eigenvalue of diag(I)^1/2 M^-1 diag(I)^1/2 over 500 random poses, at 1.9 for the iiwa, 2.6
# for ARMAR-6 and 2.0 for the human, that is 1.6, 2.2 and 1.7 against 4. The feedforward does the tracking; the
# PD only corrects rounding and recovers from saturation, so a modest bandwidth is enough.
TRACKING_OMEGA_H = 0.2
TRACKING_DAMPING_RATIO = 1.0
# Reference poses for the effective inertia: the zero pose and this many random poses within the joint limits.
GAIN_REFERENCE_POSES = 64
GAIN_REFERENCE_SEED = 0
# Position range sampled for joints without position limits (rad or m).
UNLIMITED_SAMPLE_RANGE = np.pi
# Newton stores "no limit" as a huge number; anything beyond this counts as unlimited.
_UNLIMITED = 1.0e9


# ------------------------------------------------------------------------------------------------------------
# Setpoint tracking with SolverMuJoCo.
# Sub-step k runs from t_{k-1} ("a") to t_k ("b"). Within a decision step the setpoints are one cubic, so with
# j = (qdd_b - qdd_a) / h the secant velocity into t_{k-1} and the central second difference at t_{k-1} follow from
# the setpoint derivatives without cancellation: V_a = qd_a - h/2 qdd_a + h^2/6 j_in and A = qdd_a + h/6 (j - j_in),
# with j_in the jerk of the sub-step before (that of the previous decision step for k = 1, kept in the history).
@wp.kernel
def _prepare_substeps_kernel(
    q_set: wp.array3d(dtype=wp.float32),
    qd_set: wp.array3d(dtype=wp.float32),
    qdd_set: wp.array3d(dtype=wp.float32),
    hist_q: wp.array2d(dtype=wp.float32),
    hist_qd: wp.array2d(dtype=wp.float32),
    hist_qdd: wp.array2d(dtype=wp.float32),
    hist_jerk: wp.array2d(dtype=wp.float32),
    inv_h: float,
    half_h: float,
    h2_over_6: float,
    h_over_6: float,
    # outputs: setpoint at the start of each sub-step, the secant velocity into it, the second difference
    q_start: wp.array3d(dtype=wp.float32),
    v_start: wp.array3d(dtype=wp.float32),
    a_start: wp.array3d(dtype=wp.float32),
):
    w, k, j = wp.tid()
    q_a = hist_q[w, j]
    qd_a = hist_qd[w, j]
    qdd_a = hist_qdd[w, j]
    jerk_in = hist_jerk[w, j]
    if k >= 1:
        q_a = q_set[w, k - 1, j]
        qd_a = qd_set[w, k - 1, j]
        qdd_a = qdd_set[w, k - 1, j]
        qdd_z = hist_qdd[w, j]
        if k >= 2:
            qdd_z = qdd_set[w, k - 2, j]
        jerk_in = (qdd_a - qdd_z) * inv_h
    jerk = (qdd_set[w, k, j] - qdd_a) * inv_h
    q_start[w, k, j] = q_a
    v_start[w, k, j] = qd_a - half_h * qdd_a + h2_over_6 * jerk_in
    a_start[w, k, j] = qdd_a + h_over_6 * (jerk - jerk_in)


@wp.kernel
def _drive_kernel(
    k: int,
    h: float,
    q_start: wp.array3d(dtype=wp.float32),
    v_start: wp.array3d(dtype=wp.float32),
    a_start: wp.array3d(dtype=wp.float32),
    feedforward: wp.array3d(dtype=wp.float32),
    kp: wp.array(dtype=wp.float32),
    kd: wp.array(dtype=wp.float32),
    effort_limit: wp.array(dtype=wp.float32),
    viscous_damping: wp.array(dtype=wp.float32),
    joint_q: wp.array(dtype=wp.float32),
    joint_qd: wp.array(dtype=wp.float32),
    dof_offset: int,
    # outputs
    joint_f: wp.array(dtype=wp.float32),
    torque: wp.array3d(dtype=wp.float32),
    requested: wp.array3d(dtype=wp.float32),
):
    w, j = wp.tid()
    i = dof_offset + w * q_start.shape[2] + j
    # The feedforward holds the joint damping at V_a, but MuJoCo's Euler step applies it implicitly, at the end
    # velocity of the sub-step, which on the setpoint trajectory is V_a + h A.
    t = (feedforward[w, k, j] + viscous_damping[j] * h * a_start[w, k, j]
         + kp[j] * (q_start[w, k, j] - joint_q[i]) + kd[j] * (v_start[w, k, j] - joint_qd[i]))
    requested[w, k, j] = t  # what the drive asks for; beyond the effort limit the drive saturates
    t = wp.clamp(t, -effort_limit[j], effort_limit[j])
    joint_f[i] = t
    torque[w, k, j] = t


@wp.kernel
def _actual_state_kernel(k: int, joint_q: wp.array(dtype=wp.float32), joint_qd: wp.array(dtype=wp.float32),
                         a_start: wp.array3d(dtype=wp.float32), dof_offset: int,
                         q_act: wp.array3d(dtype=wp.float32), v_act: wp.array3d(dtype=wp.float32),
                         a_k: wp.array3d(dtype=wp.float32)):
    """The actual state at the start of sub-step k and its setpoint acceleration, as (W, 1, J) for the inverse
    dynamics of the computed-torque feedforward."""
    w, j = wp.tid()
    i = dof_offset + w * a_start.shape[2] + j
    q_act[w, 0, j] = joint_q[i]
    v_act[w, 0, j] = joint_qd[i]
    a_k[w, 0, j] = a_start[w, k, j]


@wp.kernel
def _store_feedforward_kernel(k: int, ff_k: wp.array3d(dtype=wp.float32), feedforward: wp.array3d(dtype=wp.float32)):
    w, j = wp.tid()
    feedforward[w, k, j] = ff_k[w, 0, j]


@wp.kernel
def _record_kernel(
    k: int,
    joint_q: wp.array(dtype=wp.float32),
    joint_qd: wp.array(dtype=wp.float32),
    dof_offset: int,
    q_out: wp.array3d(dtype=wp.float32),
    qd_out: wp.array3d(dtype=wp.float32),
):
    w, j = wp.tid()
    i = dof_offset + w * q_out.shape[2] + j
    q_out[w, k, j] = joint_q[i]
    qd_out[w, k, j] = joint_qd[i]


@wp.kernel
def _shift_history_kernel(q_set: wp.array3d(dtype=wp.float32), qd_set: wp.array3d(dtype=wp.float32),
                          qdd_set: wp.array3d(dtype=wp.float32), inv_h: float,
                          hist_q: wp.array2d(dtype=wp.float32), hist_qd: wp.array2d(dtype=wp.float32),
                          hist_qdd: wp.array2d(dtype=wp.float32), hist_jerk: wp.array2d(dtype=wp.float32)):
    w, j = wp.tid()
    n = q_set.shape[1]
    qdd_z = hist_qdd[w, j]
    if n >= 2:
        qdd_z = qdd_set[w, n - 2, j]
    hist_jerk[w, j] = (qdd_set[w, n - 1, j] - qdd_z) * inv_h
    hist_q[w, j] = q_set[w, n - 1, j]
    hist_qd[w, j] = qd_set[w, n - 1, j]
    hist_qdd[w, j] = qdd_set[w, n - 1, j]


@wp.kernel
def _reset_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                  qdd: wp.array2d(dtype=wp.float32), mask: wp.array(dtype=wp.int32), half_h: float,
                  dof_offset: int, joint_q: wp.array(dtype=wp.float32), joint_qd: wp.array(dtype=wp.float32),
                  hist_q: wp.array2d(dtype=wp.float32), hist_qd: wp.array2d(dtype=wp.float32),
                  hist_qdd: wp.array2d(dtype=wp.float32), hist_jerk: wp.array2d(dtype=wp.float32)):
    w, j = wp.tid()
    if mask[w] == 0:
        return
    i = dof_offset + w * q.shape[1] + j
    joint_q[i] = q[w, j]
    # The simulated velocity is the secant velocity of the sub-step that ends now (jerk before unknown: 0).
    joint_qd[i] = qd[w, j] - half_h * qdd[w, j]
    hist_q[w, j] = q[w, j]
    hist_qd[w, j] = qd[w, j]
    hist_qdd[w, j] = qdd[w, j]
    hist_jerk[w, j] = 0.0


@wp.kernel
def _copy_floats_kernel(src: wp.array(dtype=wp.float32), dst: wp.array(dtype=wp.float32)):
    i = wp.tid()
    dst[i] = src[i]


@wp.kernel
def _copy_bodies_kernel(src_q: wp.array(dtype=wp.transform), src_qd: wp.array(dtype=wp.spatial_vector),
                        dst_q: wp.array(dtype=wp.transform), dst_qd: wp.array(dtype=wp.spatial_vector)):
    i = wp.tid()
    dst_q[i] = src_q[i]
    dst_qd[i] = src_qd[i]


@dataclasses.dataclass
class TrackingStep:
    """One decision step of tracking, each of shape (W, n, J): positions and velocities at the end of each
    sub-step (t_k, k = 1..n), the torques applied during it (clamped to the effort limits) and the torques the
    drive asked for before clamping (|requested| > effort limit: the drive saturated)."""

    q: object
    qd: object
    torque: object
    requested: object


class SetpointTracker:
    """The joints of a fixed-base Newton model follow position setpoints under SolverMuJoCo, batched over worlds.

    Args:
        model: finalised Newton model with W identical worlds (`builder.replicate` or repeated `add_urdf`),
            revolute/prismatic/fixed joints only, no joint-target gains (`joint_target_ke/kd` zero: the drive is
            this class's own).
        dt: decision step in seconds; substeps: MuJoCo steps per decision step (h = dt / substeps).
        stiffness, damping: per-joint PD gains (J,) in N m/rad and N m s/rad (N/m, N s/m for prismatic joints);
            by default derived from `bandwidth_hz` (default TRACKING_OMEGA_H / (2 pi h)) and `damping_ratio`.
        effort_limit: per-joint torque limits (J,); default `model.joint_effort_limit` (the URDF's efforts).
        contacts: let MuJoCo simulate contacts between the shapes (off: the shields and metrics detect
            collisions by distance checks).
        use_graph: capture a whole decision step as one Warp graph (CPU and CUDA) after a first eager step.

    `reset(q, qd, qdd)` sets the state and the setpoint history; `step(q_set, qd_set, qdd_set)` runs one
    decision step along the setpoints of shape (W, n, J) at t_k = k dt / n, k = 1..n, which must be the
    constant-jerk interpolation of the decision step (`KinematicShield.interpolate(..., n)`), continuing from
    the last sub-step's setpoint. Sub-step k applies, from the state at t_{k-1},

        tau = clamp(ID(q_a, V_a, A) + D h A + kp (q_a - q) + kd (V_a - qd), -effort_limit, effort_limit)

    where q_a is the setpoint at t_{k-1}, V_a the secant velocity into it, A the central second difference of the
    setpoint positions (see `_prepare_substeps_kernel`) and D h A moves the joint damping to the end velocity
    of the sub-step, where MuJoCo's Euler step applies it. With these the setpoint positions solve MuJoCo's
    discrete dynamics exactly, and the PD only corrects rounding and saturation. `step` returns a `TrackingStep`.
    """

    def __init__(self, model, *, dt: float = 0.1, substeps: int = 24, stiffness=None, damping=None,
                 bandwidth_hz: float | None = None, damping_ratio: float = TRACKING_DAMPING_RATIO,
                 effort_limit=None, contacts: bool = False, use_graph: bool = True):
        import newton

        if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.model = model
        self.device = wp.get_device(model.device)
        self.dynamics = InverseDynamics(model)  # the feedforward
        t = self.dynamics.template
        J, W = t.num_dofs, t.num_worlds
        if np.any(model.joint_target_ke.numpy() != 0) or np.any(model.joint_target_kd.numpy() != 0):
            raise ValueError("model: joint_target_ke/kd must be zero (SetpointTracker applies its own drive)")
        self.num_worlds, self.num_joints, self.substeps = W, J, int(substeps)
        self.dt = float(dt)
        self.substep_dt = self.dt / self.substeps
        self.effort_limit = self._per_joint("effort_limit", t.effort_limit if effort_limit is None else effort_limit)
        if np.any(self.effort_limit <= 0):
            raise ValueError(f"effort_limit: must be positive, got {self.effort_limit}")
        if stiffness is None or damping is None:
            kp, kd = self.default_gains(bandwidth_hz, damping_ratio)
            stiffness = kp if stiffness is None else stiffness
            damping = kd if damping is None else damping
        self.stiffness = self._per_joint("stiffness", stiffness)
        self.damping = self._per_joint("damping", damping)
        if np.any(self.stiffness < 0) or np.any(self.damping < 0):
            raise ValueError("stiffness, damping: must not be negative")

        # Euler: semi-implicit Euler with only the joint damping implicit (the drive accounts for it); joint_f has
        # no velocity derivative, so the torque written there is exactly what acts.
        self.solver = newton.solvers.SolverMuJoCo(model, disable_contacts=not contacts, integrator="euler")
        self._states = [model.state(), model.state()]
        self.control = model.control()
        if self.control.joint_f is None:
            self.control.joint_f = wp.zeros(model.joint_dof_count, dtype=wp.float32, device=self.device)

        dev, n = self.device, self.substeps
        buf3 = lambda: wp.zeros((W, n, J), dtype=wp.float32, device=dev)  # noqa: E731
        self._setpoints = [buf3() for _ in range(3)]  # q, qd, qdd at t_1..t_n, copied in by step()
        self._q_start, self._v_start, self._a_start, self._feedforward = (buf3() for _ in range(4))
        self._q_out, self._qd_out, self._torque, self._requested = buf3(), buf3(), buf3(), buf3()
        # The setpoint at the end of the last decision step (q, qd, qdd) and the jerk of its last sub-step.
        self._history = [wp.zeros((W, J), dtype=wp.float32, device=dev) for _ in range(4)]
        # the actual state, its setpoint acceleration and its feedforward, one sub-step at a time (W, 1, J)
        self._actual = [wp.zeros((W, 1, J), dtype=wp.float32, device=dev) for _ in range(4)]
        joint_damping = np.zeros(J)
        joint_damping[t.joint_dof[t.joint_dof >= 0]] = t.joint_damping[t.joint_dof >= 0]
        self._gains = [wp.array(x, dtype=wp.float32, device=dev)
                       for x in (self.stiffness, self.damping, self.effort_limit, joint_damping)]
        self.dynamics.reserve(W * n)
        self.use_graph = bool(use_graph)
        self._graph = None
        self.reset(np.zeros((W, J), dtype=np.float32))

    # --------------------------------------------------------------------------------------------------------
    def _per_joint(self, name, values) -> np.ndarray:
        arr = np.broadcast_to(np.asarray(values, dtype=np.float64), (self.num_joints,)).copy()
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: must be finite, got {arr}")
        return arr

    def effective_inertia(self, poses: int = GAIN_REFERENCE_POSES, seed: int = GAIN_REFERENCE_SEED) -> np.ndarray:
        """Per joint, the smallest 1 / (M^-1)_jj over the zero pose and `poses` random poses within the limits:
        the inertia a joint drives when the other joints are free."""
        t = self.dynamics.template
        lo = np.where(t.position_lower > -_UNLIMITED, t.position_lower, -UNLIMITED_SAMPLE_RANGE)
        hi = np.where(t.position_upper < _UNLIMITED, t.position_upper, UNLIMITED_SAMPLE_RANGE)
        rng = np.random.default_rng(seed)
        q = np.vstack([np.clip(np.zeros(self.num_joints), lo, hi), rng.uniform(lo, hi, (poses, self.num_joints))])
        m = self.dynamics.mass_matrix(q.astype(np.float32)).astype(np.float64)
        return (1.0 / np.diagonal(np.linalg.inv(m), axis1=1, axis2=2)).min(axis=0)

    def default_gains(self, bandwidth_hz: float | None = None,
                      damping_ratio: float = TRACKING_DAMPING_RATIO) -> tuple[np.ndarray, np.ndarray]:
        """(stiffness, damping) = (I w^2, 2 zeta I w) with I = `effective_inertia()` and w = 2 pi bandwidth
        (default w = TRACKING_OMEGA_H / h)."""
        omega = TRACKING_OMEGA_H / self.substep_dt if bandwidth_hz is None else 2.0 * np.pi * float(bandwidth_hz)
        if not (np.isfinite(omega) and omega > 0):
            raise ValueError(f"bandwidth_hz must be positive, got {bandwidth_hz!r}")
        inertia = self.effective_inertia()
        return inertia * omega**2, 2.0 * float(damping_ratio) * inertia * omega

    # --------------------------------------------------------------------------------------------------------
    @property
    def state(self):
        """The Newton state of the robots now (after the last step)."""
        return self._states[0]

    def reset(self, q, qd=None, qdd=None, worlds=None):
        """Put the robots at q (W, J) with velocity qd and acceleration qdd (default 0), as setpoints and as
        state. `worlds`: optional boolean mask (W,) of the worlds to reset; the others keep their state."""
        W, J = self.num_worlds, self.num_joints
        q, _ = as_warp(q, "q", np.float32, self.device, J, 2)
        zero = np.zeros((W, J), dtype=np.float32)
        qd, _ = as_warp(zero if qd is None else qd, "qd", np.float32, self.device, J, 2)
        qdd, _ = as_warp(zero if qdd is None else qdd, "qdd", np.float32, self.device, J, 2)
        for name, arr in (("q", q), ("qd", qd), ("qdd", qdd)):
            if arr.shape != (W, J):
                raise ValueError(f"{name}: expected shape ({W}, {J}), got {tuple(arr.shape)}")
        if isinstance(worlds, wp.array):  # an int32 mask on the device (device bookkeeping: no host read)
            mask = worlds
        else:
            mask = np.ones(W, dtype=np.int32) if worlds is None else np.asarray(worlds, dtype=bool).astype(np.int32)
        if mask.shape != (W,):
            raise ValueError(f"worlds: expected a mask of shape ({W},), got {mask.shape}")
        if not isinstance(mask, wp.array):
            mask = wp.array(mask, dtype=wp.int32, device=self.device)
        state = self._states[0]
        wp.launch(_reset_kernel, dim=(W, J),
                  inputs=[q, qd, qdd, mask, 0.5 * self.substep_dt,
                          self.dynamics.template.dof_offset],
                  outputs=[state.joint_q, state.joint_qd, *self._history], device=self.device)
        import newton

        newton.eval_fk(self.model, state.joint_q, state.joint_qd, state)

    def step(self, q_set, qd_set, qdd_set) -> TrackingStep:
        """Track the setpoints (W, n, J) over one decision step; see `TrackingStep`.

        Results come back as the kind of array q_set is; Warp results are the tracker's buffers (valid until
        the next step)."""
        W, n, J = self.num_worlds, self.substeps, self.num_joints
        kind = None
        for name, x, buf in zip(("q_set", "qd_set", "qdd_set"), (q_set, qd_set, qdd_set), self._setpoints):
            arr, k = as_warp(x, name, np.float32, self.device, J, 3)
            kind = kind or k
            if arr.shape != (W, n, J):
                raise ValueError(f"{name}: expected shape ({W}, {n}, {J}), got {tuple(arr.shape)}")
            wp.launch(_copy_floats_kernel, dim=W * n * J, inputs=[arr.flatten()], outputs=[buf.flatten()],
                      device=self.device)
        if self._graph is not None:
            wp.capture_launch(self._graph)
        else:
            self._decision_step()
            if self.use_graph:
                # The first (eager) step has loaded every module; capture the same launches for later steps.
                with wp.ScopedCapture(device=self.device) as capture:
                    self._decision_step()
                self._graph = capture.graph
        kind = ArrayKind(kind.library, 0)
        return TrackingStep(*(hand_back(a, kind, copy=True)
                              for a in (self._q_out, self._qd_out, self._torque, self._requested)))

    def _decision_step(self):
        W, n, J = self.num_worlds, self.substeps, self.num_joints
        h, dev, offset = self.substep_dt, self.device, self.dynamics.template.dof_offset
        wp.launch(_prepare_substeps_kernel, dim=(W, n, J),
                  inputs=[*self._setpoints, *self._history, 1.0 / h, 0.5 * h, h * h / 6.0, h / 6.0],
                  outputs=[self._q_start, self._v_start, self._a_start], device=dev)
        state_in, state_out = self._states
        q_act, v_act, a_k, ff_k = self._actual
        for k in range(n):
            # Computed torque: the inverse dynamics at the actual state with the setpoints' acceleration, so that
            # gravity and Coriolis terms are those of where the robot is (a feedforward taken at the setpoints
            # leaves the error dynamics with the gravity gradient as a negative stiffness, which beat the PD gains
            # of some iiwa joints at rest: errors grew by 20 % per step). On the setpoints both are the same.
            wp.launch(_actual_state_kernel, dim=(W, J),
                      inputs=[k, state_in.joint_q, state_in.joint_qd, self._a_start, offset],
                      outputs=[q_act, v_act, a_k], device=dev)
            self.dynamics.launch(q_act, v_act, a_k, ff_k)
            wp.launch(_store_feedforward_kernel, dim=(W, J), inputs=[k, ff_k], outputs=[self._feedforward],
                      device=dev)
            wp.launch(_drive_kernel, dim=(W, J),
                      inputs=[k, h, self._q_start, self._v_start, self._a_start, self._feedforward, *self._gains,
                              state_in.joint_q, state_in.joint_qd, offset],
                      outputs=[self.control.joint_f, self._torque, self._requested], device=dev)
            self.solver.step(state_in, state_out, self.control, None, h)
            wp.launch(_record_kernel, dim=(W, J), inputs=[k, state_out.joint_q, state_out.joint_qd, offset],
                      outputs=[self._q_out, self._qd_out], device=dev)
            state_in, state_out = state_out, state_in
        if n % 2 == 1:
            # The last sub-step wrote the second state; keep "the state now" in the first.
            src, dst = self._states[1], self._states[0]
            wp.launch(_copy_floats_kernel, dim=src.joint_q.shape[0], inputs=[src.joint_q], outputs=[dst.joint_q],
                      device=dev)
            wp.launch(_copy_floats_kernel, dim=src.joint_qd.shape[0], inputs=[src.joint_qd],
                      outputs=[dst.joint_qd], device=dev)
            wp.launch(_copy_bodies_kernel, dim=src.body_q.shape[0], inputs=[src.body_q, src.body_qd],
                      outputs=[dst.body_q, dst.body_qd], device=dev)
        wp.launch(_shift_history_kernel, dim=(W, J), inputs=[*self._setpoints, 1.0 / h], outputs=self._history,
                  device=dev)
