import math

import numpy as np
import pytest

import robots
from robots.spec import JointLimits


def test_iiwa7_limits_from_toml():
    lim = robots.joint_limits("iiwa7")
    assert lim.num_joints == 7
    assert lim.names[0] == "iiwa_joint_1"
    # datasheet 2.9671 rad minus the 0.035 rad buffer of the reference configuration
    assert lim.position_max[0] == pytest.approx(2.9671 - 0.035)
    assert lim.position_min[6] == pytest.approx(-(3.0543 - 0.035))
    np.testing.assert_allclose(lim.velocity_max, [1.7104, 1.7104, 1.7453, 2.2689, 2.4435, 3.1416, 3.1416])
    np.testing.assert_allclose(lim.torque_max, [176, 176, 110, 110, 110, 40, 40])
    # the thesis' jerk rule min(2 a_max / dt, j_max)
    capped = lim.for_time_step(0.1)
    np.testing.assert_allclose(capped.jerk_max, np.minimum(2 * lim.acceleration_max / 0.1, lim.jerk_max))
    np.testing.assert_allclose(lim.for_time_step(1 / 240).jerk_max[0], min(2 * 15 * 240, 7500))


def test_unknown_robot_lists_known_ones():
    with pytest.raises(ValueError, match="iiwa7"):
        robots.joint_limits("nope")


def _good(**overrides):
    kwargs = dict(position=(np.array([-1.0, -2.0]), np.array([1.0, 2.0])), velocity=[1.0, 2.0],
                  acceleration=[10.0, 20.0], jerk=[100.0, 200.0], names=["a", "b"])
    kwargs.update(overrides)
    return JointLimits.from_arrays(**kwargs)


def test_from_arrays_symmetric_and_continuous():
    lim = _good()
    np.testing.assert_array_equal(lim.velocity_min, [-1.0, -2.0])
    assert not lim.continuous.any()
    free = JointLimits.from_arrays(velocity=[1.0], acceleration=[1.0], jerk=[1.0])
    assert free.types == ("continuous",) and free.continuous.all()
    assert free.position_max[0] == math.inf


@pytest.mark.parametrize("overrides, message", [
    (dict(position=(np.array([1.0, -2.0]), np.array([1.0, 2.0]))), r"joint 'a'.*position_min"),
    (dict(velocity=([-1.0, 0.5], [1.0, 2.0])), r"joint 'b'.*velocity_min must be negative"),
    (dict(acceleration=[10.0, -1.0]), r"joint 'b'.*acceleration_max must be positive"),
    (dict(jerk=[np.nan, 1.0]), r"joint 'a'.*jerk limits must be finite"),
    (dict(velocity=[1.0, 2.0, 3.0]), r"velocity: expected 2 values"),
    (dict(torque=[1.0, 0.0]), r"joint 'b'.*torque_max"),
    (dict(names=["a", "a"]), r"unique"),
    (dict(types=["revolute", "hinge"]), r"joint 'b'.*type 'hinge'"),
])
def test_invalid_limits_name_the_joint_and_field(overrides, message):
    with pytest.raises(ValueError, match=message):
        _good(**overrides)


def test_continuous_joint_must_not_have_position_limits():
    with pytest.raises(ValueError, match="continuous joint has no position limits"):
        _good(types=["continuous", "revolute"])
    with pytest.raises(ValueError, match="must be finite for a revolute joint"):
        _good(position=(np.array([-np.inf, -2.0]), np.array([1.0, 2.0])), types=["revolute", "revolute"])


def test_toml_errors(tmp_path):
    path = tmp_path / "limits.toml"
    path.write_text('[[joint]]\nname = "x"\nposition = [-1.0, 1.0]\nvelocity = 1.0\nacceleration = 2.0\n')
    with pytest.raises(ValueError, match="joint 'x' has no 'jerk'"):
        JointLimits.from_toml(path)
    path.write_text('[[joint]]\nname = "x"\ntype = "continuous"\nposition = [-1.0, 1.0]\nvelocity = 1.0\n'
                    'acceleration = 2.0\njerk = 3.0\n')
    with pytest.raises(ValueError, match="continuous and must not have a position range"):
        JointLimits.from_toml(path)
    path.write_text('[[joint]]\nname = "x"\ntype = "prismatic"\nposition = [-0.3, 0.0]\nvelocity = [-0.1, 0.15]\n'
                    'acceleration = 2.0\njerk = 3.0\n')
    lim = JointLimits.from_toml(path)
    assert lim.types == ("prismatic",) and lim.velocity_min[0] == -0.1


def test_scaled_select_concatenate():
    lim = _good(torque=[5.0, 6.0])
    brake = lim.scaled(acceleration=0.5, jerk=0.25, torque=0.6)
    np.testing.assert_allclose(brake.acceleration_max, [5.0, 10.0])
    np.testing.assert_allclose(brake.jerk_min, [-25.0, -50.0])
    np.testing.assert_allclose(brake.torque_max, [3.0, 3.6])
    with pytest.raises(ValueError, match="acceleration scale"):
        lim.scaled(acceleration=1.5)
    both = JointLimits.concatenate([lim, lim.select([1])], prefixes=["r0_", "r1_"])
    assert both.names == ("r0_a", "r0_b", "r1_b")
    np.testing.assert_allclose(both.velocity_max, [1.0, 2.0, 2.0])
