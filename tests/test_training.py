"""Training (issue "training"): PPO learns through `benchmark.training.train`, a resumed run takes exactly the
steps of an uninterrupted one, exported policies round-trip and refuse other observation layouts, and every
committed policy under results/policies/ loads and runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from benchmark.agents import make_policy
from benchmark.envs import EnvConfig, make_env
from benchmark.training import TrainConfig, policy_file, train

REPO = Path(__file__).resolve().parents[1]


def _reach(worlds=16, **fields):
    return TrainConfig(env=EnvConfig(scene="one_iiwa", shield="kinematic", num_worlds=worlds, seed=5,
                                     episode_seconds=1.0), steps_per_iteration=8, save_every=1, **fields)


def test_reward_rises_on_a_fixed_seed(tmp_path):
    cfg = TrainConfig(env=EnvConfig(scene="one_iiwa", task="velocity", shield="kinematic", num_worlds=64, seed=0,
                                    episode_seconds=5.0), iterations=14, save_every=7)
    result = train(cfg, tmp_path / "run")
    curve = [r["mean_reward"] for r in json.loads((tmp_path / "run" / "progress.json").read_text())]
    print(f"\nmean step reward per iteration: {np.round(curve, 3)}")
    assert len(curve) == 14 and result.env_steps == 14 * 24 * 64
    assert np.mean(curve[-3:]) > np.mean(curve[:3]) + 0.05


def _final_weights(run: Path) -> dict:
    ckpt = sorted((run / "checkpoints").glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))[-1]
    return torch.load(ckpt, weights_only=False)["actor_state_dict"]


def test_resume_takes_the_same_next_iteration(tmp_path):
    train(_reach(iterations=3), tmp_path / "straight")
    train(_reach(iterations=2), tmp_path / "interrupted")
    train(_reach(iterations=3), tmp_path / "interrupted", resume=True)
    a, b = _final_weights(tmp_path / "straight"), _final_weights(tmp_path / "interrupted")
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0, msg=k)
    # the records of the resumed run continue the first part's
    records = json.loads((tmp_path / "interrupted" / "progress.json").read_text())
    assert [r["iteration"] for r in records] == [0, 1, 2]
    # and a run that changed its options is not resumed into
    with pytest.raises(ValueError, match="another entropy_coef"):
        train(_reach(iterations=4, entropy_coef=0.1), tmp_path / "interrupted", resume=True)
    with pytest.raises(ValueError, match="already holds a training run"):
        train(_reach(iterations=3), tmp_path / "straight")


def test_max_std_bounds_the_action_noise_that_an_entropy_bonus_grows(tmp_path):
    # a large entropy bonus grows the noise past 0.82 in three iterations; bounded, it stays at or below it
    stds = {}
    for name, bound in (("free", None), ("bounded", 0.82)):
        train(_reach(iterations=3, entropy_coef=5.0, learning_rate=1e-2, max_std=bound), tmp_path / name)
        records = json.loads((tmp_path / name / "progress.json").read_text())
        stds[name] = [r["action_std"] for r in records]
    print(f"\naction std per iteration: {stds}")
    assert stds["free"][-1] > 0.82 and stds["free"][-1] > stds["free"][0]
    assert max(stds["bounded"]) <= 0.82 + 1e-6
    for bad in (0.0, -1.0, float("nan"), 0.5):  # 0.5: below the initial noise (0.8)
        with pytest.raises(ValueError, match="max_std"):
            _reach(max_std=bad)
    with pytest.raises(ValueError, match="min_std"):
        _reach(min_std=0.9)  # above the initial noise
    from benchmark.training.human import HumanTrainConfig  # the human's training shares TrainConfig.ppo

    with pytest.raises(ValueError, match="max_std"):
        HumanTrainConfig(max_std=0.5)
    # both bounds reach rsl-rl's distribution: a std parameter outside them acts as the bound
    from rsl_rl.modules.distribution import GaussianDistribution

    cfg = dict(_reach(min_std=0.25, max_std=1.0).ppo()["actor"]["distribution_cfg"])
    assert cfg.pop("class_name") == "GaussianDistribution"
    dist = GaussianDistribution(2, **cfg)
    with torch.no_grad():
        dist.std_param.copy_(torch.tensor([0.1, 3.0]))
    dist.update(torch.zeros(1, 2))
    torch.testing.assert_close(dist.std, torch.tensor([[0.25, 1.0]]))


def test_exported_policy_round_trip_and_layout_check(tmp_path):
    result = train(_reach(iterations=1), tmp_path / "run")
    module, meta = policy_file.load(result.policy)
    env = make_env(_reach().env)
    assert meta["observation_layout"] == json.loads(json.dumps(env.observation_layout))
    assert meta["env_steps"] == 8 * 16 and meta["provenance"]["seed"] == 5 and meta["dt"] == env.dt
    # the file's actor is the checkpoint's actor: same deterministic action on fresh observations
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    cfg = _reach().ppo()["actor"]
    obs = torch.randn(32, env.observation_size)
    td = TensorDict({"policy": obs}, batch_size=[32])
    actor = MLPModel(td, {"actor": ["policy"]}, "actor", env.num_actions, hidden_dims=cfg["hidden_dims"],
                     activation=cfg["activation"], obs_normalization=True,
                     distribution_cfg=cfg["distribution_cfg"])
    actor.load_state_dict(_final_weights(tmp_path / "run"))
    actor.eval()
    with torch.inference_mode():
        torch.testing.assert_close(module(obs), actor(td))
    # as an agent: actions in [-1, 1] for this environment, a clear error for another layout
    policy = make_policy(f"ppo:{result.policy}", env)
    action = policy(env.observe()).numpy()
    assert action.shape == (16, env.num_actions) and np.all(np.abs(action) <= 1)
    for other in (dict(scene="two_iiwas"), dict(scene="one_iiwa", task="velocity")):
        with pytest.raises(ValueError, match="observations do not match"):
            make_policy(f"ppo:{result.policy}", make_env(EnvConfig(shield="kinematic", **other)))
    (tmp_path / "junk.pt").write_bytes(b"not a policy")
    with pytest.raises(ValueError, match="not a TorchScript policy"):
        policy_file.load(tmp_path / "junk.pt")
    with pytest.raises(ValueError, match="no policy file"):
        make_policy(f"ppo:{tmp_path / 'missing.pt'}", env)


def test_init_from_starts_the_actor_from_a_policy_file_and_counts_on_from_its_env_steps(tmp_path):
    """--init-from: the exported actor (normaliser and MLP) lands in rsl-rl's actor unchanged (the same actions
    on fresh observations), the new run's env steps and wall-clock count on from the policy's, its provenance and
    published summary name the policy by SHA-1; another scene, other widths or another layout are refused."""
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    from benchmark import thesis
    from benchmark.agents.ppo import file_digest
    from benchmark.training.trainer import copy_actor

    first = train(_reach(iterations=2, entropy_coef=0.5), tmp_path / "first")
    module, meta = policy_file.load(first.policy)
    cfg = _reach(iterations=2, init_from=str(first.policy))
    env = make_env(cfg.env)
    actor_cfg = cfg.ppo()["actor"]
    obs = torch.randn(64, env.observation_size) * 3
    td = TensorDict({"policy": obs}, batch_size=[64])
    actor = MLPModel(td, {"actor": ["policy"]}, "actor", env.num_actions, hidden_dims=actor_cfg["hidden_dims"],
                     activation=actor_cfg["activation"], obs_normalization=True,
                     distribution_cfg=actor_cfg["distribution_cfg"])
    actor.eval()
    with torch.inference_mode():
        assert not torch.allclose(module(obs), actor(td))  # a fresh actor acts otherwise
    copy_actor(actor, module, "--init-from")
    with torch.inference_mode():
        torch.testing.assert_close(module(obs), actor(td), rtol=0, atol=0)
    # the run: on from the first run's 2 x 8 x 16 env steps and its wall-clock, the policy named in its provenance
    second = train(cfg, tmp_path / "second")
    records = json.loads((tmp_path / "second" / "progress.json").read_text())
    assert [r["env_steps"] for r in records] == [3 * 128, 4 * 128] and second.env_steps == 4 * 128
    assert records[0]["wall_clock_s"] > meta["wall_clock_s"]
    # the rate is this process's: its 128 env steps per iteration over its own time, not over the history's
    for r, done in zip(records, (1, 2)):
        own = r["wall_clock_s"] - meta["wall_clock_s"]
        assert r["steps_per_second"] == pytest.approx(done * 128 / own, rel=0.01)
    _, second_meta = policy_file.load(second.policy)
    started = second_meta["provenance"]["init_from"]
    assert started["sha1"] == file_digest(first.policy) and started["env_steps"] == 2 * 128
    assert second_meta["env_steps"] == 4 * 128 and second_meta["iterations"] == 2
    summary = json.loads((thesis.publish(tmp_path / "second", root=tmp_path / "policies", name="second").parent
                          / "summary.json").read_text())
    assert summary["env_steps"] == 4 * 128 and summary["init_from"]["sha1"] == started["sha1"]
    # refused before a run folder exists: another scene, other widths, a file that is no policy
    for bad, match in ((dict(env=EnvConfig(scene="two_iiwas", shield="kinematic", num_worlds=16, seed=5)),
                        "trained on scene 'one_iiwa', but the environment has 'two_iiwas'"),
                       (dict(hidden=(64, 64)), "hidden widths")):
        with pytest.raises(ValueError, match=match):
            train(TrainConfig(**(dict(env=cfg.env, init_from=cfg.init_from, iterations=1) | bad)),
                  tmp_path / "refused")
        assert not (tmp_path / "refused").exists()
    with pytest.raises(ValueError, match="no such file"):
        train(_reach(iterations=1, init_from=str(tmp_path / "missing.pt")), tmp_path / "refused")
    # another task on the same scene (velocity: other observations) is refused by name
    velocity = TrainConfig(env=EnvConfig(scene="one_iiwa", task="velocity", shield="kinematic", num_worlds=16),
                           init_from=str(first.policy))
    with pytest.raises(ValueError, match="task"):
        train(velocity, tmp_path / "refused")
    # the same scene, task and targets with other observations (the relative backup observation) are refused too
    relative = TrainConfig(env=EnvConfig(scene="ball", task="backup", shield="kinematic", num_worlds=2,
                                         episode_seconds=0.5, judge_samples=1, backup_observation="relative"),
                           init_from=str(REPO / "results/policies/ball-backup-s0/policy.pt"), iterations=1)
    with pytest.raises(ValueError, match="observation blocks"):
        train(relative, tmp_path / "refused")
    assert not (tmp_path / "refused").exists()


# the robots' policies (the trained human's own, human-reach-*, drives the human: tests/test_human_reach.py)
COMMITTED = sorted(p for p in (REPO / "results" / "policies").glob("*/policy.pt")
                   if not p.parent.name.startswith("human-reach-"))


@pytest.mark.parametrize("path", COMMITTED, ids=[p.parent.name for p in COMMITTED])
def test_every_committed_policy_loads_and_runs(path):
    _, meta = policy_file.load(path)
    for key in ("iterations", "env_steps", "wall_clock_s", "provenance", "train"):
        assert key in meta, key
    env_fields = dict(meta["env"])
    env_fields.pop("shield_config")
    # evaluated as every evaluation is: host bookkeeping (a training's device books keep no episode records)
    env = make_env(EnvConfig(**(env_fields | {"num_worlds": 2, "device": "cpu", "episode_seconds": 0.5,
                                              "bookkeeping": "host"})))
    policy = make_policy(f"ppo:{path}", env)
    obs = env.observe()
    while len(env.finished) < 2:
        obs, *_ = env.step(policy(obs))
    assert all(np.isfinite(e.reward) for e in env.finished)


def test_publish_copies_a_run_and_the_table_names_what_is_missing(tmp_path):
    from benchmark import thesis

    result = train(_reach(iterations=1), tmp_path / "run")
    path = thesis.publish(tmp_path / "run", root=tmp_path / "policies")
    assert path == tmp_path / "policies" / "one_iiwa-single-kinematic-s5" / "policy.pt"
    summary = json.loads((path.parent / "summary.json").read_text())
    assert summary["env_steps"] == result.env_steps and summary["seed"] == 5 and summary["device"] == "cpu"
    assert not (path.parent / "checkpoints").exists() and "command" not in summary
    # the learning curve travels gzipped, the same records (and the same bytes for the same curve)
    from benchmark.training.trainer import read_curve

    assert not (path.parent / "progress.json").exists()
    assert read_curve(path.parent) == read_curve(tmp_path / "run") and len(read_curve(path.parent)) == 1
    curve = (path.parent / "progress.json.gz").read_bytes()
    again = thesis.publish(tmp_path / "run", root=tmp_path / "policies", name="named", command="python -m x")
    assert json.loads((again.parent / "summary.json").read_text())["command"] == "python -m x"
    assert (again.parent / "progress.json.gz").read_bytes() == curve
    text = thesis.markdown("4.3", [{"row": row, "ours": None} for row in thesis.TABLE_4_3])
    assert text.count("not trained yet") == 11 and "| one iiwa, single target | 1.11 / not trained yet" in text


def test_ablation_tables_evaluate_committed_agents_and_name_what_is_missing(tmp_path):
    """Tables 4.4 and 4.5: rows whose agent is not trained say which training they need; the others run through
    the runner with their shield and judge options (here: a missing policy folder, and a short random row)."""
    from benchmark import thesis

    missing = thesis.evaluate("4.4", tmp_path, root=tmp_path / "no_policies", episodes=4, worlds=4)
    assert [e["ours"] is None for e in missing] == [False] + [True] * 8  # random needs no policy
    text = thesis.markdown("4.4", missing)
    assert text.count("not trained yet") == 8 and "dynamic fidelity" in text
    # the tracking column: '-' on the setpoints and where nothing is trained, one cell in every row
    assert "| random agent, no collision avoidance | 0.01 / " in text and all(
        line.count("|") == 7 for line in text.splitlines() if line.startswith("| "))
    row = missing[0]["ours"]
    assert row["policy"] == "random" and row["episodes"] == 4 and row["shield"] == "kinematic"
    assert "| random agent, no collision avoidance | 0.01 / " in text
    # Table 4.5's row of ours has no thesis figures: dashes, not numbers, and the training it needs
    torque = thesis.markdown("4.5", thesis.evaluate("4.5", tmp_path, root=tmp_path / "no_policies"))
    assert ("| ours: one iiwa trained and evaluated with the torque check | - / - | - / - | - / - | not trained yet: "
            "an agent trained behind the torque check") in torque
    assert torque.count("not trained yet") == 6 and "| one iiwa: trained considering collisions, evaluated " \
        "with the torque check | 1.03 / - | 0.0 % / - | 0.0 % / - |" in torque


def test_torque_limit_scale_scales_the_judge_and_keeps_old_hashes():
    from benchmark.envs import EnvConfig, make_env

    base = EnvConfig(scene="one_iiwa")
    assert "torque_limit_scale" not in base.identity()  # rows stored before the field existed keep their hashes
    reduced = base.replace(torque_limit_scale=0.6, measure_torque=True)
    assert reduced.hash() != base.hash() and reduced.identity()["torque_limit_scale"] == 0.6
    env = make_env(reduced)
    np.testing.assert_allclose(env._tau_max.numpy(), 0.6 * env.scene.limits.torque_max, rtol=1e-6)
    for bad in (0.0, 1.5, float("nan"), True):
        with pytest.raises(ValueError, match="torque_limit_scale"):
            base.replace(torque_limit_scale=bad)


def test_table_3_1_publishes_by_frequency_and_the_mapping_never_violates(tmp_path):
    """A velocity agent is published under its decision frequency; Table 3.1's evaluation of an agent behind the
    mapping finds no limit exceeded in continuous time, one behind the static mapping with penalties does."""
    from benchmark import thesis, velocity_max

    cfg = TrainConfig(env=EnvConfig(scene="one_iiwa", task="velocity", shield="kinematic", num_worlds=8, seed=5,
                                    dt=0.05, episode_seconds=1.0, judge_samples=1), steps_per_iteration=8,
                      iterations=1)
    train(cfg, tmp_path / "run")
    path = thesis.publish(tmp_path / "run", root=tmp_path / "policies")
    assert path.parent.name == "one_iiwa-velocity-20hz-kinematic-s5"
    (tmp_path / "policies" / "one_iiwa-velocity-20hz-kinematic-s0").symlink_to(path.parent)  # the table's seed
    results = thesis.evaluate("3.1", tmp_path / "out", root=tmp_path / "policies", episodes=16)
    mine = {e["row"].name: e["ours"] for e in results}
    ours = mine.pop("one_iiwa-velocity-20hz-kinematic-s0")
    assert ours["trajectories"] == 16 and ours["violation_rate"] == 0.0 and ours["max_velocity"] <= 1 + 1e-6
    assert all(v is None for v in mine.values())
    assert "| 20 Hz, proposed mapping | 0.88 / " in thesis.markdown("3.1", results)
    unshielded = velocity_max.run_policy("random", 20, "penalty_hard", trajectories=16, seconds=2.0)
    assert unshielded.violation_rate > 0.5 and unshielded.max_velocity > 1.0
    with pytest.raises(ValueError, match="frequency"):
        velocity_max.run_policy("random", 0, "kinematic", trajectories=2)


def test_table_4_3_states_the_spread_over_seeds_and_dynamic_agents_have_their_own_name():
    from benchmark import thesis

    row = {"targets_per_second": 1.2}
    seeds = [(0, row, 5), (1, {"targets_per_second": 1.0}, 5), (2, {"targets_per_second": 1.4}, 5)]
    assert thesis._over_seeds({"seeds": seeds}) == (" (over 3 seeds at 5.00e+00 env steps each 1.20 ± 0.20: s0 1.20, "
                                                    "s1 1.00, s2 1.40)")
    assert thesis._over_seeds({"seeds": seeds[:1]}) == ""
    unequal = [(0, row, 7), *seeds[1:]]  # a budget that differs is stated, seed by seed
    assert " at 7.00e+00 / 5.00e+00 / 5.00e+00 env steps 1.20" in thesis._over_seeds({"seeds": unequal})
    # the row whose own agent trained longer compares the further seeds with seed 0 at their budget
    one = thesis.TABLE_4_3[0]
    assert one.more_seeds == (1, 2) and (thesis.POLICIES_DIR / one.seed_at_their_budget / "policy.pt").is_file()
    env = {"scene": "armar6", "task": "reach", "targets": "simultaneous", "shield": "braking", "seed": 0}
    assert thesis.policy_name(env | {"fidelity": "kinematic"}) == "armar6-simultaneous-braking-s0"
    assert thesis.policy_name(env | {"fidelity": "dynamic"}) == "armar6-simultaneous-braking-dynamic-s0"
    assert {r.agent for r in thesis.TABLE_4_4 if dict(r.env_options).get("fidelity") == "dynamic"} == {
        "armar6-simultaneous-kinematic-dynamic-s0", "armar6-simultaneous-kinematic-dynamic-bounded-s0",
        "armar6-simultaneous-braking-dynamic-s0", "armar6-simultaneous-braking-dynamic-torque-s0"}


def test_learning_curves_skip_iterations_in_which_no_episode_ended(tmp_path):
    """scripts/learning_curves.py: a record without the metric (no episode ended in that iteration: the first ones,
    and those after a resume that restarts the episodes) weighs nothing; the others are weighted by their episodes."""
    import subprocess
    import sys

    run = tmp_path / "run"
    run.mkdir()
    records = [{"iteration": 0, "env_steps": 1e6, "episodes_ended": 0},
               {"iteration": 1, "env_steps": 2e6, "episodes_ended": 3, "targets_per_second": 0.2},
               {"iteration": 2, "env_steps": 3e6, "episodes_ended": 0},
               {"iteration": 3, "env_steps": 4e6, "episodes_ended": 1, "targets_per_second": 0.6}]
    (run / "progress.json").write_text(json.dumps(records))
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, str(root / "scripts" / "learning_curves.py"), str(run), "--parts", "1"],
                         capture_output=True, text=True, cwd=root, check=True).stdout
    assert "0-3: 0.300" in out  # (3 x 0.2 + 1 x 0.6) / 4
    missing = subprocess.run([sys.executable, str(root / "scripts" / "learning_curves.py"), str(run), "--metric",
                              "collision"], capture_output=True, text=True, cwd=root)
    assert missing.returncode != 0 and "no metric 'collision'" in missing.stderr


def test_init_std_sets_the_starting_noise_within_its_bounds():
    """--init-std: the action noise a run starts with (an --init-from run's noise begins afresh at it), so that a
    fine-tuning run can start below the default's 0.8 under a lower --max-std; outside the bounds it is refused."""
    from benchmark.training.__main__ import build_parser, train_config

    def config(*words):
        return train_config(build_parser().parse_args(["--scene", "one_iiwa", "--out", "x", *words]))

    assert config().init_std == 0.8 and config("--init-std", "0.3", "--max-std", "0.5").init_std == 0.3
    assert config("--init-std", "0.3").ppo()["actor"]["distribution_cfg"]["init_std"] == 0.3
    with pytest.raises(ValueError, match="init_std"):
        config("--max-std", "0.5")  # the default 0.8 above the bound
    with pytest.raises(ValueError, match="init_std"):
        config("--init-std", "0.9", "--max-std", "0.5")


def test_lam_sets_gae_lambda_and_is_checked():
    """--lam: GAE's lambda (0.95 by default; the thesis' own agents trained with 1.0), passed to rsl-rl's PPO."""
    from benchmark.training.__main__ import build_parser, train_config

    def config(*words):
        return train_config(build_parser().parse_args(["--scene", "one_iiwa", "--out", "x", *words]))

    assert config().ppo()["algorithm"]["lam"] == 0.95
    assert config("--lam", "1.0").ppo()["algorithm"]["lam"] == 1.0
    for bad in ("1.5", "-0.1", "nan"):
        with pytest.raises(ValueError, match="lam"):
            config("--lam", bad)
    from benchmark.training.human import HumanTrainConfig  # the human's training shares the PPO layout

    assert HumanTrainConfig().ppo()["algorithm"]["lam"] == 0.95
    with pytest.raises(ValueError, match="lam"):
        HumanTrainConfig(lam=1.5)


def test_table_4_4_states_how_far_the_actual_robot_strays_from_its_setpoints():
    """The tracking column of Table 4.4 reads a result row's largest tracking deviation and saturation share on
    actual values, and says '-' on the setpoints (kinematic fidelity) or where the deviation was not measured."""
    from benchmark import thesis

    actual = {"fidelity": "dynamic", "tracking_deviation": 0.1914, "torque_saturation": 0.0452}
    assert thesis._tracking_text(actual) == "19.1 cm, 4.5 % saturated"
    assert thesis._tracking_text(actual | {"torque_saturation": float("nan")}) == "19.1 cm"
    assert thesis._tracking_text(actual | {"tracking_deviation": 2.91e-5}) == "0.00291 cm, 4.5 % saturated"
    assert thesis._tracking_text(actual | {"fidelity": "kinematic"}) == "-"
    assert thesis._tracking_text(actual | {"tracking_deviation": float("nan")}) == "-"
    checked = [r for r in thesis.TABLE_4_4 if dict(r.shield_options).get("torque_check")]
    assert len(checked) == 2 and all(dict(r.env_options) == {"fidelity": "dynamic"} for r in checked)
    assert all(dict(r.shield_options).get("torque_scale", 1.0) == 1.0 for r in checked)  # the drives' own limits
