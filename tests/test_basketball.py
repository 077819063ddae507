"""The basketball task (thesis section 5.5, Table 5.2): ballistic flight and baskets against a float64 reference, the
hoop's circle, the task action kept from the shield (section 5.4), observation layout, seeds, wrappers."""

import numpy as np
import pytest
import warp as wp

from benchmark.envs import basketball, make_env
from benchmark.envs import basketball_reference as ref

SPEC = basketball.load_spec()
CENTRE = np.zeros(3)  # the iiwa's base in space, ball and human


def _task(worlds=64, seed=0, samples=24):
    import scenes

    scene = scenes.make("space", num_worlds=worlds, device="cpu", fidelity="kinematic", seed=seed)
    return basketball.BasketballTask(scene, 0.1, samples, seed=seed)


def _random_flights(rng, W, M, dt):
    """Hoops anywhere in their ranges; balls of random ages and velocities, a third of them thrown to pass
    exactly through the moving hoop's centre within this step, a sixth to miss it by 1.5 ring radii there."""
    radius = rng.uniform(*SPEC.circle_radius, W)
    height = rng.uniform(*SPEC.height, W)
    omega = rng.uniform(*SPEC.angular_speed, W) * rng.choice([-1, 1], W)
    angle = rng.uniform(-np.pi, np.pi, W)
    age = rng.uniform(0, 1.2, (W, M))
    v0 = rng.uniform(-4, 4, (W, M, 3))
    p0 = rng.uniform([-0.8, -0.8, 0.3], [0.8, 0.8, 1.3], (W, M, 3))
    kind = rng.integers(0, 6, (W, M))  # 0, 1: through the centre; 2: a miss by 1.5 r; else random
    cross = age + rng.uniform(0.05, 0.95, (W, M)) * dt
    hoop = ref.hoop_at(CENTRE, radius[:, None], height[:, None], angle[:, None] + omega[:, None] * (cross - age))
    # the constructed throws descend through the hoop's plane at age `cross` (vertical speed -u there)
    v0[..., 2] = np.where(kind <= 2, SPEC.gravity * cross - rng.uniform(0.5, 4, (W, M)), v0[..., 2])
    miss = rng.normal(size=(W, M, 2))
    miss = 1.5 * SPEC.ring_radius * miss / np.linalg.norm(miss, axis=-1, keepdims=True)
    through = hoop.copy()
    through[..., :2] += np.where((kind == 2)[..., None], miss, 0.0)
    # p0 such that the ball is at `through` at age `cross`
    aimed = through - v0 * cross[..., None]
    aimed[..., 2] += 0.5 * SPEC.gravity * cross ** 2
    p0 = np.where((kind <= 2)[..., None], aimed, p0)
    active = (rng.random((W, M)) < 0.9).astype(np.int32)
    closest = np.where(rng.random((W, M)) < 0.5, 1e9, rng.uniform(0.1, 3, (W, M)))
    return dict(p0=p0, v0=v0, age=age, active=active, closest=closest, radius=radius, height=height, omega=omega,
                angle=angle), kind


def test_flight_and_baskets_match_the_float64_reference():
    rng = np.random.default_rng(12)
    task = _task(worlds=64)
    W, M, dt, n = task.num_worlds, task.num_slots, task.dt, task.samples
    x, kind = _random_flights(rng, W, M, dt)
    f32 = lambda a, dtype=wp.float32: wp.array(np.asarray(a, np.float32), dtype=dtype)  # noqa: E731
    p0, v0 = f32(x["p0"], wp.vec3), f32(x["v0"], wp.vec3)
    age, closest = f32(x["age"]), f32(x["closest"])
    active = wp.array(x["active"], dtype=wp.int32)
    radius, height, omega, angle = (f32(x[k]) for k in ("radius", "height", "omega", "angle"))
    terminated = wp.zeros(W, dtype=wp.int32)
    reward, sums = wp.zeros(W, dtype=wp.float32), wp.zeros((W, 2), dtype=wp.float32)
    scored, baskets = wp.zeros(W, dtype=wp.int32), wp.zeros(W, dtype=wp.int32)
    wp.launch(basketball.flight_kernel, dim=W,
              inputs=[task.params, dt, n, p0, v0, age, active, closest, radius, height, omega, angle, terminated],
              outputs=[reward, sums, scored, baskets])
    # the reference from the float32 inputs the kernel saw
    inputs = {k: np.asarray(v, np.float32).astype(np.float64) for k, v in x.items()}
    want = ref.flight_step(SPEC, CENTRE, dt, n, **inputs)
    live = x["active"] == 1
    # the constructed throws: through the centre scored, 1.5 ring radii off not
    assert want["hit"][live & (kind <= 1)].all() and not want["hit"][live & (kind == 2)].any()
    assert want["hit"][live & (kind <= 1)].sum() > 300 and want["hit"].sum() < 1.1 * (live & (kind <= 1)).sum()
    np.testing.assert_array_equal(scored.numpy(), want["scored"])
    np.testing.assert_array_equal(baskets.numpy(), want["scored"])
    np.testing.assert_array_equal(active.numpy(), want["active"])
    np.testing.assert_allclose(sums.numpy()[:, 0], want["basket"], atol=1e-6)
    np.testing.assert_allclose(sums.numpy()[:, 1], want["aim"], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(reward.numpy(), want["basket"] + want["aim"], rtol=1e-5, atol=1e-5)
    still = want["active"] == 1
    np.testing.assert_allclose(age.numpy()[still], want["age"][still], atol=1e-6)
    np.testing.assert_allclose(closest.numpy()[still], want["closest"][still], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(angle.numpy(), want["angle"], atol=1e-5)


def test_a_basket_in_a_terminating_step_is_rewarded_but_not_counted():
    rng = np.random.default_rng(3)
    task = _task(worlds=8)
    x, kind = _random_flights(rng, 8, task.num_slots, task.dt)
    x["active"][:] = (kind <= 1).astype(np.int32)  # every live ball scores
    f32 = lambda a, dtype=wp.float32: wp.array(np.asarray(a, np.float32), dtype=dtype)  # noqa: E731
    args = [f32(x["p0"], wp.vec3), f32(x["v0"], wp.vec3), f32(x["age"]), wp.array(x["active"], dtype=wp.int32),
            f32(x["closest"])] + [f32(x[k]) for k in ("radius", "height", "omega", "angle")]
    terminated = wp.array(np.arange(8) % 2, dtype=wp.int32)
    reward, sums = wp.zeros(8, dtype=wp.float32), wp.zeros((8, 2), dtype=wp.float32)
    scored, baskets = wp.zeros(8, dtype=wp.int32), wp.zeros(8, dtype=wp.int32)
    wp.launch(basketball.flight_kernel, dim=8, inputs=[task.params, task.dt, task.samples, *args, terminated],
              outputs=[reward, sums, scored, baskets])
    s = scored.numpy()
    assert (s == (kind <= 1).sum(axis=1)).all() and s.sum() > 0
    np.testing.assert_array_equal(baskets.numpy(), np.where(np.arange(8) % 2, 0, s))
    np.testing.assert_allclose(sums.numpy()[:, 0], s * SPEC.basket_reward)


def _no_throw_steps(env, steps):
    """Small random joint actions, NaN task actions (no ball leaves the tube, so the hoop is never re-drawn); the
    observations and which worlds never ended."""
    rng = np.random.default_rng(5)
    centres, alive = [], np.ones(env.num_worlds, bool)
    for _ in range(steps):
        a = rng.uniform(-0.2, 0.2, (env.num_worlds, env.num_actions)).astype(np.float32)
        a[:, env.num_joints:] = np.nan
        obs, _, term, trunc, _ = env.step(a)
        alive &= (term.numpy() | trunc.numpy()) == 0
        centres.append(obs.numpy()[:, -4:].copy())
    return np.array(centres), alive


def test_the_hoop_moves_on_a_horizontal_circle_at_its_drawn_radius_height_and_angular_velocity():
    env = make_env("space", task="basketball", shield="kinematic", num_worlds=32, seed=2, episode_seconds=100.0)
    t = env.task_state
    radius, height, omega = t.radius.numpy(), t.height.numpy(), t.omega.numpy()
    assert ((radius >= SPEC.circle_radius[0]) & (radius <= SPEC.circle_radius[1])).all()
    assert ((height >= SPEC.height[0]) & (height <= SPEC.height[1])).all()
    assert ((np.abs(omega) >= SPEC.angular_speed[0]) & (np.abs(omega) <= SPEC.angular_speed[1])).all()
    assert (omega > 0).any() and (omega < 0).any()
    start = t.hoop_centres()
    obs, alive = _no_throw_steps(env, 12)  # (steps, W, 4): centre, omega
    assert alive.sum() >= 16
    obs = obs[:, alive]
    radius, height, omega, start = radius[alive], height[alive], omega[alive], start[alive]
    np.testing.assert_allclose(obs[..., 3], np.broadcast_to(omega, obs.shape[:2]))
    np.testing.assert_allclose(obs[..., 2], np.broadcast_to(height, obs.shape[:2]), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(obs[..., :2], axis=-1), np.broadcast_to(radius, obs.shape[:2]),
                               rtol=1e-5)
    phase0 = np.arctan2(start[:, 1], start[:, 0])
    phase = np.arctan2(obs[..., 1], obs[..., 0])
    expected = phase0 + omega * env.dt * np.arange(1, 13)[:, None]
    np.testing.assert_allclose(np.angle(np.exp(1j * (phase - expected))), 0.0, atol=1e-4)
    assert t.active.numpy().sum() == 0  # nothing thrown


class _Spy:
    """Wraps a shield and records what its filter sees."""

    def __init__(self, shield):
        object.__setattr__(self, "inner", shield)
        object.__setattr__(self, "seen", [])

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def __setattr__(self, name, value):  # e.g. the learned backup's forecast, set by the env before each filter
        setattr(self.inner, name, value)

    def filter(self, state, action):
        self.seen.append(np.array(action.numpy() if hasattr(action, "numpy") else action))
        return self.inner.filter(state, action)


@pytest.mark.parametrize("shield", ["braking", "kinematic", "learned_backup"])
def test_the_shield_sees_only_the_joint_actions_and_the_task_action_sets_the_exit_speed(shield):
    env = make_env("space", task="basketball", shield=shield, num_worlds=6, seed=1, episode_seconds=100.0)
    J = env.num_joints
    assert (env.num_actions, env.num_task_actions) == (J + 1, 1)
    env.shield = _Spy(env.shield)
    rng = np.random.default_rng(0)
    a = rng.uniform(-1, 1, (6, J + 1)).astype(np.float32)
    a[:, J] = [-1.0, -0.5, 0.0, 0.5, 1.0, 3.0]  # beyond 1: clamped
    env.step(a)
    seen = env.shield.seen[0]
    assert seen.shape == (6, J)
    np.testing.assert_array_equal(seen, a[:, :J])
    t = env.task_state
    s = env.state
    slot = (t.next_slot.numpy() - 1) % t.num_slots
    v0 = t.v0.numpy()[np.arange(6), slot].astype(np.float64)
    p0 = t.p0.numpy()[np.arange(6), slot].astype(np.float64)
    assert t.active.numpy().sum(axis=1).tolist() == [1] * 6
    point, axis, velocity = ref.tube(env.scene, SPEC, s.q.numpy(), s.qd.numpy())
    speed = SPEC.exit_speed[0] + 0.5 * (np.clip(a[:, J], -1, 1) + 1) * (SPEC.exit_speed[1] - SPEC.exit_speed[0])
    np.testing.assert_allclose(p0, point, atol=1e-5)
    np.testing.assert_allclose(v0, speed[:, None] * axis + velocity, atol=2e-3)
    # a different task action changes nothing the shield decides: same executed joint motion
    env2 = make_env("space", task="basketball", shield=shield, num_worlds=6, seed=1, episode_seconds=100.0)
    b = a.copy()
    b[:, J] = -a[:, J]
    env2.step(b)
    np.testing.assert_array_equal(env2.state.q.numpy(), s.q.numpy())


@pytest.mark.parametrize("scene", ["space", "ball", "human"])
def test_observation_layout(scene):
    env = make_env(scene, task="basketball", shield="kinematic", num_worlds=2, seed=0)
    layout = env.observation_layout
    assert layout["blocks"][-2:] == [("hoop", 3), ("hoop_angular_velocity", 1)]
    J = env.num_joints
    assert sum(size for _, size in layout["blocks"]) == env.observation_size == \
        3 * J + env.scene.moving.observation_size + 4
    obs = env.observe().numpy()
    np.testing.assert_allclose(obs[:, -4:-1], env.task_state.hoop_centres())
    np.testing.assert_allclose(obs[:, -1], env.task_state.omega.numpy())
    assert env.reward_terms == ("basket", "aim")


def test_other_tasks_keep_one_action_per_joint():
    for task in ("reach", "velocity"):
        env = make_env("one_iiwa", task=task, shield="kinematic", num_worlds=1)
        assert env.num_actions == env.num_joints == 7 and env.num_task_actions == 0
    env = make_env("space", task="backup", shield="kinematic", num_worlds=1)
    assert env.num_actions == env.num_joints == 7


def test_same_seed_same_results():
    def run(seed):
        env = make_env("ball", task="basketball", shield="kinematic", num_worlds=8, seed=seed, episode_seconds=2.0)
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(25):
            obs, r, term, _, _ = env.step(rng.uniform(-1, 1, (8, env.num_actions)).astype(np.float32))
            out.append(np.concatenate([obs.numpy().ravel(), r.numpy(), term.numpy()]))
        return np.array(out), [(e.world, e.seconds, e.baskets_per_second, e.reward_terms["aim"]) for e in env.finished]

    a, ea = run(4)
    b, eb = run(4)
    np.testing.assert_array_equal(a, b)
    assert ea == eb and len(ea) > 0
    c, _ = run(5)
    assert not np.array_equal(a, c)


def test_scores_count_as_baskets_per_second_and_wrappers_take_the_task_action():
    from benchmark.envs.parallel import SceneParallelEnv
    from benchmark.envs.rsl import RslVecEnv

    env = make_env("space", task="basketball", shield="kinematic", num_worlds=4, seed=0, episode_seconds=0.5)
    env.task_state.baskets.assign(np.array([0, 1, 2, 5], np.int32))  # as if scored
    for _ in range(5):
        _, _, _, _, info = env.step(np.zeros((4, 8), np.float32))
    e = info["episodes"]
    np.testing.assert_allclose(e.baskets_per_second, e.targets_per_second)
    assert e[0].baskets_per_second == e.baskets_per_second[0]

    par = SceneParallelEnv("space", task="basketball", shield="kinematic", seed=0)
    obs, _ = par.reset()
    assert par.action_space("iiwa_0").shape == (8,) and obs["iiwa_0"].shape == (par._env.observation_size,)
    out = par.step({"iiwa_0": np.full(8, 0.3, np.float32)})
    assert np.isfinite(out[1]["iiwa_0"])
    assert par._env.task_state.active.numpy().sum() == 1

    import torch

    venv = RslVecEnv(make_env("space", task="basketball", shield="kinematic", num_worlds=3, seed=0))
    assert venv.num_actions == 8
    _, rewards, dones, _ = venv.step(torch.zeros((3, 8)))
    assert rewards.shape == (3,) and dones.shape == (3,)


def test_bad_configurations_are_refused():
    with pytest.raises(ValueError, match="penalty"):
        make_env("space", task="basketball", shield="penalty_soft", num_worlds=1)
    with pytest.raises(ValueError, match="one robot"):
        make_env("two_iiwas", task="basketball", shield="kinematic", num_worlds=1)
    with pytest.raises(ValueError, match="bookkeeping"):
        make_env("one_iiwa", task="basketball", shield="kinematic", num_worlds=1, bookkeeping="device")
    with pytest.raises(ValueError, match="landing_height"):
        basketball.BasketballSpec(**{**SPEC.__dict__, "landing_height": 5.0})


def test_the_drawn_hoop_and_balls_are_where_the_task_has_them():
    """What `shieldbench play --task basketball` draws: the ring around the hoop's centre, the balls in the air."""
    env = make_env("space", task="basketball", shield="kinematic", num_worlds=2, seed=0, episode_seconds=100.0)
    env.step(np.zeros((2, env.num_actions), np.float32))  # one ball leaves the tube
    view = env.task_state.view(world=1)
    starts, ends, balls = view.at(0.0)
    centre = env.task_state.hoop_centres()[1]
    np.testing.assert_allclose(np.linalg.norm(starts - centre, axis=1), SPEC.ring_radius, rtol=1e-5)
    np.testing.assert_allclose(starts[1:], ends[:-1])
    assert balls.shape == (1, 3)
    np.testing.assert_allclose(balls[0], env.task_state.p0.numpy()[1, 0], atol=1e-6)
    _, _, later = view.at(0.05)
    np.testing.assert_allclose(later[0], ref.ball_at(view.p0[0], view.v0[0], 0.05, SPEC.gravity), atol=1e-9)


def test_a_leaderboard_row_reports_baskets_as_its_targets_per_second():
    from benchmark import runner

    cfg = runner.RunConfig.make("space", "kinematic", "random", episodes=4, worlds=4, task="basketball",
                                episode_seconds=1.0)
    row = runner.run_row(cfg, seed=0)
    assert row["task"] == "basketball" and row["episodes"] == 4
    assert row["targets_per_second"] >= 0 and np.isfinite(row["targets_per_second"])


def _table_5_2_row(policy, shield, options, baskets, collisions, input_files="-"):
    return {"scene": "space", "policy": policy, "shield": shield, "options": options, "seconds": 100.0,
            "baskets": baskets, "collisions": collisions, "adjustment_rate": 0.1, "wall_s": 5.0,
            "baskets_per_second": baskets / 100.0, "input_files": input_files,
            "time_until_collision": 100.0 / collisions if collisions else float("inf")}


def test_table_5_2_puts_a_trained_agent_beside_the_random_one_of_its_shield():
    row = _table_5_2_row
    from benchmark.envs.basketball_study import markdown_table_5_2

    text = markdown_table_5_2([row("random", "risk", {"variant": "A"}, 2, 4),
                               row("ppo:agent.pt", "risk", {"variant": "A"}, 30, 0),
                               row("random", "learned_backup", {}, 1, 1)])
    risk = next(line for line in text.splitlines() if line.startswith("| space | risk"))
    assert "0.007 / 0.020 | 831.5 s / 25.0 s (4 collisions)" in risk
    assert "1.84 / 0.300 | > 20 000 s / > 100 s (0 collisions)" in risk and "agent.pt" in risk
    backup = next(line for line in text.splitlines() if line.startswith("| space | learned_backup"))
    assert "not trained yet" in backup


def test_table_5_2_rows_name_their_files_and_a_retrained_agents_row_is_left_out(tmp_path):
    """A measured row records the files it was measured with (the trained policy, the backup, the risk network);
    once the agent's file holds other bytes its row leaves the table with a line saying so; a row of the old
    format (no input_files) is marked as unrecorded."""
    from benchmark import runner
    from benchmark.envs.basketball_study import input_files, markdown_table_5_2
    from benchmark.envs.config import EnvConfig

    agent = tmp_path / "agent.pt"
    agent.write_bytes(b"first")
    files = input_files(EnvConfig(scene="space", task="basketball", shield="risk"), f"ppo:{agent}")
    recorded = runner.parse_input_files(files)
    assert set(recorded) == {"policy", "backup", "network"} and recorded["policy"][0] == str(agent)
    trained = _table_5_2_row(f"ppo:{agent}", "risk", {"variant": "A"}, 30, 0, input_files=files)
    text = markdown_table_5_2([_table_5_2_row("random", "risk", {"variant": "A"}, 2, 4), trained])
    assert "1.84 / 0.300" in text and "Left out" not in text and "unrecorded" not in text
    agent.write_bytes(b"trained anew")
    text = markdown_table_5_2([_table_5_2_row("random", "risk", {"variant": "A"}, 2, 4), trained])
    line = next(line for line in text.splitlines() if line.startswith("| space | risk"))
    assert "not trained yet" in line and "0.300" not in line
    assert f"Left out 1 rows measured with files that have changed since (space risk {agent}" in text
    old = {k: v for k, v in trained.items() if k != "input_files"}
    line = next(x for x in markdown_table_5_2([old]).splitlines() if x.startswith("| space | risk"))
    assert "agent.pt (files unrecorded)" in line


def test_a_measured_table_5_2_row_names_the_files_it_was_measured_with():
    """measure() (Table 5.2's rows): the simulated seconds of all worlds, a share of decisions adjusted, and the
    learned backup it ran behind recorded by path and digest (a random agent has no policy file to record)."""
    from benchmark import runner
    from benchmark.agents.ppo import file_digest
    from benchmark.envs.basketball_study import measure

    figures = measure("space", policy="random", shield="learned_backup", worlds=2, seconds=1.0)
    assert figures.seconds == pytest.approx(2 * 1.0) and 0.0 <= figures.adjustment_rate <= 1.0
    recorded = runner.parse_input_files(figures.input_files)
    assert set(recorded) == {"backup"}
    path, digest = recorded["backup"]
    assert path.endswith("space-backup-s0/policy.pt") and digest == file_digest(path)
