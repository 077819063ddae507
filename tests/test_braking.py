"""The braking shield (thesis section 4.5): random agents never collide, yet without it they do."""

import numpy as np
import pytest
import warp as wp

import scenes
from benchmark import random_agent
from shields.braking import REASONS, BrakingShield, sampling_tolerance

SCENES = ("one_iiwa", "two_iiwas", "three_iiwas", "armar6")


@pytest.mark.parametrize("name", SCENES)
def test_random_agent_never_collides(name):
    """128 episodes of 8 s per scene; collisions judged on the setpoints at 20 points per decision step."""
    stats = random_agent.run(name, "braking", episodes=128, worlds=64, seed=1)
    tol = sampling_tolerance(scenes.make(name, fidelity="kinematic"))
    print(f"\n{name}: closest setpoint distance {stats.closest_distance * 100:.2f} cm (mean per episode "
          f"{stats.mean_closest_distance * 100:.2f} cm), adjustment rate {stats.adjustment_rate:.1%}; "
          f"sampling tolerance bound {tol * 100:.1f} cm")
    assert stats.any_collision_rate == 0.0
    assert stats.closest_distance >= 0.01 - tol
    assert stats.closest_distance >= 0.0
    assert 0.0 < stats.adjustment_rate < 0.5  # the shield did act, and not all the time


@pytest.mark.parametrize("name", SCENES)
def test_unshielded_random_agent_collides(name):
    stats = random_agent.run(name, "kinematic", episodes=32, worlds=32, seed=1)
    print(f"\n{name} without the braking shield: episodes with a collision {stats.any_collision_rate:.0%}")
    assert stats.any_collision_rate > 0.3


def test_torque_check_prevents_torque_violations():
    """Torque limits reduced by 40 % (Table 4.5): violations without the check, none with it."""
    without = random_agent.run("one_iiwa", "braking", episodes=32, worlds=32, seed=2, torque_scale=0.6)
    with_check = random_agent.run("one_iiwa", "braking", episodes=32, worlds=32, seed=2, torque_scale=0.6,
                                  torque_check=True)
    print(f"\ntau_max x 0.6: torque violations without the check {without.torque_violation_rate:.0%}, with it "
          f"{with_check.torque_violation_rate:.0%} (adjustment rate {with_check.adjustment_rate:.1%})")
    assert without.torque_violation_rate > 0.1
    assert with_check.torque_violation_rate == 0.0
    assert with_check.any_collision_rate == 0.0


def test_backup_is_the_checked_braking_trajectory():
    """After a safe candidate, braking from the new state follows exactly the trajectory that was checked."""
    scene = scenes.make("two_iiwas", num_worlds=8, fidelity="kinematic", seed=3)
    shield = BrakingShield(scene)
    q = scene.sample_poses()
    qd, qdd = wp.zeros_like(q), wp.zeros_like(q)
    shield.reset(q, qd, qdd)
    rng = np.random.default_rng(3)
    action = wp.array(rng.uniform(-1, 1, q.shape).astype(np.float32))
    decision = shield.filter((q, qd, qdd), action)
    adjusted = decision.adjusted
    checked = shield.last.q.numpy()  # (W, S, J) samples of the candidate + braking rollout
    safe = shield.last.safe.numpy().astype(bool)
    assert safe.any()
    np.testing.assert_array_equal(adjusted.numpy() == 0, safe)
    q, qd, qdd = shield.kinematic.step(q, qd, qdd, decision.qdd_next)
    checks = shield.checks_per_step
    for k in range(1, 4):  # brake from here on and compare with the checked samples
        a1 = shield.kinematic.braking_acceleration(q, qd, qdd)
        q, qd, qdd = shield.kinematic.step(q, qd, qdd, a1)
        np.testing.assert_allclose(q.numpy()[safe], checked[safe, (k + 1) * checks - 1], atol=1e-6)


def test_several_candidates_per_world_match_single_checks():
    scene = scenes.make("one_iiwa", num_worlds=4, fidelity="kinematic", seed=4)
    shield = BrakingShield(scene)
    q = scene.sample_poses()
    qd, qdd = wp.zeros_like(q), wp.zeros_like(q)
    rng = np.random.default_rng(4)
    cands = [shield.kinematic.next_acceleration(wp.array(rng.uniform(-1, 1, q.shape).astype(np.float32)), q, qd, qdd)
             for _ in range(3)]
    single = [shield.check(q, qd, qdd, c) for c in cands]
    single = [(r.safe.numpy().copy(), r.min_distance.numpy().copy()) for r in single]
    stacked = wp.array(np.stack([c.numpy() for c in cands], axis=1))  # (W, 3, J)
    batch = shield.check(q, qd, qdd, stacked)
    safe, dist = batch.safe.numpy().reshape(4, 3), batch.min_distance.numpy().reshape(4, 3)
    for c in range(3):
        np.testing.assert_array_equal(safe[:, c], single[c][0])
        np.testing.assert_allclose(dist[:, c], single[c][1], atol=1e-6)


def test_reasons_name_what_was_unsafe():
    scene = scenes.make("one_iiwa", num_worlds=2, fidelity="kinematic")
    shield = BrakingShield(scene, max_braking_time=0.1)  # no time to brake at all from a fast state
    q = scene.sample_poses()
    qd = wp.array(np.tile(0.9 * scene.limits.velocity_max, (2, 1)).astype(np.float32))
    roll = shield.check(q, qd, wp.zeros_like(q), wp.zeros_like(q))
    assert set(REASONS[r] for r in roll.reason.numpy()) <= {"timeout", "static", "self"}
    assert not roll.safe.numpy().any()


def test_bad_input_is_refused():
    scene = scenes.make("one_iiwa", num_worlds=2, fidelity="kinematic")
    with pytest.raises(ValueError, match="checks_per_step"):
        BrakingShield(scene, checks_per_step=0)
    with pytest.raises(ValueError, match="max_braking_time"):
        BrakingShield(scene, max_braking_time=0.05)
    shield = BrakingShield(scene)
    q = np.zeros((2, 7), np.float32)
    q[1, 1] = 1.6
    q[1, 3] = 1.9  # arm folded into the table
    with pytest.raises(ValueError, match="reset: world 1 cannot start: it starts in collision"):
        shield.reset(q)
    qd = np.zeros((2, 7), np.float32)
    qd[0, 0] = 0.3
    with pytest.raises(ValueError, match="reset: world 0 does not start at rest"):
        shield.reset(np.zeros((2, 7), np.float32), qd)
