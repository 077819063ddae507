"""KinematicShield: the action mapping of thesis chapter 3, batched over worlds, as Warp kernels.

Every action in [-1, 1] per joint becomes the next acceleration setpoint inside the range [lo, hi] of safe
next accelerations (eq. 3.5), so that position, velocity, acceleration and jerk limits hold now and for every
future step, in continuous time. The method is defined in `reference.py`; the kernels are in `kernels.py`.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from robots.spec import JointLimits
from scenes.arrays import as_warp, hand_back, warp_scalar
from shields.kinematic.kernels import STATUS_NAN_ACTION, STATUS_UNSAFE_STATE, kernels_for


class KinematicShield:
    """Batched kinematic action mapping for W worlds x J joints.

    Args:
        limits: the joints' limits; the jerk is capped at (a_max - a_min) / dt (`JointLimits.for_time_step`).
        dt: time between decisions in seconds (0.1 for the shield experiments of the thesis).
        device: Warp device ("cpu", "cuda", "cuda:0", ...).
        dtype: float32 (default, for simulation) or float64.
        strict: raise `ValueError` on a NaN action or an unsafe state instead of braking and counting it. This
            reads the status back to the host on every call.

    Arrays (q, qd, qdd, action) may be NumPy arrays, torch tensors or Warp arrays of shape (W, J) or (J,);
    results come back as the same kind and shape.
    """

    def __init__(self, limits: JointLimits, dt: float, device: str = "cpu", dtype=np.float32,
                 strict: bool = False):
        if not isinstance(limits, JointLimits):
            raise ValueError(f"limits must be a JointLimits, got {type(limits).__name__}")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.limits = limits.for_time_step(float(dt))
        self.dt = float(dt)
        self.device = wp.get_device(device)
        self.dtype = np.dtype(dtype)
        self.scalar = warp_scalar(self.dtype)
        self.strict = bool(strict)
        self._k = kernels_for(self.scalar)
        self._joints = self._k.joints_array(self.limits, self.dt, self.device)
        self._status = None
        self._pending = False
        self._counts = {"nan_actions": 0, "unsafe_states": 0}

    @property
    def num_joints(self) -> int:
        return self.limits.num_joints

    @property
    def joints(self) -> wp.array:
        """The per-joint limits as the kernels read them: (J,) structs of `kernels_for(self.scalar).Joint`, for
        other kernels built on the mapping (the braking shield's rollouts)."""
        return self._joints

    # ------------------------------------------------------------------------------------------------------
    def _inputs(self, **arrays):
        converted, kind, shape = [], None, None
        for name, x in arrays.items():
            arr, k = as_warp(x, name, self.dtype, self.device, self.num_joints)
            if shape is None:
                kind, shape = k, arr.shape
            elif arr.shape != shape:
                raise ValueError(f"{name}: shape {tuple(arr.shape)} does not match {tuple(shape)}")
            converted.append(arr)
        return converted, kind

    def _empty(self, shape, dtype=None):
        return wp.empty(shape, dtype=dtype or self.scalar, device=self.device)

    def _record(self, status: wp.array):
        """Keep the per-joint status of the last call; counting happens lazily (no host round trip)."""
        self._status = status
        if self.strict:
            codes = status.numpy()
            for code, what in ((STATUS_NAN_ACTION, "NaN action"), (STATUS_UNSAFE_STATE, "unsafe state")):
                hit = np.argwhere(codes == code)
                if hit.size:
                    w, j = hit[0]
                    raise ValueError(f"{what} in world {w}, joint {self.limits.names[j]!r} "
                                     f"({hit.shape[0]} joint(s) affected)")
        else:
            self._pending = True

    @property
    def info(self) -> dict:
        """Counts since construction: `nan_actions` replaced by braking, `unsafe_states` met (range collapsed
        to braking), and `last_status`, the (W, J) status codes of the last call (0 ok, 1 unsafe state, 2 NaN
        action)."""
        if self._pending:
            codes = self._status.numpy()
            self._counts["nan_actions"] += int(np.count_nonzero(codes == STATUS_NAN_ACTION))
            self._counts["unsafe_states"] += int(np.count_nonzero(codes == STATUS_UNSAFE_STATE))
            self._pending = False
        return dict(self._counts, last_status=None if self._status is None else self._status.numpy())

    # ------------------------------------------------------------------------------------------------------
    def bounds(self, q, qd, qdd):
        """(lo, hi): the range of safe next accelerations per joint (eqs. 3.5-3.14)."""
        (q, qd, qdd), kind = self._inputs(q=q, qd=qd, qdd=qdd)
        lo, hi = self._empty(q.shape), self._empty(q.shape)
        status = self._empty(q.shape, wp.int32)
        wp.launch(self._k.bounds_kernel, dim=_joint_major(q.shape), inputs=[q, qd, qdd, self._joints],
                  outputs=[lo, hi, status], device=self.device)
        self._record(status)
        return hand_back(lo, kind), hand_back(hi, kind)

    def next_acceleration(self, action, q, qd, qdd):
        """Eq. 3.5: the next acceleration setpoint for `action` (clipped into [-1, 1]; NaN means brake)."""
        return self.next_acceleration_and_bounds(action, q, qd, qdd)[0]

    def next_acceleration_and_bounds(self, action, q, qd, qdd):
        """(next acceleration, lo, hi): eq. 3.5 and the range it maps into, from one evaluation of the bounds."""
        (action, q, qd, qdd), kind = self._inputs(action=action, q=q, qd=qd, qdd=qdd)
        out, lo, hi = self._empty(q.shape), self._empty(q.shape), self._empty(q.shape)
        status = self._empty(q.shape, wp.int32)
        wp.launch(self._k.map_action_kernel, dim=_joint_major(q.shape), inputs=[action, q, qd, qdd, self._joints],
                  outputs=[out, status, lo, hi], device=self.device)
        self._record(status)
        return hand_back(out, kind), hand_back(lo, kind), hand_back(hi, kind)

    def braking_acceleration(self, q, qd, qdd):
        """The next acceleration of each joint's braking trajectory (section 4.5.1)."""
        (q, qd, qdd), kind = self._inputs(q=q, qd=qd, qdd=qdd)
        out = self._empty(q.shape)
        wp.launch(self._k.brake_kernel, dim=q.shape, inputs=[q, qd, qdd, self._joints],
                  outputs=[out], device=self.device)
        return hand_back(out, kind)

    def step(self, q, qd, qdd, qdd_next):
        """(q, qd, qdd) after one decision step of constant jerk towards `qdd_next`."""
        (q, qd, qdd, qdd_next), kind = self._inputs(q=q, qd=qd, qdd=qdd, qdd_next=qdd_next)
        outs = [self._empty(q.shape) for _ in range(3)]
        wp.launch(self._k.step_kernel, dim=q.shape, inputs=[q, qd, qdd, qdd_next, self.scalar(self.dt)],
                  outputs=outs, device=self.device)
        return tuple(hand_back(o, kind) for o in outs)

    def interpolate(self, q, qd, qdd, qdd_next, n: int):
        """Setpoints (q, qd, qdd) at the n sub-steps t = dt k / n, k = 1..n, each of shape (W, n, J)."""
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise ValueError(f"n must be a positive integer number of sub-steps, got {n!r}")
        (q, qd, qdd, qdd_next), kind = self._inputs(q=q, qd=qd, qdd=qdd, qdd_next=qdd_next)
        shape = (q.shape[0], int(n), q.shape[1])
        outs = [self._empty(shape) for _ in range(3)]
        wp.launch(self._k.interpolate_kernel, dim=shape,
                  inputs=[q, qd, qdd, qdd_next, self.scalar(self.dt), int(n)], outputs=outs, device=self.device)
        return tuple(hand_back(o, kind) for o in outs)

    def violation(self, q, qd, qdd):
        """Per joint: the largest normalised limit excess of the state and its braking trajectory (<= 0 safe)."""
        (q, qd, qdd), kind = self._inputs(q=q, qd=qd, qdd=qdd)
        out = self._empty(q.shape)
        wp.launch(self._k.violation_kernel, dim=_joint_major(q.shape), inputs=[q, qd, qdd, self._joints],
                  outputs=[out], device=self.device)
        return hand_back(out, kind)

    def is_feasible(self, q, qd, qdd):
        """Per world: whether every joint has a non-empty safe range now and forever (for initial states)."""
        tol = self._k.tolerances["valid"]
        v = self.violation(q, qd, qdd)
        if isinstance(v, wp.array):
            v = v.numpy()
        ok = v <= tol
        return ok.all(axis=-1)

    def check_state(self, q, qd, qdd, what: str = "state"):
        """Raise ValueError naming the first joint whose state is outside its limits or cannot brake safely."""
        v = self.violation(q, qd, qdd)
        v = v.numpy() if isinstance(v, wp.array) else (v.cpu().numpy() if hasattr(v, "cpu") else np.asarray(v))
        v = np.atleast_2d(v)
        bad = np.argwhere(~(v <= self._k.tolerances["valid"]))
        if bad.size:
            w, j = bad[0]
            raise ValueError(f"{what} of world {w}, joint {self.limits.names[j]!r} is not safe: it is outside its "
                             f"limits or cannot brake without leaving them (violation {v[w, j]:.3g}, "
                             f"{bad.shape[0]} joint(s) affected)")


def _joint_major(shape) -> tuple[int, int]:
    """Launch dimensions (joints, worlds) for arrays of shape (worlds, joints) (see kernels.py, "Kernels")."""
    return shape[1], shape[0]
