"""Batched inverse dynamics of one world of a fixed-base Newton model: one recursive Newton-Euler Warp kernel.

`InverseDynamics` evaluates tau = M(q) qdd + C(q, qd) qd + g(q) + D qd for setpoints of shape (W, S, J) (W worlds x
S sample times x J joints), one thread per (world, sample). It reads the `WorldTemplate` of the model
(scenes/dynamics/template.py), whose joint types are the project's `JointType` codes, the same as the FK kernels'
(scenes/kinematics.py), so it needs no Newton `State` per evaluation and is graph-capturable.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from scenes.arrays import as_warp, hand_back
from scenes.dynamics.template import world_template
from scenes.kinematics import JOINT_PRISMATIC, JOINT_REVOLUTE

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})


# Recursive Newton-Euler. Spatial quantities are in world coordinates about the world origin: a body's twist is
# (w, v) with v the velocity of the body point at the origin, its spatial acceleration (dw, dv) the time
# derivative of that; gravity enters as an upward acceleration of the world frame.
@wp.func
def _joint_motion(jtype: int, axis: wp.vec3, q: float):
    if jtype == JOINT_REVOLUTE:
        return wp.transform(wp.vec3(0.0), wp.quat_from_axis_angle(axis, q))
    if jtype == JOINT_PRISMATIC:
        return wp.transform(axis * q, wp.quat_identity())
    return wp.transform_identity()


@wp.func
def _motion_subspace(jtype: int, X_wj: wp.transform, axis: wp.vec3):
    """(angular, linear) parts of the joint's unit motion in world coordinates about the world origin."""
    axis_w = wp.transform_vector(X_wj, axis)
    if jtype == JOINT_REVOLUTE:
        return axis_w, wp.cross(wp.transform_get_translation(X_wj), axis_w)
    if jtype == JOINT_PRISMATIC:
        return wp.vec3(0.0), axis_w
    return wp.vec3(0.0), wp.vec3(0.0)


@wp.kernel
def _rnea_kernel(
    joint_type: wp.array(dtype=wp.int32),
    joint_parent: wp.array(dtype=wp.int32),
    joint_child: wp.array(dtype=wp.int32),
    joint_X_p: wp.array(dtype=wp.transform),
    joint_X_c: wp.array(dtype=wp.transform),
    joint_axis: wp.array(dtype=wp.vec3),
    joint_dof: wp.array(dtype=wp.int32),
    joint_armature: wp.array(dtype=wp.float32),
    joint_damping: wp.array(dtype=wp.float32),
    body_mass: wp.array(dtype=wp.float32),
    body_com: wp.array(dtype=wp.vec3),
    body_inertia: wp.array(dtype=wp.mat33),
    gravity: wp.vec3,
    q: wp.array3d(dtype=wp.float32),
    qd: wp.array3d(dtype=wp.float32),
    qdd: wp.array3d(dtype=wp.float32),
    # scratch, one row per (world, sample), one column per body
    body_X: wp.array2d(dtype=wp.transform),
    body_w: wp.array2d(dtype=wp.vec3),
    body_v: wp.array2d(dtype=wp.vec3),
    body_dw: wp.array2d(dtype=wp.vec3),
    body_dv: wp.array2d(dtype=wp.vec3),
    body_f: wp.array2d(dtype=wp.vec3),
    body_n: wp.array2d(dtype=wp.vec3),
    # output
    tau: wp.array3d(dtype=wp.float32),
):
    w, s = wp.tid()
    row = w * q.shape[1] + s
    num_joints = joint_type.shape[0]

    # Outward pass: body poses, twists and accelerations; each body's own wrench about the origin.
    for i in range(num_joints):
        parent = joint_parent[i]
        child = joint_child[i]
        jtype = joint_type[i]
        dof = joint_dof[i]
        X_wp = wp.transform_identity()
        w_p = wp.vec3(0.0)
        v_p = wp.vec3(0.0)
        dw_p = wp.vec3(0.0)
        dv_p = -gravity
        if parent >= 0:
            X_wp = body_X[row, parent]
            w_p = body_w[row, parent]
            v_p = body_v[row, parent]
            dw_p = body_dw[row, parent]
            dv_p = body_dv[row, parent]
        qi = float(0.0)
        qdi = float(0.0)
        qddi = float(0.0)
        if dof >= 0:
            qi = q[w, s, dof]
            qdi = qd[w, s, dof]
            qddi = qdd[w, s, dof]
        X_wj = X_wp * joint_X_p[i]
        X_wc = X_wj * _joint_motion(jtype, joint_axis[i], qi) * wp.transform_inverse(joint_X_c[i])
        s_ang, s_lin = _motion_subspace(jtype, X_wj, joint_axis[i])
        vj_ang = s_ang * qdi
        vj_lin = s_lin * qdi
        w_c = w_p + vj_ang
        v_c = v_p + vj_lin
        # A_child = A_parent + S qdd + V_parent x S qd (the axis is fixed in the parent, so dS/dt = V_p x S)
        dw_c = dw_p + s_ang * qddi + wp.cross(w_p, vj_ang)
        dv_c = dv_p + s_lin * qddi + wp.cross(w_p, vj_lin) + wp.cross(v_p, vj_ang)
        body_X[row, child] = X_wc
        body_w[row, child] = w_c
        body_v[row, child] = v_c
        body_dw[row, child] = dw_c
        body_dv[row, child] = dv_c

        rot = wp.quat_to_matrix(wp.transform_get_rotation(X_wc))
        inertia_w = rot * body_inertia[child] * wp.transpose(rot)
        com_w = wp.transform_point(X_wc, body_com[child])
        v_com = v_c + wp.cross(w_c, com_w)
        a_com = dv_c + wp.cross(dw_c, com_w) + wp.cross(w_c, v_com)
        f = body_mass[child] * a_com
        body_f[row, child] = f
        body_n[row, child] = inertia_w * dw_c + wp.cross(w_c, inertia_w * w_c) + wp.cross(com_w, f)

    # Inward pass: subtree wrenches, projected on each joint's motion subspace.
    for k in range(num_joints):
        i = num_joints - 1 - k
        parent = joint_parent[i]
        child = joint_child[i]
        dof = joint_dof[i]
        f = body_f[row, child]
        n = body_n[row, child]
        if dof >= 0:
            X_wp = wp.transform_identity()
            if parent >= 0:
                X_wp = body_X[row, parent]
            s_ang, s_lin = _motion_subspace(joint_type[i], X_wp * joint_X_p[i], joint_axis[i])
            tau[w, s, dof] = (wp.dot(s_ang, n) + wp.dot(s_lin, f) + joint_armature[i] * qdd[w, s, dof]
                              + joint_damping[i] * qd[w, s, dof])
        if parent >= 0:
            body_f[row, parent] = body_f[row, parent] + f
            body_n[row, parent] = body_n[row, parent] + n


# ------------------------------------------------------------------------------------------------------------
class InverseDynamics:
    """Batched inverse dynamics of one world of a fixed-base Newton model.

    `torques(q, qd, qdd)` gives tau = M(q) qdd + C(q, qd) qd + g(q) + D qd for arrays of shape (W, S, J) (or
    (W, J) or (J,)): any number of worlds W and sample times S; J is the number of DOFs of one world of the model, in
    Newton's DOF order. M includes `Model.joint_armature` (as Newton's `eval_mass_matrix` and MuJoCo do); D is the
    viscous joint damping `Model.joint_damping` (the URDF's <dynamics damping>, which SolverMuJoCo simulates; 0.5
    on ARMAR-6, none on the iiwa), left out with `include_damping=False`, which gives exactly what Newton's
    `eval_inverse_dynamics_force` computes. Coulomb friction and joint limits are not modelled. All worlds share
    world 0's parameters (SolverMuJoCo requires identical worlds as well).

    Arrays may be NumPy arrays, torch tensors or Warp float32 arrays; results come back as the same kind.
    """

    def __init__(self, model, device=None, include_damping: bool = True):
        self.template = world_template(model)
        self.include_damping = bool(include_damping)
        self.device = wp.get_device(device if device is not None else model.device)
        t, dev = self.template, self.device
        self._joint = dict(
            joint_type=wp.array(t.joint_type, dtype=wp.int32, device=dev),
            joint_parent=wp.array(t.joint_parent, dtype=wp.int32, device=dev),
            joint_child=wp.array(t.joint_child, dtype=wp.int32, device=dev),
            joint_X_p=wp.array(t.joint_X_p, dtype=wp.transform, device=dev),
            joint_X_c=wp.array(t.joint_X_c, dtype=wp.transform, device=dev),
            joint_axis=wp.array(t.joint_axis, dtype=wp.vec3, device=dev),
            joint_dof=wp.array(t.joint_dof, dtype=wp.int32, device=dev),
            joint_armature=wp.array(t.joint_armature, dtype=wp.float32, device=dev),
            joint_damping=wp.array(t.joint_damping if include_damping else 0.0 * t.joint_damping,
                                   dtype=wp.float32, device=dev),
            body_mass=wp.array(t.body_mass, dtype=wp.float32, device=dev),
            body_com=wp.array(t.body_com, dtype=wp.vec3, device=dev),
            body_inertia=wp.array(t.body_inertia, dtype=wp.mat33, device=dev),
        )
        self._gravity = wp.vec3(*t.gravity)
        self._scratch = None

    @property
    def num_joints(self) -> int:
        return self.template.num_dofs

    def reserve(self, rows: int):
        """Allocate scratch for `rows` = W x S evaluations (done on demand; call it before a graph capture)."""
        if self._scratch is not None and self._scratch[0].shape[0] >= rows:
            return
        shape = (rows, self.template.num_bodies)
        self._scratch = [wp.empty(shape, dtype=wp.transform, device=self.device)]
        self._scratch += [wp.empty(shape, dtype=wp.vec3, device=self.device) for _ in range(6)]

    def launch(self, q: wp.array, qd: wp.array, qdd: wp.array, tau: wp.array):
        """tau <- ID(q, qd, qdd) for float32 Warp arrays of shape (W, S, J) on this device (no checks, no host
        work beyond the launch, so it can be captured in a graph once `reserve(W * S)` has run)."""
        num_worlds, num_samples = q.shape[0], q.shape[1]
        self.reserve(num_worlds * num_samples)
        wp.launch(_rnea_kernel, dim=(num_worlds, num_samples),
                  inputs=[*self._joint.values(), self._gravity, q, qd, qdd, *self._scratch],
                  outputs=[tau], device=self.device)

    def torques(self, q, qd, qdd):
        """tau = M(q) qdd + C(q, qd) qd + g(q) + D qd, of the shape of q: (W, S, J), (W, J) or (J,)."""
        J = self.num_joints
        q, kind = as_warp(q, "q", np.float32, self.device, J, 3)
        qd, _ = as_warp(qd, "qd", np.float32, self.device, J, 3)
        qdd, _ = as_warp(qdd, "qdd", np.float32, self.device, J, 3)
        if not (q.shape == qd.shape == qdd.shape):
            raise ValueError(f"q, qd, qdd: shapes {q.shape}, {qd.shape}, {qdd.shape} differ")
        tau = wp.empty(q.shape, dtype=wp.float32, device=self.device)
        self.launch(q, qd, qdd, tau)
        return hand_back(tau, kind, copy=True)

    def gravity_torques(self, q):
        """g(q): the torques that hold the robot still at q (qd = qdd = 0)."""
        zero = np.zeros(np.shape(q), dtype=np.float32)
        if isinstance(q, wp.array):
            zero = wp.zeros(q.shape, dtype=wp.float32, device=self.device)
        return self.torques(q, zero, zero)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) for poses q of shape (P, J), as a NumPy array (P, J, J), from J + 1 evaluations per pose
        (columns M e_i = ID(q, 0, e_i) - g(q)). Meant for set-up work such as choosing gains."""
        J = self.num_joints
        q = np.atleast_2d(np.asarray(q.numpy() if isinstance(q, wp.array) else q, dtype=np.float32))
        P = q.shape[0]
        qs = np.repeat(q[:, None, :], J + 1, axis=1)
        qdd = np.zeros_like(qs)
        qdd[:, :J, :] = np.eye(J, dtype=np.float32)
        tau = self.torques(qs, np.zeros_like(qs), qdd)
        return np.swapaxes(tau[:, :J, :] - tau[:, J:, :], 1, 2).reshape(P, J, J)
