"""The robots package: descriptions load in Newton, match their limits, and their geometry is right."""

from __future__ import annotations

import functools
import hashlib
import math
import os
import re
import warnings

import newton
import numpy as np
import pytest
import trimesh
import warp as wp
from scipy.optimize import minimize_scalar
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

import robots
from robots import third_party
from robots import urdf as urdf_io

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

DOF = {"iiwa7": 7, "armar6": 17, "armar6_front": 17, "human": 8}
TIPS = {"iiwa7": 1, "armar6": 2, "armar6_front": 2, "human": 2}


@functools.lru_cache(maxsize=None)
def spec(name):
    return robots.load(name)


@functools.lru_cache(maxsize=None)
def imported(name):
    """Newton's builder and CPU model for the robot's URDF, with the importer's default options."""
    builder = newton.ModelBuilder()
    builder.add_urdf(str(spec(name).description_path))
    with warnings.catch_warnings():  # armar's own inertias: Newton corrects two of them, as it should
        warnings.filterwarnings("ignore", message="Inertia validation corrected")
        return builder, builder.finalize(device="cpu")


def short(label: str) -> str:
    return label.rsplit("/", 1)[-1]


def link_frames(name, q_by_joint=None):
    """Link name -> (position, rotation matrix) in the base frame, from newton.eval_fk at the given angles."""
    _, model = imported(name)
    q = np.zeros(model.joint_coord_count, dtype=np.float32)
    starts = model.joint_q_start.numpy()
    labels = [short(label) for label in model.joint_label]
    for joint, value in (q_by_joint or {}).items():
        q[starts[labels.index(joint)]] = value
    state = model.state()
    newton.eval_fk(model, wp.array(q, dtype=wp.float32, device="cpu"), model.joint_qd, state)
    return {short(label): (bq[:3].astype(np.float64), Rotation.from_quat(bq[3:]).as_matrix())
            for label, bq in zip(model.body_label, state.body_q.numpy())}


def to_world(frames, link, points):
    pos, rot = frames[link]
    return np.atleast_2d(points) @ rot.T + pos


def tip_positions(name, q_by_joint=None):
    s, frames = spec(name), link_frames(name, q_by_joint)
    return np.vstack([to_world(frames, link, offset) for link, offset in zip(s.tip_links, s.tip_offsets)])


def capsule_gap(frames, a, b):
    """Distance between the surfaces of capsules a and b at the given link frames (negative: they overlap)."""
    a0, a1 = to_world(frames, a.link, [a.p0, a.p1])
    pos, rot = frames[b.link]

    def distance(s):  # from the point at s on segment a to segment b: convex in s, so the minimum is global
        return float(b.segment_distance(((a0 + s * (a1 - a0)) - pos) @ rot)[0])

    closest = minimize_scalar(distance, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-10})
    return min(closest.fun, distance(0.0), distance(1.0)) - a.radius - b.radius


# --------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", robots.ROBOT_NAMES)
def test_load_gives_a_complete_spec(name):
    s = spec(name)
    assert s.name == name
    assert s.description_path.is_file() and s.description_path.suffix == ".urdf"
    assert len(s.joint_names) == s.limits.num_joints == DOF[name]
    assert s.joint_names == s.limits.names
    assert len(s.tip_links) == len(s.tip_offsets) == TIPS[name]
    assert all(len(offset) == 3 for offset in s.tip_offsets)
    links = urdf_io.read_links(s.description_path)
    assert s.base_link in links and set(s.tip_links) <= set(links)
    assert s.base_link not in {j.child for j in urdf_io.read_joints(s.description_path)}
    for link in s.collision_links:
        assert link in links and 1 <= len(s.capsules_of(link)) <= 2
    assert s.licence


@pytest.mark.parametrize("name", robots.ROBOT_NAMES)
def test_newton_dofs_are_the_controlled_joints_in_order(name):
    builder, model = imported(name)
    assert builder.joint_dof_count == len(spec(name).joint_names) == DOF[name]
    movable = [short(label) for label, kind in zip(model.joint_label, model.joint_type.numpy())
               if kind != int(newton.JointType.FIXED)]
    assert tuple(movable) == spec(name).joint_names


def test_armar6_imports_with_the_documented_counts():
    builder, _ = imported("armar6")
    assert (builder.body_count, builder.joint_dof_count, builder.shape_count) == (26, 17, 50)


@pytest.mark.parametrize("name", robots.ROBOT_NAMES)
def test_urdf_limits_match_limits_toml(name):
    s = spec(name)
    with (robots.ROBOTS_DIR / name / "limits.toml").open("rb") as f:
        table = {j["name"]: j for j in tomllib.load(f)["joint"]}
    joints = {j.name: j for j in urdf_io.read_joints(s.description_path)}
    for joint_name in s.joint_names:
        j, t = joints[joint_name], table[joint_name]
        assert j.type == t["type"], joint_name
        if j.type == "continuous":
            assert "position" not in t
        else:
            assert (j.lower, j.upper) == tuple(t["position"]), joint_name
        assert j.velocity == t["velocity"], joint_name
        assert j.effort == t["torque"], joint_name
    _, model = imported(name)
    assert np.allclose(model.joint_effort_limit.numpy(), s.limits.torque_max)


def test_iiwa7_limits_keep_the_position_buffer():
    s = spec("iiwa7")
    joint_1 = urdf_io.read_joints(s.description_path)[0]
    assert s.limits.position_max[0] == pytest.approx(joint_1.upper - 0.035)


# --------------------------------------------------------------------------------------------------------------
def test_iiwa7_zero_angles_points_straight_up_at_the_datasheet_heights():
    frames = link_frames("iiwa7")
    heights = {"iiwa_link_0": 0.0, "iiwa_link_1": 0.15, "iiwa_link_2": 0.34, "iiwa_link_4": 0.74,
               "iiwa_link_6": 1.14}
    for link, z in heights.items():
        assert np.allclose(frames[link][0], [0.0, 0.0, z], atol=1e-6), link
    assert np.allclose(tip_positions("iiwa7"), [[0.0, 0.0, 1.266]], atol=1e-6)


@pytest.mark.parametrize("q, tip", [
    ({"iiwa_joint_2": math.pi / 2}, [0.926, 0.0, 0.34]),  # J2 about +y tips the arm towards +x
    ({"iiwa_joint_4": math.pi / 2}, [-0.526, 0.0, 0.74]),  # J4 about -y bends towards -x
    ({"iiwa_joint_6": math.pi / 2}, [0.126, 0.0, 1.14]),  # J6 about +y
    ({"iiwa_joint_1": math.pi / 2, "iiwa_joint_2": math.pi / 2}, [0.0, 0.926, 0.34]),  # J1 about +z
    ({"iiwa_joint_3": math.pi / 2, "iiwa_joint_4": math.pi / 2}, [0.0, -0.526, 0.74]),  # J3 about +z
])
def test_iiwa7_joint_axes(q, tip):
    assert np.allclose(tip_positions("iiwa7", q), [tip], atol=1e-5)


def test_iiwa7_capsules_have_link_radii():
    s = spec("iiwa7")
    assert s.collision_links == tuple(f"iiwa_link_{k}" for k in range(8))
    for c in s.capsules:
        assert 0.05 <= c.radius <= 0.10, c


def test_iiwa7_consecutive_capsules_overlap_at_any_angles():
    s = spec("iiwa7")
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(s.limits.position_min, s.limits.position_max)
        frames = link_frames("iiwa7", dict(zip(s.joint_names, q)))
        for k in range(7):
            gap = min(capsule_gap(frames, a, b) for a in s.capsules_of(f"iiwa_link_{k}")
                      for b in s.capsules_of(f"iiwa_link_{k + 1}"))
            assert gap < -0.05, (k, q)  # overlapping by several centimetres, not barely touching


@pytest.mark.parametrize("name", ["iiwa7", "human"])
def test_spec_capsules_are_the_shapes_newton_builds(name):
    _, model = imported(name)
    built = []
    for kind, body, tf, scale in zip(model.shape_type.numpy(), model.shape_body.numpy(),
                                     model.shape_transform.numpy(), model.shape_scale.numpy()):
        assert kind == int(newton.GeoType.CAPSULE)
        axis = Rotation.from_quat(tf[3:]).as_matrix()[:, 2]
        radius, half = float(scale[0]), float(scale[1])
        built.append((short(model.body_label[body]), tf[:3] - half * axis, tf[:3] + half * axis, radius))
    capsules = spec(name).capsules
    assert len(built) == len(capsules)
    for link, p0, p1, radius in built:
        matches = [c for c in spec(name).capsules_of(link) if c.radius == pytest.approx(radius)
                   and np.allclose(p0, c.p0, atol=1e-6) and np.allclose(p1, c.p1, atol=1e-6)]
        assert len(matches) == 1, (link, p0, p1, radius)


# --------------------------------------------------------------------------------------------------------------
def test_human_stands_on_the_floor_with_arms_hanging():
    s = spec("human")
    frames = link_frames("human")
    lowest = min(to_world(frames, c.link, [c.p0, c.p1])[:, 2].min() - c.radius for c in s.capsules)
    highest = max(to_world(frames, c.link, [c.p0, c.p1])[:, 2].max() + c.radius for c in s.capsules)
    assert lowest == pytest.approx(0.0, abs=1e-6)  # the base frame is on the floor, at the feet
    assert 1.6 < highest < 1.9
    assert np.allclose(tip_positions("human"), [[0.0, 0.21, 0.77], [0.0, -0.21, 0.77]], atol=1e-6)
    shoulder_gap = np.linalg.norm(frames["left_upper_arm"][0] - frames["right_upper_arm"][0])
    assert shoulder_gap == pytest.approx(0.42)
    # The hanging arms touch neither the torso nor the legs.
    for side in ("left", "right"):
        for arm in (f"{side}_upper_arm", f"{side}_forearm"):
            for body in ("legs", "torso"):
                gap = min(capsule_gap(frames, a, b) for a in s.capsules_of(arm) for b in s.capsules_of(body))
                assert gap > 0.0, (arm, body)


@pytest.mark.parametrize("q, left_tip", [
    ({"left_shoulder_flexion": math.pi / 2}, [0.65, 0.21, 1.42]),  # flexion raises the arm forward (+x)
    ({"left_elbow_flexion": math.pi / 2}, [0.35, 0.21, 1.12]),  # elbow flexion brings the forearm forward
    ({"left_elbow_flexion": math.pi / 2, "left_shoulder_rotation": math.pi / 2}, [0.0, -0.14, 1.12]),  # internal
    ({"left_shoulder_adduction": -math.pi / 2}, [0.0, 0.86, 1.42]),  # negative adduction = abduction, outwards
])
def test_human_left_arm_moves_in_the_anatomical_directions(q, left_tip):
    assert np.allclose(tip_positions("human", q)[0], left_tip, atol=1e-5)


def test_human_arms_are_mirror_images():
    s = spec("human")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(s.limits.position_min[:4], s.limits.position_max[:4])
        sides = {f"{side}_{short_name.split('_', 1)[1]}": value
                 for side in ("left", "right") for short_name, value in zip(s.joint_names[:4], q)}
        left, right = tip_positions("human", sides)
        assert np.allclose(right, left * [1.0, -1.0, 1.0], atol=1e-5)


# --------------------------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def armar6_mesh_vertices():
    """Link -> vertices of its collision meshes in the link frame, read with trimesh."""
    vertices = {}
    for mesh in urdf_io.read_collision_meshes(spec("armar6").description_path):
        v = np.asarray(trimesh.load(mesh.filename, force="mesh").vertices) * np.asarray(mesh.scale)
        v = v @ mesh.origin[:3, :3].T + mesh.origin[:3, 3]
        vertices[mesh.link] = np.vstack([vertices[mesh.link], v]) if mesh.link in vertices else v
    return vertices


def test_armar6_capsules_enclose_every_collision_mesh_vertex():
    s = spec("armar6")
    vertices = armar6_mesh_vertices()
    assert set(s.collision_links) == set(vertices) and len(vertices) == 25
    for link, v in vertices.items():
        inside = np.min([c.signed_distance(v) for c in s.capsules_of(link)], axis=0)
        assert inside.max() <= 0.0, (link, inside.max())
        # ...and fit them closely: the mesh reaches the surface, and the capsules are not much larger than it.
        assert inside.max() > -1e-3, link
        assert sum(c.volume for c in s.capsules_of(link)) < 4.0 * ConvexHull(v).volume, link


def test_armar6_tips_are_the_ends_of_the_hands():
    s = spec("armar6")
    vertices = armar6_mesh_vertices()
    joints = {j.child: j for j in urdf_io.read_joints(s.description_path)}
    for link, offset in zip(s.tip_links, s.tip_offsets):
        origin = joints[link].origin
        wrist = -origin[:3, :3].T @ origin[:3, 3]
        tip = np.asarray(offset)
        direction = (tip - wrist) / np.linalg.norm(tip - wrist)
        # The hand ends where the tip is (within 2 mm: the tip lies on the hand capsule's axis, which is tilted a
        # little from the wrist-tip line), and the tip is inside the hand's capsules.
        assert ((vertices[link] - wrist) @ direction).max() == pytest.approx((tip - wrist) @ direction, abs=2e-3)
        assert min(c.signed_distance(tip)[0] for c in s.capsules_of(link)) < 0.0
    assert s.tip_links == ("hand_fixed_r0", "hand_fixed_r1")


def test_armar6_zero_angles_hands_hang_at_both_sides():
    tips = tip_positions("armar6")
    assert tips[0, 1] > 0.5 and tips[1, 1] < -0.5  # r0 on the +y side, r1 on the -y side
    assert np.all((tips[:, 2] > 0.2) & (tips[:, 2] < 0.6))


# --------------------------------------------------------------------------------------------------------------
def test_unknown_robot_name_lists_the_valid_ones():
    with pytest.raises(ValueError) as err:
        robots.load("ur5")
    for name in robots.ROBOT_NAMES:
        assert name in str(err.value)


def _tree_digest(folder):
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and "__pycache__" not in p.parts}


def test_armar6_sanitised_copy_goes_to_the_cache_only(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv(third_party.CACHE_ENV, str(cache))
    package = third_party.package_dir("armar")
    before = _tree_digest(package / "description" / "urdf")
    original = (package / "description" / "urdf" / "armar6.urdf").read_text()
    assert original.count('rpy="1.5707963, 1.3089969 1.5707963"') == 2  # the known defect is still there

    path = robots.load("armar6").description_path
    assert path == cache / "armar6" / "armar6.urdf" and path.is_file()
    assert _tree_digest(package / "description" / "urdf") == before
    text = path.read_text()
    assert not re.search(r'(rpy|xyz)="[^"]*,', text)
    assert len(urdf_io.read_joints(path)) == 25  # every origin parses as numbers
    assert 'rpy="1.5707963 1.3089969 1.5707963"' in text and "package://" not in text
    for mesh in urdf_io.read_collision_meshes(path):
        assert mesh.filename.startswith(str(package)) and os.path.isfile(mesh.filename)

    # A second load reuses the file; a damaged copy is replaced.
    mtime = path.stat().st_mtime_ns
    assert robots.load("armar6").description_path == path and path.stat().st_mtime_ns == mtime
    path.write_text("<robot/>")
    robots.load("armar6")
    assert path.read_text() == text


def test_sanitiser_rewrites_numbers_and_mesh_paths(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "a.stl").write_text("")
    text = '<origin rpy="1.5, 2 3" xyz="0,0, 1"/><mesh filename="meshes/a.stl" scale="1, 1 1"/>'
    out = third_party.sanitise_urdf_text(text, tmp_path)
    assert out == (f'<origin rpy="1.5 2 3" xyz="0 0 1"/><mesh filename="{tmp_path / "meshes" / "a.stl"}" '
                   'scale="1 1 1"/>')
    with pytest.raises(ValueError, match="does not exist"):
        third_party.sanitise_urdf_text('<mesh filename="missing.stl"/>', tmp_path)
