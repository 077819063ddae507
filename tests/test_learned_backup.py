"""The learned-backup shield (issue "contribution C, part 1"; thesis section 4.6): its background rollout equals
stepping the backup policy by hand world by world, N = 0 checks only the candidate step, deterministic forecasts
equal the obstacles' realised motion (and stochastic ones do not), and a rollout that collides hands over to the
backup policy."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from benchmark import registry
from benchmark.agents.backup import BackupPolicy
from benchmark.envs import EnvConfig, make_env
from benchmark.envs.forecast import make_forecast
from benchmark.training import TrainConfig, train


@pytest.fixture(scope="module")
def backup_file(tmp_path_factory):
    """A backup policy for the ball scene, briefly trained (its quality does not matter here)."""
    cfg = TrainConfig(env=EnvConfig(scene="ball", task="backup", shield="kinematic", num_worlds=16, seed=1,
                                    episode_seconds=2.0, judge_samples=3), steps_per_iteration=8, iterations=1)
    return train(cfg, tmp_path_factory.mktemp("backup") / "run").policy


def _env(policy, scene="ball", worlds=8, **options):
    return make_env(scene, shield="learned_backup", num_worlds=worlds, seed=4, episode_seconds=30.0,
                    shield_options={"policy": str(policy), **options})


def _state(env):
    s = env.state
    return s.q, s.qd, s.qdd


def test_rollout_equals_the_backup_policy_stepped_by_hand(backup_file):
    env = _env(backup_file, horizon=4)
    shield, rng = env.shield, np.random.default_rng(0)
    for _ in range(3):
        env.step(rng.uniform(-1, 1, (env.num_worlds, env.num_actions)).astype(np.float32))
    cfg = shield.config
    shield.forecast = make_forecast(env, cfg.horizon + 1, cfg.samples, True)
    action = wp.array(rng.uniform(-1, 1, (env.num_worlds, env.num_actions)).astype(np.float32), device=env.device)
    roll = shield.rollout(_state(env), action)
    poses = roll["poses"].numpy()
    # by hand, one world at a time: the candidate step, then the backup policy where the rollout stands
    policy = BackupPolicy(backup_file, env.scene)
    kin, f = shield.kinematic, shield.forecast
    obs = [f.observations.numpy()[i] for i in range(cfg.horizon + 1)]
    for w in (0, 3, 7):
        cur = tuple(wp.array(x.numpy()[w:w + 1], device=env.device) for x in _state(env))
        qdd_next = kin.next_acceleration(wp.array(action.numpy()[w:w + 1], device=env.device), *cur)
        for i in range(cfg.horizon + 1):
            if i:
                a = policy(*cur, wp.array(obs[i][w:w + 1], device=env.device))
                qdd_next = kin.next_acceleration(a, *cur)
            qs = kin.interpolate(*cur, qdd_next, cfg.samples)[0].numpy()[0]
            np.testing.assert_allclose(poses[w, i * cfg.samples:(i + 1) * cfg.samples], qs, rtol=0, atol=1e-6)
            cur = kin.step(*cur, qdd_next)


def test_horizon_zero_checks_only_the_candidate_step(backup_file):
    env = _env(backup_file, worlds=64, horizon=0, safety_distance=0.05)
    shield, rng = env.shield, np.random.default_rng(1)
    shield.forecast = make_forecast(env, 1, 3, True)
    action = wp.array(rng.uniform(-1, 1, (64, env.num_actions)).astype(np.float32), device=env.device)
    roll = shield.rollout(_state(env), action)
    q, qd, qdd = _state(env)
    qs = shield.kinematic.interpolate(q, qd, qdd, shield.kinematic.next_acceleration(action, q, qd, qdd), 3)[0]
    d = env.scene.distances(qs, moving=shield.forecast.capsules).distance.numpy()
    np.testing.assert_array_equal(roll["unsafe"].numpy(), (d.min(axis=(1, 2)) < 0.05).astype(np.int32))
    assert roll["poses"].shape[1] == 3


def _random_state(env, rng):
    """Fresh random setpoints within the limits, in motion (the mapping brakes where one cannot be braked)."""
    lim, W = env.scene.limits, env.num_worlds
    lo = np.where(np.isfinite(lim.position_min), lim.position_min, -np.pi)
    hi = np.where(np.isfinite(lim.position_max), lim.position_max, np.pi)
    x = [rng.uniform(lo, hi, (W, len(lo))), 0.3 * rng.uniform(lim.velocity_min, lim.velocity_max, (W, len(lo))),
         0.3 * rng.uniform(lim.acceleration_min, lim.acceleration_max, (W, len(lo)))]
    return tuple(wp.array(a.astype(np.float32), device=env.device) for a in x)


@pytest.mark.parametrize("horizon", [0, 1, 5])
@pytest.mark.parametrize("scene", ["space", "ball", "human"])
def test_the_fused_rollout_equals_the_loop(scene, horizon):
    """One launch for the N + 1 steps (rollout="fused") checks the same poses as the loop of batched launches with
    the network in Warp (inference="warp"; the fused rollout reads the same network out of the policy file), from
    fresh random states, for the committed backup policies (human: the obstacle observation is the human's
    joints)."""
    envs = {r: make_env(scene, shield="learned_backup", num_worlds=16, seed=5, episode_seconds=30.0,
                        shield_options={"horizon": horizon, "rollout": r, "inference": "warp"})
            for r in ("loop", "fused")}
    loop, fused = envs["loop"].shield, envs["fused"].shield
    rng = np.random.default_rng(10 + horizon)
    for rep in range(2):
        envs["loop"].step(rng.uniform(-1, 1, (16, envs["loop"].num_actions)).astype(np.float32))  # obstacles move
        forecast = make_forecast(envs["loop"], horizon + 1, 3, True, decision=rep)
        state = _random_state(envs["loop"], rng)
        action = rng.uniform(-1, 1, (16, envs["loop"].num_actions)).astype(np.float32)
        action[0, 0] = np.nan  # a NaN action brakes in both
        action = wp.array(action, device=envs["loop"].device)
        loop.forecast = fused.forecast = forecast
        a, b = loop.rollout(state, action), fused.rollout(state, action)
        assert b["poses"].shape == (16, (horizon + 1) * 3, envs["loop"].num_actions)
        np.testing.assert_allclose(b["poses"].numpy(), a["poses"].numpy(), rtol=0, atol=1e-5)
        np.testing.assert_array_equal(b["qdd_task"].numpy(), a["qdd_task"].numpy())
        np.testing.assert_array_equal(b["unsafe"].numpy(), a["unsafe"].numpy())
        np.testing.assert_allclose(b["closest"].numpy(), a["closest"].numpy(), rtol=0, atol=1e-5)
        assert np.isfinite(b["poses"].numpy()).all()


def test_a_fused_shield_steps_the_environment_as_the_loop_does():
    envs = [make_env("space", shield="learned_backup", num_worlds=16, seed=6, episode_seconds=30.0,
                     shield_options={"horizon": 5, "rollout": r, "inference": "warp", "safety_distance": 0.05})
            for r in ("loop", "fused")]
    rng = np.random.default_rng(4)
    for _ in range(4):
        action = rng.uniform(-1, 1, (16, envs[0].num_actions)).astype(np.float32)
        infos = [env.step(action)[4] for env in envs]
        np.testing.assert_array_equal(infos[1]["adjusted"].numpy(), infos[0]["adjusted"].numpy())
        np.testing.assert_allclose(envs[1].state.q.numpy(), envs[0].state.q.numpy(), rtol=0, atol=1e-6)


def test_the_fused_rollout_at_horizon_zero_checks_only_the_candidate_step():
    env = make_env("ball", shield="learned_backup", num_worlds=64, seed=4, episode_seconds=30.0,
                   shield_options={"horizon": 0, "rollout": "fused", "safety_distance": 0.05})
    shield, rng = env.shield, np.random.default_rng(2)
    shield.forecast = make_forecast(env, 1, 3, True)
    state = _random_state(env, rng)
    action = wp.array(rng.uniform(-1, 1, (64, env.num_actions)).astype(np.float32), device=env.device)
    roll = shield.rollout(state, action)
    qdd_next = shield.kinematic.next_acceleration(action, *state)
    qs = shield.kinematic.interpolate(*state, qdd_next, 3)[0]
    np.testing.assert_array_equal(roll["poses"].numpy(), qs.numpy())
    d = env.scene.distances(qs, moving=shield.forecast.capsules).distance.numpy()
    np.testing.assert_array_equal(roll["unsafe"].numpy(), (d.min(axis=(1, 2)) < 0.05).astype(np.int32))


def test_bad_rollout_options_are_clear_errors():
    from shields.learned_backup import LearnedBackupConfig, LearnedBackupShield

    for bad in ("unrolled", "", None, 1):
        with pytest.raises(ValueError, match="unknown rollout"):
            registry.shield_config("learned_backup", rollout=bad)
    env = make_env("space", shield="kinematic", num_worlds=2)
    with pytest.raises(ValueError, match="rollout='fused' needs a backup policy"):
        LearnedBackupShield(env.scene, env.dt, LearnedBackupConfig(rollout="fused"),
                            backup=lambda q, qd, qdd, obstacles, **_: q)  # a policy without its network's arrays


@pytest.mark.parametrize("scene", ["space", "ball"])
def test_deterministic_forecasts_are_the_realised_motion(scene):
    env = make_env(scene, shield="kinematic", num_worlds=32, seed=7, judge_samples=3, episode_seconds=30.0)
    steps, n = 6, 3
    sure = make_forecast(env, steps, n, True)
    guess = make_forecast(env, steps, n, False)
    ended = np.zeros(env.num_worlds, bool)
    differs = 0.0
    for i in range(steps):
        np.testing.assert_allclose(sure.observations.numpy()[i][~ended], env.scene.moving.observation().numpy()[~ended],
                                   atol=1e-6)
        _, _, term, trunc, info = env.step(np.zeros((env.num_worlds, env.num_actions), np.float32))
        ended |= term.numpy() == 1  # a collision resets that world's obstacles
        real = [x.numpy() for x in info["judged_moving"]]  # what the judge checked in this step
        for part, forecast in zip(real, sure.capsules):
            np.testing.assert_allclose(forecast.numpy()[:, i * n:(i + 1) * n][~ended], part[~ended], atol=1e-5)
        differs = max(differs, np.abs(guess.capsules[0].numpy()[:, i * n:(i + 1) * n] - real[0])[~ended].max())
    if scene == "space":
        assert differs < 1e-5  # no randomness: a sampled future is the future
    assert not np.allclose(sure.observations.numpy(), 0)


def test_unsafe_rollouts_hand_over_to_the_backup_policy(backup_file):
    env = _env(backup_file, worlds=64, horizon=2, safety_distance=10.0)  # every rollout is "unsafe"
    rng = np.random.default_rng(3)
    _, _, _, _, info = env.step(rng.uniform(-1, 1, (64, env.num_actions)).astype(np.float32))
    assert info["adjusted"].numpy().all()
    env = _env(backup_file, worlds=64, horizon=2, safety_distance=0.0)
    _, _, _, _, info = env.step(rng.uniform(-1, 1, (64, env.num_actions)).astype(np.float32))
    assert 0 <= info["adjusted"].numpy().mean() < 1


def test_bad_options_and_missing_policies_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="horizon must be an integer"):
        registry.shield_config("learned_backup", horizon=-1)
    with pytest.raises(ValueError, match="unknown forecast"):
        registry.shield_config("learned_backup", forecast="oracle")
    with pytest.raises(ValueError, match="no backup policy file"):
        make_env("ball", shield="learned_backup", num_worlds=2, shield_options={"policy": str(tmp_path / "x.pt")})


def test_a_stochastic_ball_forecast_keeps_the_flight_under_way_and_samples_the_next_throws():
    env = make_env("ball", shield="kinematic", num_worlds=32, seed=8, episode_seconds=30.0)
    sure, guess = make_forecast(env, 20, 3, True), make_forecast(env, 20, 3, False)
    a, b = sure.capsules[0].numpy(), guess.capsules[0].numpy()
    np.testing.assert_array_equal(a[:, :3], b[:, :3])  # the ball in the air flies on
    assert np.mean(np.abs(a[:, -3:] - b[:, -3:]).max(axis=(1, 2)) > 0.1) > 0.5  # 2 s on: other throws


def test_a_deterministic_human_forecast_is_where_the_trained_human_goes():
    env = make_env("human", shield="kinematic", num_worlds=16, seed=9, episode_seconds=30.0, judge_samples=3)
    steps, n = 8, 3
    sure, guess = make_forecast(env, steps, n, True), make_forecast(env, steps, n, False)
    ended = np.zeros(env.num_worlds, bool)
    for i in range(steps):
        np.testing.assert_allclose(sure.observations.numpy()[i][~ended],
                                   env.scene.moving.observation().numpy()[~ended], atol=1e-5)
        _, _, term, _, _ = env.step(np.zeros((env.num_worlds, env.num_actions), np.float32))
        ended |= term.numpy() == 1
        end_of_step = sure.human_q.numpy()[:, (i + 1) * n - 1]
        np.testing.assert_allclose(end_of_step[~ended], env.scene.moving.q.numpy()[~ended], atol=1e-5)
    assert env.human.policy == "trained"
    assert not np.allclose(sure.human_q.numpy(), guess.human_q.numpy())  # other targets, another future


def test_the_backup_study_counts_collisions_over_the_observed_time():
    from pathlib import Path

    from benchmark import backup_study

    policy = Path(__file__).resolve().parents[1] / "results" / "policies" / "space-backup-s0" / "policy.pt"
    # without a shield a random agent collides early: nearly every kept world ends with one
    w = backup_study.waiting_time("space", "random", shield="kinematic", worlds=16, seconds=20.0, safe_for=1.0,
                                  backup=policy)
    assert 0 < w.worlds <= 16 and 0 < w.collisions <= w.worlds
    assert w.seconds <= w.worlds * 20.0 + 1e-6 and w.time_to_collision == pytest.approx(w.seconds / w.collisions)
    # the committed backup policy behind nothing but the mapping collides far less often than the random agent
    b = backup_study.waiting_time("space", f"ppo:{policy}", task="backup", worlds=16, seconds=20.0, safe_for=1.0,
                                  backup=policy)
    assert b.collisions < w.collisions
    text = backup_study.markdown("4.8", [{"scene": "space", "forecast": "deterministic",
                                          "thesis": backup_study.THESIS_4_8[("space", "deterministic")],
                                          "thesis_4_9": backup_study.THESIS_4_9[("space", "deterministic")],
                                          "N=0": dict(vars(w), text=w.text())}])
    assert "space, deterministic" in text and f"{w.time_to_collision:.1f} s" in text
    key = ("space", "deterministic")
    row_4_8 = {"scene": "space", "forecast": "deterministic", "thesis": backup_study.THESIS_4_8[key],
               "thesis_4_9": backup_study.THESIS_4_9[key], "N=0": dict(vars(w), text=w.text())}
    last = backup_study.markdown("4.8", [row_4_8, row_4_8 | {"judge_samples": 1}]).splitlines()[-1]
    assert last.startswith("| space, deterministic, checked at t + 1 |")
    # Table 4.7: an experiment's row (a backup trained otherwise) follows its scene's row and says what it is
    wait = dict(vars(b), text=b.text())
    row = {"scene": "space", "thesis": backup_study.THESIS_4_7["space"], "free_random": 0.5, "free_trained": 0.9,
           "wait_random": dict(vars(w), text=w.text()), "wait_trained": wait}
    lines = backup_study.markdown("4.7", [row, row | {"variant": "trained otherwise", "policy": "space-x",
                                                      "free_trained": 0.8}]).splitlines()
    assert lines[-2].startswith("| space | ") and "/ 90 %" in lines[-2]
    assert lines[-1].startswith("| space: `space-x`, trained otherwise (not in the thesis) |") and "/ 80 %" in lines[-1]
    # rows judged as the thesis checks (once per decision) say so, after the scene's rows under our judge
    thesis_checks = row | {"judge_samples": 1, "free_random": 0.6}
    rows = backup_study._sorted([thesis_checks, row | {"variant": "x", "policy": "space-x"}, row])
    assert [r.get("judge_samples", 6) for r in rows] == [6, 6, 1]
    last = backup_study.markdown("4.7", rows).splitlines()[-1]
    assert last.startswith("| space, checked at t + 1 |") and "/ 60 %" in last


def test_the_collision_free_share_counts_each_worlds_first_episodes_not_the_first_to_end():
    """Table 4.7 A: every world contributes its first ceil(episodes / worlds) episodes, collided or not, counted by
    hand here in a twin environment (same seed: the same starts, throws and random actions); counting the first
    episodes to end instead would over-count the short, collided ones."""
    import numpy as np

    from benchmark import backup_study
    from benchmark.agents import make_policy
    from benchmark.envs import make_env

    worlds, per_world = 24, 2
    share = backup_study.collision_free_share("ball", "random", episodes=worlds * per_world, worlds=worlds, seed=4)
    twin = make_env("ball", task="backup", shield="kinematic", num_worlds=worlds, seed=4, episode_seconds=2.0,
                    judge_samples=6)
    policy = make_policy("random", twin, seed=5)
    twin.keep_finished = False
    outcomes = [[] for _ in range(worlds)]
    first_to_end = []
    obs = twin.observe()
    while min(len(o) for o in outcomes) < per_world:
        obs, _, _, _, info = twin.step(policy(obs))
        ended = info["episodes"]
        for k, w in enumerate(ended.world):
            outcomes[w].append(bool(ended.collided[k].any()))
            first_to_end.append(outcomes[w][-1])
    by_hand = np.mean([not c for o in outcomes for c in o[:per_world]])
    assert share == pytest.approx(by_hand)
    biased = 1 - np.mean(first_to_end[:worlds * per_world])
    assert 0 < by_hand < 1 and biased < by_hand  # the case shows the bias the per-world count removes


def test_one_check_per_decision_misses_what_the_dense_judge_sees_between_decisions():
    """Table 4.7 at the thesis' check rate (once per decision, at t + 1): the same episodes (seed, starts, throws and
    random actions alike) judged at 1 and at 6 checks per step; a world's first episode that is collision-free under
    6 checks is so under 1 (its check is the 6th of the 6), and the ball, 0.6 m per step, passes links between
    decisions: some collisions only the dense judge sees."""
    from benchmark import backup_study

    kw = {"episodes": 48, "worlds": 48, "seed": 2}
    sparse = backup_study.collision_free_share("ball", "random", judge_samples=1, **kw)
    dense = backup_study.collision_free_share("ball", "random", judge_samples=6, **kw)
    assert sparse > dense > 0


def test_the_backup_policy_file_is_part_of_a_result_identity(backup_file, tmp_path):
    import shutil

    other = tmp_path / "other.pt"
    shutil.copy(backup_file, other)

    def config(path):
        return EnvConfig(scene="ball", shield="learned_backup",
                         shield_config=registry.shield_config("learned_backup", policy=str(path)))

    identity = config(backup_file).identity()["shield_config"]
    assert identity["policy_sha1"] and config(other).identity()["shield_config"]["policy_sha1"] == \
        identity["policy_sha1"]
    other.write_bytes(other.read_bytes() + b"\0")  # another file: another identity
    assert config(other).identity()["shield_config"]["policy_sha1"] != identity["policy_sha1"]


def test_perf_learned_backup_measures_both_rollouts_in_one_run(tmp_path):
    import json

    from typer.testing import CliRunner

    from benchmark.cli import app

    out = tmp_path / "perf.json"
    result = CliRunner().invoke(app, ["perf", "learned-backup", "--scenes", "space", "--horizons", "1", "--worlds",
                                      "1", "--inference", "warp", "--rollout", "loop,fused", "--seconds", "0.01",
                                      "--out", str(out)])
    assert result.exit_code == 0, result.output
    rows = json.loads(out.read_text())["rows"]
    assert [r["rollout"] for r in rows] == ["loop", "fused"] and all(r["seconds_per_decision"] > 0 for r in rows)
    result = CliRunner().invoke(app, ["perf", "learned-backup", "--rollout", "unrolled"])
    assert result.exit_code == 2 and "--rollout" in result.output


def test_hits_by_link_accounts_for_every_collided_episode():
    """The diagnostic of where the ball hits: every episode that ended in a collision is counted once, as a hit on
    a named robot capsule or as a collision without the ball."""
    from benchmark.backup_study import hits_by_link

    r = hits_by_link("ball", "random", worlds=16, steps=25)
    collided = round(r["episodes"] * (1 - r["collision_free"]))
    assert r["episodes"] > 16 and collided > 0
    assert sum(r["moving_hits"].values()) + sum(r["other_collisions"].values()) == collided
    scene_capsules = set(make_env("ball", num_worlds=1).scene.capsules.names)
    assert r["moving_hits"] and set(r["moving_hits"]) <= scene_capsules


def test_the_tables_keep_the_scene_order_when_one_scene_is_evaluated_afresh(tmp_path):
    """`shieldbench thesis --table 4.7 --scene S` re-evaluates S's rows and keeps the others' stored ones; the table
    comes out in scene order (the scene's backup before its experiments) whatever order they were stored in."""
    import json

    from benchmark import backup_study

    stored = [{"scene": "human"}, {"scene": "ball", "variant": "x"}, {"scene": "space"}, {"scene": "ball"}]
    (tmp_path / "table_4_7.json").write_text(json.dumps(stored))
    rows = backup_study.evaluate("4.7", tmp_path, scenes=())  # nothing evaluated: the stored rows only
    assert rows == [{"scene": "space"}, {"scene": "ball"}, {"scene": "ball", "variant": "x"}, {"scene": "human"}]


def test_tables_4_7_and_4_8_keep_rows_measured_the_same_way(tmp_path, monkeypatch):
    """A rerun of Tables 4.7 / 4.8 measures only what changed: rows measured with the same settings and backup
    files are kept, an interrupted run loses no finished row, a changed backup file is measured again; the ball
    gets rows at both check rates (ours and the thesis')."""
    import json

    from benchmark import backup_study

    files = {name: tmp_path / f"{name}.pt" for name in ("ball-backup-s0", "ball-x")}
    for f in files.values():
        f.write_bytes(f.name.encode())
    monkeypatch.setattr(backup_study, "_backups", lambda scene: iter(
        [({}, files["ball-backup-s0"]), ({"variant": "x", "policy": "ball-x"}, files["ball-x"])]))
    monkeypatch.setattr(backup_study, "backup_policy", lambda scene: files["ball-backup-s0"])
    calls = []
    fail_after = [None]

    def waiting_time(scene, agent, **kw):
        if fail_after[0] is not None and len(calls) >= fail_after[0]:
            raise KeyboardInterrupt
        calls.append((agent, kw.get("backup"), kw["judge_samples"]))
        return backup_study.Waiting(worlds=1, collisions=1, seconds=float(len(calls)), without_moving=0)

    monkeypatch.setattr(backup_study, "waiting_time", waiting_time)
    monkeypatch.setattr(backup_study, "collision_free_share", lambda scene, agent, **kw: 0.5)
    first = backup_study.table_4_8(tmp_path, scenes=("ball",), horizons=(0, 1))
    # 2 checks x 2 backups x 2 forecasts, 2 horizons each
    assert len(first) == 8 and len(calls) == 16
    assert sorted({r["judge_samples"] for r in first}) == [1, 6]
    calls.clear()
    again = backup_study.table_4_8(tmp_path, scenes=("ball",), horizons=(0, 1))
    assert json.dumps(again) == json.dumps(first) and calls == []  # (tuples come back as lists)
    files["ball-x"].write_bytes(b"retrained")  # only the experiment's rows again
    backup_study.table_4_8(tmp_path, scenes=("ball",), horizons=(0, 1))
    assert len(calls) == 8 and {c[1] for c in calls} == {files["ball-x"]}
    # Table 4.7, interrupted after its first row: the rerun measures the rest only
    calls.clear()
    fail_after[0] = 2  # the random and the trained waits of the first row, then the experiment's fails
    with pytest.raises(KeyboardInterrupt):
        backup_study.table_4_7(tmp_path, scenes=("ball",))
    kept = json.loads((tmp_path / "table_4_7.json").read_text())
    assert len(kept) == 1 and kept[0]["judge_samples"] == 6
    fail_after[0] = None
    calls.clear()
    rows = backup_study.table_4_7(tmp_path, scenes=("ball",))
    assert [(r["judge_samples"], r.get("policy", "")) for r in backup_study._sorted(rows)] == \
        [(6, ""), (6, "ball-x"), (1, ""), (1, "ball-x")]
    assert len(calls) == 1 + 3  # ball-x at 6 checks (the random waits are stored), then all 3 waits at 1 check
