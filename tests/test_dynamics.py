"""scenes.dynamics: inverse dynamics against MuJoCo and Newton, gravity by hand, the Newton model and the scene's
kinematic tree as one chain, setpoint tracking (CPU only)."""

from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np
import pytest

wp = pytest.importorskip("warp")
newton = pytest.importorskip("newton")
mujoco = pytest.importorskip("mujoco")

import robots  # noqa: E402
import scenes  # noqa: E402
from scenes.dynamics import (  # noqa: E402
    InverseDynamics,
    SetpointTracker,
    check_same_chain,
    newton_joint_types,
    world_template,
)
from scenes.kinematics import JointType  # noqa: E402
from shields.kinematic import KinematicShield  # noqa: E402

DT = 0.1
SUBSTEPS = 24
H = DT / SUBSTEPS
GRAVITY = 9.81
# A pose of the iiwa away from the limits and from the straight-up singularity.
IIWA_START = np.array([0.3, 0.6, -0.2, -1.2, 0.4, 0.8, 0.1], dtype=np.float32)


def build_model(name: str, num_worlds: int = 1, floating: bool = False):
    robot = newton.ModelBuilder()
    robot.add_urdf(str(robots.load(name).description_path), floating=floating)
    builder = robot
    if num_worlds > 1:
        builder = newton.ModelBuilder()
        builder.replicate(robot, num_worlds)
    with warnings.catch_warnings():
        # ARMAR-6's description has two bodies whose inertia Newton corrects; both models see the corrected one.
        warnings.filterwarnings("ignore", message="Inertia validation corrected")
        return builder.finalize("cpu")


@pytest.fixture(scope="module")
def models():
    cache = {}

    def get(name, num_worlds=1):
        if (name, num_worlds) not in cache:
            cache[name, num_worlds] = build_model(name, num_worlds)
        return cache[name, num_worlds]

    return get


def random_states(spec, rng, shape):
    """(q, qd, qdd) within the position limits (continuous joints in [-pi, pi]), velocity and acceleration
    ranges."""
    lim = spec.limits
    lo = np.clip(lim.position_min, -np.pi, np.pi)
    hi = np.clip(lim.position_max, -np.pi, np.pi)
    q = rng.uniform(lo, hi, (*shape, lim.num_joints))
    qd = rng.uniform(lim.velocity_min, lim.velocity_max, (*shape, lim.num_joints))
    qdd = rng.uniform(lim.acceleration_min, lim.acceleration_max, (*shape, lim.num_joints))
    return q.astype(np.float32), qd.astype(np.float32), qdd.astype(np.float32)


def rotate(quat_xyzw, v):
    """Rotate vectors v (N, 3) by unit quaternions (N, 4) stored x, y, z, w (Newton's order)."""
    u, w = quat_xyzw[:, :3], quat_xyzw[:, 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


# ------------------------------------------------------------------------------------------------------------
# Inverse dynamics
@pytest.mark.parametrize("name", ["iiwa7", "armar6"])
def test_inverse_dynamics_matches_mujoco(models, name):
    """Our tau (W=2 worlds x S=6 samples at once) against mj_inverse (float64) on the very MuJoCo model that
    SolverMuJoCo builds from the same Newton model, and M(q) against mj_fullM. Measured: about 1e-7 of the
    largest torque (float32 rounding); asserted 1e-4."""
    model = models(name)
    spec = robots.load(name)
    dynamics = InverseDynamics(model)
    assert [label.split("/", 1)[1] for label in dynamics.template.dof_names] == list(spec.joint_names)
    q, qd, qdd = random_states(spec, np.random.default_rng(1), (2, 6))
    tau = dynamics.torques(q, qd, qdd)
    assert tau.shape == q.shape

    mj_model = newton.solvers.SolverMuJoCo(model, use_mujoco_cpu=True, disable_contacts=True).mj_model
    mj_dofs = [mj_model.joint(label.replace("/", "_")).dofadr[0] for label in dynamics.template.dof_names]
    assert mj_model.nv == spec.num_joints
    data = mujoco.MjData(mj_model)
    for w in range(q.shape[0]):
        for s in range(q.shape[1]):
            data.qpos[mj_dofs], data.qvel[mj_dofs], data.qacc[mj_dofs] = q[w, s], qd[w, s], qdd[w, s]
            mujoco.mj_inverse(mj_model, data)
            ref = data.qfrc_inverse[mj_dofs]
            assert np.abs(tau[w, s] - ref).max() <= 1e-4 * np.abs(ref).max(), (w, s, tau[w, s], ref)

    mass = dynamics.mass_matrix(q[0])
    for s in range(q.shape[1]):
        data.qpos[mj_dofs] = q[0, s]
        mujoco.mj_forward(mj_model, data)
        full = np.zeros((mj_model.nv, mj_model.nv))
        mujoco.mj_fullM(mj_model, data, full)
        ref = full[np.ix_(mj_dofs, mj_dofs)]
        assert np.abs(mass[s] - ref).max() <= 1e-4 * np.abs(ref).max()
        np.testing.assert_allclose(mass[s], mass[s].T, atol=1e-5 * np.abs(ref).max())


@pytest.mark.parametrize("name", ["iiwa7", "armar6"])
def test_inverse_dynamics_matches_newton(models, name):
    """Without joint damping our tau is what Newton's eval_inverse_dynamics_passive + _force compute (one State
    per evaluation there); with it, the difference is exactly the damping torque."""
    model = models(name)
    spec = robots.load(name)
    q, qd, qdd = random_states(spec, np.random.default_rng(2), (1, 3))
    ours = InverseDynamics(model, include_damping=False).torques(q, qd, qdd)[0]
    with_damping = InverseDynamics(model).torques(q, qd, qdd)[0]
    damping = model.joint_damping.numpy()

    state = model.state()
    n, m = model.articulation_count, model.max_dofs_per_articulation
    mass = wp.zeros((n, m, m), dtype=wp.float32, device="cpu")
    forces = [wp.zeros(model.joint_dof_count, dtype=wp.float32, device="cpu") for _ in range(3)]
    for s in range(q.shape[1]):
        state.joint_q.assign(q[0, s])
        state.joint_qd.assign(qd[0, s])
        newton.eval_fk(model, state.joint_q, state.joint_qd, state)
        newton.eval_inverse_dynamics_passive(model, state, mass_matrix=mass, gravity_force=forces[0],
                                             coriolis_force=forces[1])
        newton.eval_inverse_dynamics_force(model, state, mass_matrix=mass,
                                           joint_qdd=wp.array(qdd[0, s], dtype=wp.float32, device="cpu"),
                                           coriolis_force=forces[1], gravity_force=forces[0], joint_f=forces[2])
        ref = forces[2].numpy()
        assert np.abs(ours[s] - ref).max() <= 1e-4 * np.abs(ref).max()
        np.testing.assert_allclose(with_damping[s] - ours[s], damping * qd[0, s], atol=1e-4 * np.abs(ref).max())


def test_inverse_dynamics_shapes_and_kinds(models):
    """(W, S, J) and (W, J) inputs, NumPy and Warp, and that each (world, sample) is computed on its own."""
    model = models("iiwa7")
    dynamics = InverseDynamics(model)
    q, qd, qdd = random_states(robots.load("iiwa7"), np.random.default_rng(3), (3, 4))
    batch = dynamics.torques(q, qd, qdd)
    one = dynamics.torques(q[1, 2], qd[1, 2], qdd[1, 2])  # (J,) -> one world, one sample
    np.testing.assert_array_equal(one.reshape(-1), batch[1, 2])
    flat = dynamics.torques(q[:, 0], qd[:, 0], qdd[:, 0])  # (W, J)
    assert flat.shape == (3, 7)
    np.testing.assert_array_equal(flat, batch[:, 0])
    as_warp = dynamics.torques(*(wp.array(x, dtype=wp.float32, device="cpu") for x in (q, qd, qdd)))
    assert isinstance(as_warp, wp.array)
    np.testing.assert_array_equal(as_warp.numpy(), batch)
    with pytest.raises(ValueError, match="qd"):
        dynamics.torques(q, qd[:, :, :6], qdd)


def test_gravity_torques_by_hand(models):
    """qd = qdd = 0 gives the static gravity torque: zero for the iiwa pointing straight up (every centre of mass
    on the axes); with the arm horizontal (J2 = 90 deg) the shoulder holds sum m_i g x_i of the links beyond it,
    J4 and J6 the same for theirs, with x_i the horizontal distances from Newton's forward kinematics."""
    model = models("iiwa7")
    dynamics = InverseDynamics(model)
    up = dynamics.gravity_torques(np.zeros(7, dtype=np.float32))
    assert np.abs(up).max() < 1e-4

    q = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0], dtype=np.float32)
    tau = dynamics.gravity_torques(q)
    state = model.state()
    state.joint_q.assign(q)
    newton.eval_fk(model, state.joint_q, state.joint_qd, state)
    body_q = state.body_q.numpy()
    com_x = (body_q[:, :3] + rotate(body_q[:, 3:], model.body_com.numpy()))[:, 0]
    joint_x = body_q[1:, 0]  # body i + 1 is the child of joint i + 1, its frame origin on the joint axis
    mass = model.body_mass.numpy()
    for joint, sign in ((2, -1.0), (4, +1.0), (6, -1.0)):  # J2 and J6 about +y, J4 about -y
        beyond = np.arange(joint, model.body_count)  # bodies moved by the joint (body 0 is the base)
        moment = GRAVITY * np.sum(mass[beyond] * (com_x[beyond] - joint_x[joint - 1]))
        assert moment > 0
        np.testing.assert_allclose(tau[joint - 1], sign * moment, rtol=1e-5)
    assert abs(tau[1]) > 80.0  # about 9 kg m of arm beyond the shoulder
    np.testing.assert_allclose(tau[[0, 2, 4, 6]], 0.0, atol=1e-4)  # axes about z: no gravity torque


def test_rejects_a_floating_base():
    with pytest.raises(ValueError, match="fixed-base"):
        InverseDynamics(build_model("iiwa7", floating=True))


# ------------------------------------------------------------------------------------------------------------
# One chain: the Newton model the dynamics read against the scene's kinematic tree (read from the same URDFs)
@pytest.mark.filterwarnings("ignore:Inertia validation corrected")
@pytest.mark.parametrize("name", scenes.names())
def test_newton_template_and_tree_are_one_chain(name):
    """Every scene's Newton world template and kinematic tree: the same controlled DOFs in the same column order,
    the same JointType codes, the same world-frame axes and anchors (the human's columns are not in the Newton
    model: only the robots' part is compared). Building the scene's inverse dynamics runs the same check."""
    scene = scenes.make(name, num_worlds=2)
    model = scene.model
    template = world_template(model)
    assert template.num_dofs == scene.num_joints <= scene.tree.num_q
    codes = newton_joint_types()
    world0 = model.joint_type.numpy()[model.joint_world.numpy() == 0]
    assert sorted(template.joint_type.tolist()) == sorted(int(codes[int(k)]) for k in world0)
    assert set(template.joint_type.tolist()) <= {int(k) for k in JointType}
    check_same_chain(template, scene.tree, scene.limits.names)
    assert scene.inverse_dynamics.template.num_dofs == scene.num_joints


def altered(tree, **arrays):
    """A copy of the tree with some of its arrays replaced (the scene's own tree is shared and stays intact)."""
    return dataclasses.replace(tree, **{k: np.asarray(v).copy() for k, v in arrays.items()})


@pytest.mark.filterwarnings("ignore:Inertia validation corrected")
def test_an_altered_tree_is_rejected():
    """A flipped axis, a swapped joint type, two swapped columns or a misnamed joint: each is reported at the first
    mismatching joint, and the scene refuses to build its inverse dynamics on such a tree."""
    scene = scenes.make("armar6")
    template = world_template(scene.model)
    tree, names = scene.tree, scene.limits.names
    link_of = {int(c): i for i, c in enumerate(tree.q_column) if c >= 0}
    col = 3
    link = link_of[col]
    assert tree.joint_type[link] == JointType.REVOLUTE

    flipped = altered(tree, axis=tree.axis)
    flipped.axis[link] *= -1.0
    joint = re.escape(repr(names[col]))
    with pytest.raises(ValueError, match=f"at joint {joint} \\(column {col}\\): world-frame axes differ"):
        check_same_chain(template, flipped, names)

    swapped_type = altered(tree, joint_type=tree.joint_type)
    swapped_type.joint_type[link] = JointType.PRISMATIC
    with pytest.raises(ValueError, match=f"{joint}.*REVOLUTE in the Newton model, PRISMATIC"):
        check_same_chain(template, swapped_type, names)

    swapped_columns = altered(tree, q_column=tree.q_column)
    swapped_columns.q_column[[link_of[col], link_of[col + 1]]] = col + 1, col
    with pytest.raises(ValueError, match=f"{joint}.*axes differ"):
        check_same_chain(template, swapped_columns, names)

    misnamed = list(names)
    misnamed[col], misnamed[col + 1] = misnamed[col + 1], misnamed[col]
    with pytest.raises(ValueError, match=f"{re.escape(repr(misnamed[col]))}.*the Newton model's DOF {col} is"):
        check_same_chain(template, tree, misnamed)
    with pytest.raises(ValueError, match="17 DOFs, the scene 16 controlled joints"):
        check_same_chain(template, tree, names[:-1])

    scene.tree = flipped
    with pytest.raises(ValueError, match="world-frame axes differ"):
        scene.inverse_dynamics  # noqa: B018


# ------------------------------------------------------------------------------------------------------------
# Setpoint tracking
def setpoint_run(num_steps: int, num_worlds: int, seed: int, start=IIWA_START):
    """Setpoints of the kinematic shield for random actions: per step (q0, qd0, qdd0) and the (W, n, J)
    interpolation, for `num_worlds` worlds with their own actions."""
    spec = robots.load("iiwa7")
    shield = KinematicShield(spec.limits, DT)
    rng = np.random.default_rng(seed)
    q = np.tile(start, (num_worlds, 1)).astype(np.float32)
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    steps = []
    for _ in range(num_steps):
        action = rng.uniform(-1.0, 1.0, q.shape).astype(np.float32)
        nxt = shield.next_acceleration(action, q, qd, qdd)
        steps.append(((q, qd, qdd), shield.interpolate(q, qd, qdd, nxt, SUBSTEPS)))
        q, qd, qdd = shield.step(q, qd, qdd, nxt)
    return steps


def track(tracker, steps):
    (q0, qd0, qdd0), _ = steps[0]
    tracker.reset(q0, qd0, qdd0)
    out = []
    for _, setpoints in steps:
        res = tracker.step(*setpoints)
        out.append((res.q.copy(), res.qd.copy(), res.torque.copy()))
    return out


def at_substep_starts(start, setpoints):
    """The setpoints at t_{k-1} (k = 1..n) from the step's start and its interpolation (both per world)."""
    return tuple(np.concatenate([a[:, None], b[:, :-1]], axis=1) for a, b in zip(start, setpoints))


@pytest.fixture(scope="module")
def iiwa_tracking(models):
    model = models("iiwa7")
    tracker = SetpointTracker(model, dt=DT, substeps=SUBSTEPS)
    steps = setpoint_run(40, 1, seed=7)
    return tracker, steps, track(tracker, steps)


def test_tracking_error_and_velocities(iiwa_tracking):
    """Positions within a millidegree of the setpoints (measured about 0.1 millidegree: float32 rounding; the
    feedforward makes the setpoints an exact solution of the discrete dynamics); velocities are MuJoCo's
    semi-implicit Euler velocities, the secant velocities qd - h/2 qdd + h^2/6 j of each sub-step."""
    tracker, steps, out = iiwa_tracking
    assert tracker.substep_dt == pytest.approx(H)
    worst_q = worst_qd = 0.0
    for ((_, _, qdd0), (q_set, qd_set, qdd_set)), (q, qd, _) in zip(steps, out):
        jerk = np.diff(np.concatenate([qdd0[:, None], qdd_set], axis=1), axis=1) / H
        secant = qd_set - 0.5 * H * qdd_set + H * H / 6.0 * jerk
        worst_q = max(worst_q, np.abs(q - q_set).max())
        worst_qd = max(worst_qd, np.abs(qd - secant).max())
    assert np.degrees(worst_q) < 1e-3
    assert worst_qd < 1e-4


def test_tracking_torques_match_inverse_dynamics(iiwa_tracking):
    """Reported torques vs the inverse dynamics of the setpoints at the start of each sub-step.

    - Against the drive's own feedforward ID(q_a, V_a, A), computed here from the setpoints (V_a secant velocity,
      A central second difference): the PD part is tiny, measured < 0.01 N m; asserted 0.05 N m.
    - Against ID(q, qd, qdd) of the continuous setpoints: the sub-step differs by the velocity offset -h/2 qdd
      (Coriolis) and, in the first sub-step of a decision step, by A - qdd = h (j - j_before) / 6 where the
      jerk jumps (up to 2 (a_max - a_min) / dt): 0.4 rad/s^2 on J1, about 1 N m through the inertia of the arm.
      Measured up to 1 % of torque_max; asserted 2 %.
    """
    tracker, steps, out = iiwa_tracking
    dynamics = tracker.dynamics  # validated against MuJoCo above
    torque_max = robots.load("iiwa7").limits.torque_max
    jerk_before = np.zeros((1, 7))
    worst_ff = 0.0
    worst_ratio = np.zeros(7)
    for (start, setpoints), (_, _, torque) in zip(steps, out):
        q_a, qd_a, qdd_a = (x.astype(np.float64) for x in at_substep_starts(start, setpoints))
        jerk = (setpoints[2] - qdd_a) / H
        jerk_in = np.concatenate([jerk_before[:, None], jerk[:, :-1]], axis=1)
        v_a = qd_a - 0.5 * H * qdd_a + H * H / 6.0 * jerk_in
        acc = qdd_a + H / 6.0 * (jerk - jerk_in)
        jerk_before = jerk[:, -1]
        feedforward = dynamics.torques(q_a, v_a, acc)
        worst_ff = max(worst_ff, np.abs(torque - feedforward).max())
        continuous = dynamics.torques(q_a, qd_a, qdd_a)
        worst_ratio = np.maximum(worst_ratio, (np.abs(torque - continuous) / torque_max).max(axis=(0, 1)))
    assert worst_ff < 0.05
    assert worst_ratio.max() < 0.02, worst_ratio
    assert max(np.abs(t).max() for _, _, t in out) > 50.0  # the run does load the arm


def test_effort_limits_hold_and_are_what_acts(models):
    """Hold the arm horizontal with 30 % of the torque limits: the shoulder needs about 95 N m, gets 52.8, and
    the arm sinks. Reported torques stay within the limits, the shoulder's is at its limit, and they are the
    torques that act: M(q) (v_k - v_{k-1}) / h + C + g of the simulated states equals them."""
    model = models("iiwa7")
    limit = 0.3 * robots.load("iiwa7").limits.torque_max
    tracker = SetpointTracker(model, dt=DT, substeps=SUBSTEPS, effort_limit=limit)
    q0 = np.array([[0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0]], dtype=np.float32)
    hold = tuple(np.repeat(x[:, None], SUBSTEPS, axis=1) for x in (q0, np.zeros_like(q0), np.zeros_like(q0)))
    tracker.reset(q0)
    runs = [tracker.step(*hold) for _ in range(2)]
    q = np.concatenate([r.q for r in runs], axis=1)[0]
    qd = np.concatenate([r.qd for r in runs], axis=1)[0]
    torque = np.concatenate([r.torque for r in runs], axis=1)[0]
    assert np.all(np.isfinite(torque))
    assert np.all(np.abs(torque) <= limit * (1 + 1e-6))
    assert np.all(torque[:, 1] == pytest.approx(-limit[1], rel=1e-6))
    assert q[-1, 1] - q0[0, 1] > 0.05  # the arm sank
    acc = (qd[1:] - qd[:-1]) / H
    acting = tracker.dynamics.torques(q[:-1], qd[:-1], acc)
    np.testing.assert_allclose(acting, torque[1:], atol=0.01 * limit.max())


def test_armar6_tracking_with_joint_damping(models):
    """ARMAR-6 (17 joints, a prismatic torso, viscous joint damping 0.5 N m s/rad on joints whose wrist inertia is
    below 0.01 kg m^2, which MuJoCo's Euler step applies implicitly): within a millidegree (and 0.02 mm on the
    torso), and the reported torques act: M (v_k - v_{k-1}) / h + C + g + D v_k equals them."""
    spec = robots.load("armar6")
    tracker = SetpointTracker(models("armar6"), dt=DT, substeps=SUBSTEPS)
    shield = KinematicShield(spec.limits, DT)
    rng = np.random.default_rng(3)
    q = np.clip(np.zeros((1, 17)), shield.limits.position_min + 0.3, shield.limits.position_max - 0.3)
    q, qd, qdd = q.astype(np.float32), np.zeros((1, 17), np.float32), np.zeros((1, 17), np.float32)
    tracker.reset(q)
    prismatic = np.array([t == "prismatic" for t in spec.limits.types])
    damping = tracker.dynamics.template.joint_damping[tracker.dynamics.template.joint_dof >= 0]
    for _ in range(8):
        nxt = shield.next_acceleration(rng.uniform(-1, 1, q.shape).astype(np.float32), q, qd, qdd)
        setpoints = shield.interpolate(q, qd, qdd, nxt, SUBSTEPS)
        res = tracker.step(*setpoints)
        err = np.abs(res.q - setpoints[0])[0]
        assert np.degrees(err[:, ~prismatic]).max() < 1e-3
        assert err[:, prismatic].max() < 2e-5
        acc = (res.qd[0, 1:] - res.qd[0, :-1]) / H
        acting = tracker.dynamics.torques(res.q[0, :-1], res.qd[0, :-1], acc) + damping * (acc * H)
        np.testing.assert_allclose(acting, res.torque[0, 1:], atol=0.02)
        q, qd, qdd = shield.step(q, qd, qdd, nxt)


def test_worlds_are_independent(models, iiwa_tracking):
    """W = 4 worlds with their own actions: each world's results are those of a W = 1 run on its inputs."""
    tracker4 = SetpointTracker(models("iiwa7", 4), dt=DT, substeps=SUBSTEPS)
    steps4 = setpoint_run(6, 4, seed=11)
    out4 = track(tracker4, steps4)
    tracker1, _, _ = iiwa_tracking
    for w in (0, 3):
        steps1 = [(tuple(x[w:w + 1] for x in start), tuple(x[w:w + 1] for x in sp)) for start, sp in steps4]
        out1 = track(tracker1, steps1)
        for a, b in zip(out1, out4):
            for x1, x4 in zip(a, b):
                np.testing.assert_array_equal(x1[0], x4[w])
    np.testing.assert_array_equal(tracker4.stiffness, tracker1.stiffness)

    # Resetting one world leaves the others as they are.
    before = tracker4.state.joint_q.numpy().reshape(4, 7).copy()
    tracker4.reset(np.tile(IIWA_START, (4, 1)), worlds=[False, True, False, False])
    after = tracker4.state.joint_q.numpy().reshape(4, 7)
    np.testing.assert_array_equal(after[1], IIWA_START)
    np.testing.assert_array_equal(after[[0, 2, 3]], before[[0, 2, 3]])


def test_graph_matches_eager(models):
    model = models("iiwa7")
    steps = setpoint_run(3, 1, seed=5)
    eager = track(SetpointTracker(model, dt=DT, substeps=SUBSTEPS, use_graph=False), steps)
    graph_tracker = SetpointTracker(model, dt=DT, substeps=SUBSTEPS)
    graph = track(graph_tracker, steps)
    assert graph_tracker._graph is not None
    for a, b in zip(eager, graph):
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)


def test_odd_substeps(models):
    """An odd number of sub-steps (the state alternates between two buffers) and a coarse step: 5 per 0.1 s."""
    tracker = SetpointTracker(models("iiwa7"), dt=DT, substeps=5)
    shield = KinematicShield(robots.load("iiwa7").limits, DT)
    rng = np.random.default_rng(9)
    q, qd, qdd = IIWA_START[None].copy(), np.zeros((1, 7), np.float32), np.zeros((1, 7), np.float32)
    tracker.reset(q)
    for _ in range(10):
        nxt = shield.next_acceleration(rng.uniform(-1, 1, q.shape).astype(np.float32), q, qd, qdd)
        setpoints = shield.interpolate(q, qd, qdd, nxt, 5)
        res = tracker.step(*setpoints)
        assert np.degrees(np.abs(res.q - setpoints[0]).max()) < 1e-3
        np.testing.assert_array_equal(tracker.state.joint_q.numpy(), res.q[0, -1])
        q, qd, qdd = shield.step(q, qd, qdd, nxt)


def test_default_gains_and_bad_input(models):
    model = models("iiwa7")
    tracker = SetpointTracker(model, dt=DT, substeps=SUBSTEPS, use_graph=False)
    inertia = tracker.effective_inertia()
    omega = 0.2 / H  # TRACKING_OMEGA_H: 7.6 Hz at 240 sub-steps per second
    np.testing.assert_allclose(tracker.stiffness, inertia * omega**2)
    np.testing.assert_allclose(tracker.damping, 2 * inertia * omega)
    assert np.all(inertia > 0)
    with pytest.raises(ValueError, match="q_set"):
        tracker.step(np.zeros((1, SUBSTEPS + 1, 7)), np.zeros((1, SUBSTEPS + 1, 7)), np.zeros((1, SUBSTEPS + 1, 7)))
    with pytest.raises(ValueError, match="substeps"):
        SetpointTracker(model, substeps=0)
