"""The data-based risk estimators (issue "contribution C, part 2"; thesis chapter 5): the dataset's labels equal a
rollout by hand, datasets resume exactly, a small network beats a constant predictor, the risk shield applies
eq. 5.2 (and fails closed), and the calibrated threshold meets the requested adjustment rate on fresh seeds."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
import warp as wp

from benchmark.agents.backup import BackupPolicy, default_policy
from benchmark.envs import make_env
from benchmark.risk import dataset, network, training
from benchmark.risk.features import StateObserver, dataset_inputs, network_inputs
from shields.risk import RiskConfig, RiskShield


@pytest.fixture(scope="module")
def space_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("risk") / "space"
    dataset.generate("space", out, points=8192, horizon=10, worlds=512, steps_per_chunk=8, seed=3)
    return out


@pytest.mark.parametrize("scene", ["space", "ball"])
def test_labels_equal_a_rollout_by_hand(tmp_path, scene):
    """q = 1 exactly where executing a_t and then N steps of the backup policy in a twin environment (same seed:
    the same starts and obstacle futures) collides, judged at the dataset's samples per step."""
    worlds, horizon, seed = 48, 6, 5
    dataset.generate(scene, tmp_path, points=worlds, horizon=horizon, worlds=worlds, steps_per_chunk=1, seed=seed)
    data = dataset.load(tmp_path)
    twin = make_env(scene, task="backup", shield="kinematic", num_worlds=worlds, seed=dataset.chunk_seed(seed, 0),
                    episode_seconds=2.0, judge_samples=3)
    np.testing.assert_array_equal(twin.state.q.numpy(), data["q"])
    policy = BackupPolicy(default_policy(scene), twin.scene)
    collided = np.zeros(worlds, bool)
    ended = np.zeros(worlds, bool)  # a world that collided starts afresh: its later steps do not count
    _, _, term, _, _ = twin.step(data["action"])
    np.testing.assert_allclose(twin.state.q.numpy()[~term.numpy().astype(bool)],
                               data["q1"][~term.numpy().astype(bool)], atol=1e-6)
    collided |= term.numpy().astype(bool)
    ended |= collided
    for _ in range(horizon):
        s = twin.state
        _, _, term, _, _ = twin.step(policy(s.q, s.qd, s.qdd, twin.scene.moving.observation()))
        collided |= term.numpy().astype(bool) & ~ended
        ended |= collided
    assert 0 < collided.sum() < worlds  # the case has both outcomes
    np.testing.assert_array_equal(data["label"].astype(bool), collided)


def test_generation_resumes_exactly_and_refuses_other_settings(tmp_path):
    full = tmp_path / "full"
    dataset.generate("space", full, points=64, horizon=2, worlds=16, steps_per_chunk=2, seed=1)
    part = tmp_path / "part"
    dataset.generate("space", part, points=32, horizon=2, worlds=16, steps_per_chunk=2, seed=1)
    meta = dataset.generate("space", part, points=64, horizon=2, worlds=16, steps_per_chunk=2, seed=1)
    assert sorted(meta["chunks"]) == ["0", "1"]
    a, b = dataset.load(full), dataset.load(part)
    for name in dataset.FIELDS:
        np.testing.assert_array_equal(a[name], b[name])
    with pytest.raises(ValueError, match="horizon"):
        dataset.generate("space", part, points=64, horizon=3, worlds=16, steps_per_chunk=2, seed=1)
    with pytest.raises(ValueError, match="no moving obstacles"):
        dataset.generate("one_iiwa", tmp_path / "x", points=8)


SPACE_AGENT = Path(__file__).resolve().parents[1] / "results/policies/space-single-risk-A-14pct-s0/policy.pt"


def test_agent_tuples_follow_the_agents_environment_and_actions_plus_noise(tmp_path):
    """With `agent`: the states are the agent's own environment's (its policy file's configuration, this chunk's
    seed) and a_t is its deterministic action plus the seeded noise, clipped; the environment executes a_t."""
    from benchmark.agents.ppo import PPOPolicy
    from benchmark.training import policy_file
    from benchmark.training.config import TrainConfig

    worlds, steps, seed, noise = 16, 3, 2, 0.4
    dataset.generate("space", tmp_path, points=worlds * steps, horizon=4, worlds=worlds, steps_per_chunk=steps,
                     seed=seed, agent=SPACE_AGENT, agent_noise=noise)
    data = dataset.load(tmp_path)
    meta = dataset.read_meta(tmp_path)
    assert meta["agent_noise"] == noise and meta["agent_sha1"]
    config = TrainConfig.from_dict(policy_file.load(SPACE_AGENT)[1]["train"]).env
    assert config.task == "reach" and config.shield == "risk"
    twin = make_env(config.replace(num_worlds=worlds, seed=dataset.chunk_seed(seed, 0)))
    agent = PPOPolicy(SPACE_AGENT, twin)
    rng = np.random.default_rng(dataset.chunk_seed(seed, 0) + 7)
    obs = twin.observe()
    for k in range(steps):
        rows = slice(k * worlds, (k + 1) * worlds)
        np.testing.assert_allclose(data["q"][rows], twin.state.q.numpy(), atol=1e-6)
        expected = np.clip(agent(obs).numpy() + noise * rng.standard_normal((worlds, 7)), -1, 1)
        np.testing.assert_allclose(data["action"][rows], expected, atol=1e-6)
        obs = twin.step(data["action"][rows])[0]
    assert np.abs(data["action"]).max() <= 1.0
    with pytest.raises(ValueError, match="agent_noise"):
        dataset.generate("space", tmp_path, points=worlds * steps, horizon=4, worlds=worlds, steps_per_chunk=steps,
                         seed=seed, agent=SPACE_AGENT, agent_noise=0.1)
    with pytest.raises(ValueError, match="trained in scene 'space'"):
        dataset.generate("human", tmp_path / "h", points=8, worlds=8, steps_per_chunk=1, agent=SPACE_AGENT)


def test_several_datasets_train_one_network_split_each(space_data, tmp_path):
    """Two folders train one network: each is split by its own chunks, the held-out metrics come over all and per
    folder, and folders labelled otherwise (another horizon) are refused."""
    import json

    other = tmp_path / "other"
    dataset.generate("space", other, points=4096, horizon=10, worlds=512, steps_per_chunk=8, seed=4)
    data, metas, train_idx, held, source = training.load_datasets([space_data, other])
    n1 = len(dataset.load(space_data)["label"])
    tr1, he1 = training.split(metas[0], n1)
    np.testing.assert_array_equal(held[: len(he1)], he1)
    assert len(held) > len(he1) and held[len(he1):].min() >= n1 and not set(train_idx) & set(held)
    assert (source[:n1] == 0).all() and (source[n1:] == 1).all() and len(source) == len(data["label"])
    training.train([space_data, other], "action", tmp_path / "net", training.RiskTrainConfig(epochs=1, batch=256))
    report = json.loads((tmp_path / "net" / "metrics.json").read_text())
    per = report["held_out_per_dataset"]
    assert sorted(per) == sorted([str(space_data), str(other)])
    assert sum(m["A"]["points"] for m in per.values()) == report["held_out"]["A"]["points"] == len(held)
    odd = tmp_path / "odd"
    dataset.generate("space", odd, points=512, horizon=5, worlds=512, steps_per_chunk=1, seed=4)
    with pytest.raises(ValueError, match="horizon"):
        training.load_datasets([space_data, odd])


def test_a_small_network_beats_a_constant_predictor(space_data, tmp_path):
    metrics = training.train(space_data, "action", tmp_path / "net",
                             training.RiskTrainConfig(epochs=6, batch=256, seed=0))
    model, meta = network.load(tmp_path / "net" / "network.pt")
    data = dataset.load(space_data)
    train_idx, held = training.split(dataset.read_meta(space_data), len(data["label"]))
    assert len(held) and not set(train_idx) & set(held)
    from scenes import make

    x = dataset_inputs("A", data, make("space", num_worlds=1).limits)[held]
    y = data["label"][held].astype(bool)
    pred = network.predict(model, x) > 0.5
    # a constant predictor's balanced accuracy is 0.5 at any threshold, its ROC AUC 0.5 (the network is trained
    # towards q = 1 on purpose, so its probabilities are not calibrated and a log-loss comparison would be unfair)
    balanced = 0.5 * (pred[y].mean() + (~pred[~y]).mean())
    assert balanced > 0.6, balanced
    assert metrics["A"]["auc"] > 0.75, metrics
    assert meta["network"] == "action" and meta["dataset"]["horizon"] == 10


def test_network_inputs_at_run_time_equal_the_training_inputs(space_data):
    """What the shield feeds each variant's network (on the device, from arrays) is what it was trained on."""
    from scenes import make

    data = dataset.load(space_data)
    limits = make("space", num_worlds=1).limits
    observe = StateObserver(limits, "cpu")
    arr = {k: wp.array(np.ascontiguousarray(v[:64]), dtype=wp.float32) for k, v in data.items() if k != "label"}
    now = (arr["q"], arr["qd"], arr["qdd"], arr["moving"])
    after = (arr["q1"], arr["qd1"], arr["qdd1"], arr["moving1"])
    for variant in ("A", "B1", "B2a", "B2b"):
        run_time = network_inputs(variant, observe, now, arr["action"], after).numpy()
        offline = dataset_inputs(variant, {k: v[:64] for k, v in data.items()}, limits)
        np.testing.assert_array_equal(run_time, offline)


class _Fixed:
    """An estimator with given risks (W,)."""

    def __init__(self, risk):
        self.risk = risk

    def __call__(self, now, action, after):
        return wp.array(np.asarray(self.risk, np.float32))


def test_eq_5_2_backup_where_the_risk_exceeds_the_threshold_and_fails_closed():
    env = make_env("space", shield="kinematic", num_worlds=6, seed=2)
    scene = env.scene
    backup = BackupPolicy(default_policy("space"), scene)
    risk = [0.1, 0.5, 0.51, 0.9, float("nan"), 0.0]
    shield = RiskShield(scene, env.dt, RiskConfig(threshold=0.5), estimator=_Fixed(risk), backup=backup)
    from benchmark.envs.forecast import make_forecast

    shield.forecast = make_forecast(env, *shield.forecast_request()[:2], True)
    obstacles = shield.forecast.observations[0]
    s = env.state
    action = np.random.default_rng(0).uniform(-1, 1, (6, env.num_actions)).astype(np.float32)
    res = shield.filter((s.q, s.qd, s.qdd), wp.array(action))
    expected_adjusted = np.array([0, 0, 1, 1, 1, 0])
    np.testing.assert_array_equal(res.adjusted.numpy(), expected_adjusted)
    b = backup(s.q, s.qd, s.qdd, obstacles).numpy()
    executed = res.action.numpy()
    np.testing.assert_array_equal(executed[expected_adjusted == 1], b[expected_adjusted == 1])
    np.testing.assert_array_equal(executed[expected_adjusted == 0], action[expected_adjusted == 0])
    with pytest.raises(ValueError, match="forecast"):
        shield.filter((s.q, s.qd, s.qdd), wp.array(action))  # a forecast is used once


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match="variant"):
        RiskConfig(variant="C")
    with pytest.raises(ValueError, match="threshold"):
        RiskConfig(threshold=1.5)
    with pytest.raises(ValueError, match="not a shieldbench-risk-network"):
        torch.save({"x": 1}, "/tmp/_not_a_risk_network.pt")
        network.load("/tmp/_not_a_risk_network.pt")


def test_a_network_of_another_scene_is_refused(space_data, tmp_path):
    training.train(space_data, "state", tmp_path / "s", training.RiskTrainConfig(epochs=1, batch=512))
    with pytest.raises(ValueError, match="state network for scene space"):
        make_env("ball", shield="risk", num_worlds=2,
                 shield_options={"variant": "B1", "network": str(tmp_path / "s" / "network.pt")})
    with pytest.raises(ValueError, match="needs a action network"):
        make_env("space", shield="risk", num_worlds=2,
                 shield_options={"variant": "A", "network": str(tmp_path / "s" / "network.pt")})


def test_the_calibrated_threshold_meets_the_rate_on_fresh_seeds():
    """Calibrated on seed 0 (32 worlds x 20 decisions), the committed space network's threshold gives a random
    agent the requested initial adjustment rate within 4 percentage points on two other seeds (64 x 40)."""
    from benchmark.risk import study

    cal = study.calibrate("space", "A", 0.14, worlds=32, steps=20, seed=0, tolerance=0.01)
    assert abs(cal.rate - 0.14) <= 0.02, cal.history
    for seed in (5, 6):
        rate, risks = study.adjustment_rate("space", "A", cal.threshold, worlds=64, steps=40, seed=seed)
        assert abs(rate - 0.14) <= 0.04, (seed, rate, cal)
        assert risks.shape == (64 * 40,) and np.all((risks >= 0) & (risks <= 1))


def test_remove_rows_drops_only_the_named_configurations(tmp_path):
    """Rows of a network trained anew are removed from a results file by configuration hash, the rest kept."""
    import csv

    from benchmark import runner

    cfg_a = runner.RunConfig.make("space", "kinematic", "random", episodes=2, worlds=2, episode_seconds=0.3)
    cfg_b = runner.RunConfig.make("space", "none", "random", episodes=2, worlds=2, episode_seconds=0.3)
    for cfg in (cfg_a, cfg_b):
        runner.run(cfg, [0, 1], tmp_path)
    path = tmp_path / "space.csv"
    assert runner.remove_rows(path, {cfg_a.hash()}) == 2
    rows = list(csv.DictReader(open(path)))
    assert [r["config_hash"] for r in rows] == [cfg_b.hash()] * 2
    assert runner.remove_rows(path, {"000000000000"}) == 0


def _table_5_1_scenes_only(tmp_path, monkeypatch):
    """Table 5.1 of the scenes' committed stacks in tmp_path: q_Th 0.5 for every row (no calibration), the
    agents under tmp_path/policies, no stack of our own. Returns (study, the rows' (scene, rate, variant), policies)."""
    import json

    from benchmark.risk import study

    keys = [(s, r, v) for (s, r) in study.THESIS_5_1 for v in study.TABLE_5_1_VARIANTS]
    (tmp_path / "risk_thresholds.json").write_text(json.dumps(
        {f"{s}/{v}/{r:g}": {"threshold": 0.5, "rate": r / 100} for s, r, v in keys}))
    policies = tmp_path / "policies"
    monkeypatch.setattr(study, "POLICIES", policies)
    monkeypatch.setattr(study, "STACKS", ())
    return study, keys, policies


@dataclasses.dataclass
class _OneSecondWait:
    """What benchmark.backup_study.waiting_time returns, reduced to what Table 5.1 reads."""
    collisions: int = 1

    def text(self):
        return "1 s"


def test_table_5_1_keeps_rows_measured_the_same_way_and_remeasures_changed_ones(tmp_path, monkeypatch):
    """A rerun of Table 5.1 evaluates only what changed: a row whose q_Th and evaluation settings are the same keeps
    its figures, a row whose committed policy file changed (SHA-1) is measured again, an interrupted run loses no
    finished row."""
    from benchmark import backup_study

    study, keys, policies = _table_5_1_scenes_only(tmp_path, monkeypatch)  # (stacks of our own: a later test)
    scene, rate, variant = keys[0]
    agent = policies / study.agent_name(scene, variant, rate) / "policy.pt"
    agent.parent.mkdir(parents=True)
    agent.write_bytes(b"first")
    calls = []

    def evaluate_agent(scene, agent, variant, threshold, episodes, worlds, device, options=None):
        assert options == {}  # the scenes' committed stacks: the shield's own network and backup
        calls.append((scene, agent.split(":")[0], variant))
        return {"targets_per_second": float(len(calls))}

    monkeypatch.setattr(study, "evaluate_agent", evaluate_agent)
    monkeypatch.setattr(backup_study, "waiting_time", lambda *a, **k: _OneSecondWait())
    first = study.table_5_1(tmp_path)
    assert len(calls) == len(keys) + 1  # every random row and the one trained agent
    calls.clear()
    assert study.table_5_1(tmp_path) == first and calls == []
    agent.write_bytes(b"second")  # a newly published agent: its trained figures are measured again, nothing else
    again = study.table_5_1(tmp_path)
    assert calls == [(scene, "ppo", variant)]
    assert again[0]["random"] == first[0]["random"] and again[0]["trained"] != first[0]["trained"]
    calls.clear()
    study.table_5_1(tmp_path, episodes=100)  # other settings: everything again
    assert len(calls) == len(keys) + 1


def test_table_5_1_gives_an_agent_of_another_recipe_a_row_beside_its_own(tmp_path, monkeypatch):
    """An agent named with a training recipe (AGENT_RECIPES) gets a row right under the row it shares q_Th with:
    the same random agent (not measured again), its own trained figures, kept by recipe on a rerun."""
    from benchmark import backup_study

    study, keys, policies = _table_5_1_scenes_only(tmp_path, monkeypatch)
    scene, rate, variant = keys[1]
    recipe = next(iter(study.AGENT_RECIPES))
    for name, data in ((study.agent_name(scene, variant, rate), b"own"),
                       (study.agent_name(scene, variant, rate, recipe=recipe), b"recipe")):
        (policies / name).mkdir(parents=True)
        (policies / name / "policy.pt").write_bytes(data)
    assert study.agent_name(scene, variant, rate, recipe=recipe).endswith(f"pct-{recipe}-s0")
    calls = []

    def evaluate_agent(scene, agent, variant, threshold, episodes, worlds, device, options=None):
        calls.append(agent)
        return {"targets_per_second": float(len(calls)), "adjustment_rate": 0.1}

    monkeypatch.setattr(study, "evaluate_agent", evaluate_agent)
    monkeypatch.setattr(backup_study, "waiting_time", lambda *a, **k: _OneSecondWait())
    rows = study.table_5_1(tmp_path)
    assert len(rows) == len(keys) + 1 and len(calls) == len(keys) + 2  # random rows, two trained agents
    own, other = rows[1], rows[2]
    assert "recipe" not in own and other["recipe"] == recipe
    assert (other["scene"], other["rate"], other["variant"]) == (scene, rate, variant)
    assert other["random"] == own["random"] and other["threshold"] == own["threshold"]
    assert other["agent"].endswith(f"{recipe}-s0/policy.pt") and other["trained"] != own["trained"]
    text = study.markdown_table_5_1(rows)
    assert f"trained with {study.AGENT_RECIPES[recipe]}, {rate:g} % | {variant} |" in text
    calls.clear()
    assert study.table_5_1(tmp_path) == rows and calls == []  # a rerun keeps both rows


def test_table_5_1_times_the_ball_rows_also_as_the_thesis_checks(tmp_path, monkeypatch):
    """A ball row's trained agent is timed twice: under our judge and with one collision check per decision
    (backup_study.THESIS_CHECKS); other scenes once. A rerun measures only a missing thesis-check time."""
    import json

    from benchmark import backup_study

    study, keys, policies = _table_5_1_scenes_only(tmp_path, monkeypatch)
    for scene in ("space", "ball"):
        _, rate, variant = next(k for k in keys if k[0] == scene)
        agent = policies / study.agent_name(scene, variant, rate) / "policy.pt"
        agent.parent.mkdir(parents=True)
        agent.write_bytes(scene.encode())
    waited = []

    @dataclasses.dataclass
    class Wait:
        samples: int

        def text(self):
            return f"{self.samples} checks"

    def waiting_time(scene, agent, **kw):
        waited.append((scene, kw.get("judge_samples", backup_study.JUDGE_SAMPLES)))
        return Wait(waited[-1][1])

    monkeypatch.setattr(study, "evaluate_agent", lambda *a, **k: {"targets_per_second": 0.1, "adjustment_rate": 0.1})
    monkeypatch.setattr(backup_study, "waiting_time", waiting_time)
    rows = study.table_5_1(tmp_path)
    assert waited == [("space", 6), ("ball", 6), ("ball", 1)]
    ball = next(r for r in rows if "trained" in r and r["scene"] == "ball")
    assert ball["trained"]["wait_thesis_checks"]["text"] == "1 checks"
    assert "6 checks (at t + 1: 1 checks)" in study.markdown_table_5_1(rows)
    waited.clear()
    stored = json.loads((tmp_path / "table_5_1.json").read_text())
    for r in stored:
        r.get("trained", {}).pop("wait_thesis_checks", None)
    (tmp_path / "table_5_1.json").write_text(json.dumps(stored))
    study.table_5_1(tmp_path)  # a table from before: only the missing time is measured
    assert waited == [("ball", 1)]


def test_table_5_1_gives_an_experiment_stack_rows_of_its_own_once_its_files_are_committed(tmp_path, monkeypatch):
    """A stack of our own (another backup policy, networks trained on its rollouts) has no Table 5.1 row until its
    backup and both networks are committed; then it gets its own q_Th per variant and rate (calibrated with its
    network and backup), its random and trained agents are evaluated on that network and backup, and its safe
    starts are decided by its backup."""
    import json
    import dataclasses

    from benchmark import backup_study
    from benchmark.risk import study

    monkeypatch.setattr(study, "ROOT", tmp_path)
    monkeypatch.setattr(study, "POLICIES", tmp_path / "results" / "policies")
    trial = study.Stack("human", "trial", "human-backup-trial", "human-trial")
    monkeypatch.setattr(study, "STACKS", (trial,))
    committed = [(s, r, v) for (s, r) in study.THESIS_5_1 for v in study.TABLE_5_1_VARIANTS]
    (tmp_path / "risk_thresholds.json").write_text(json.dumps(
        {f"{s}/{v}/{r:g}": {"threshold": 0.5, "rate": r / 100} for s, r, v in committed}))
    calibrated, evaluated, waited = [], [], []

    def calibrate(scene, variant, rate, device, network, policy):
        calibrated.append((scene, variant, rate, network, policy))
        return study.Calibration(scene, variant, rate, 0.25, rate, [])

    def evaluate_agent(scene, agent, variant, threshold, episodes, worlds, device, options=None):
        evaluated.append((scene, agent.split(":")[0], variant, threshold, options))
        return {"targets_per_second": 0.1, "adjustment_rate": 0.1}

    @dataclasses.dataclass
    class Wait:
        def text(self):
            return "1 s"

    def waiting_time(*args, **kw):
        waited.append(kw)
        return Wait()

    monkeypatch.setattr(study, "calibrate", calibrate)
    monkeypatch.setattr(study, "evaluate_agent", evaluate_agent)
    monkeypatch.setattr(backup_study, "waiting_time", waiting_time)
    backup = trial.policy_file()
    backup.parent.mkdir(parents=True)
    backup.write_bytes(b"backup")
    action = tmp_path / "results" / "risk" / "human-trial-action" / "network.pt"
    action.parent.mkdir(parents=True)
    action.write_bytes(b"action")
    rows = study.table_5_1(tmp_path)  # the state network is missing: no row of the stack yet
    assert len(rows) == len(committed) and calibrated == [] and all("stack" not in r for r in rows)
    state = tmp_path / "results" / "risk" / "human-trial-state" / "network.pt"
    state.parent.mkdir(parents=True)
    state.write_bytes(b"state")
    agent = study.POLICIES / study.agent_name("human", "B2b", 6.5, label="trial") / "policy.pt"
    agent.parent.mkdir(parents=True)
    agent.write_bytes(b"agent")
    evaluated.clear()
    rows = study.table_5_1(tmp_path)
    ours = [r for r in rows if r.get("stack") == "human+trial"]
    rates = [r for (s, r) in study.THESIS_5_1 if s == "human"]
    assert [(r["rate"], r["variant"]) for r in ours] == [(r, v) for r in rates for v in study.TABLE_5_1_VARIANTS]
    assert all(r["backup_policy"] == "results/policies/human-backup-trial/policy.pt" for r in ours)
    assert sorted(c[1:3] for c in calibrated) == sorted((v, r / 100) for r in rates for v in ("A", "B2b"))
    for _, variant, _, net, policy in calibrated:
        assert net == str(action if variant == "A" else state) and policy == str(backup)
    table = json.loads((tmp_path / "risk_thresholds.json").read_text())
    assert {f"human+trial/{v}/{r:g}" for r in rates for v in ("A", "B2b")} <= set(table)
    ours_evaluated = [e for e in evaluated if e[4]]
    assert len(ours_evaluated) == len(ours) + 1  # every random agent and the one trained agent, on the stack
    for _, _, variant, threshold, options in ours_evaluated:
        assert threshold == 0.25
        assert options == {"network": str(action if variant == "A" else state), "policy": str(backup)}
    assert len(waited) == 1 and waited[0]["backup"] == backup  # safe starts by the stack's backup
    assert waited[0]["shield_options"]["network"] == str(state)
    text = study.markdown_table_5_1(rows)
    assert "| human, stack trial (on human-backup-trial), 6.5 % | B2b |" in text


def test_table_5_4_puts_each_gpu_report_row_under_its_scene_and_worlds(tmp_path):
    """The per-world GPU figures in Table 5.4 come from gpu_suite reports: each cell is the report's own ratio."""
    import json
    from types import SimpleNamespace

    from benchmark.risk.study import markdown_table_5_4

    report = {"machine": "a GPU", "risk_ball": [
        {"scene": "ball", "method": m, "worlds": 4096, "seconds_per_decision": 0.01, "real_time_ratio": k * 1e-5}
        for k, m in enumerate(("A", "B1", "B2a", "B2b", "kinematic", "learned_backup"), start=1)]}
    path = tmp_path / "gpu.json"
    path.write_text(json.dumps(report))
    one = [SimpleNamespace(scene="ball", method="A", worlds=1, real_time_ratio=0.05)]
    text = markdown_table_5_4(one, "a CPU", [path])
    assert "| ball | 10.7 % / 5.00 % |" in text
    assert "| ball | 4096 | 0.0010 % | 0.0020 % | 0.0030 % | 0.0040 % | 0.0050 % | 0.0060 % |" in text
    assert "space | 4096" not in text and "a GPU" in text


def test_evaluate_shielded_counts_each_worlds_first_episodes():
    """Table 5.1 / 5.3's episode figures come from each world's first episodes, collided or not (counted by hand in
    a twin environment of the same seed), not from the first episodes to end (which favour the collided ones)."""
    from benchmark.agents import make_policy
    from benchmark.risk.study import evaluate_shielded

    worlds, quota = 12, 2
    options = {"variant": "A", "threshold": 0.74}  # about Table 5.1's first human q_Th: some episodes collide
    got = evaluate_shielded("human", "random", "risk", options, episodes=worlds * quota, worlds=worlds, seed=3)
    twin = make_env("human", task="reach", shield="risk", num_worlds=worlds, seed=3, shield_options=options)
    policy = make_policy("random", twin, seed=4)
    outcomes = [[] for _ in range(worlds)]
    obs = twin.observe()
    while min(len(o) for o in outcomes) < quota:
        obs, _, _, _, info = twin.step(policy(obs))
        e = info["episodes"]
        for k, w in enumerate(e.world):
            outcomes[w].append((float(e.targets_per_second_per_arm[k].sum()), bool(e.collided[k].any())))
    first = [o for w in outcomes for o in w[:quota]]
    assert got["episodes"] == worlds * quota
    assert got["collision_share"] == pytest.approx(np.mean([c for _, c in first]))
    assert got["targets_per_second"] == pytest.approx(np.mean([t for t, _ in first]))
    assert 0 < got["collision_share"] < 1  # both outcomes occur, so the count matters


def test_stack_named_finds_a_committed_stack_and_names_what_is_missing(tmp_path, monkeypatch):
    from benchmark.risk import study

    monkeypatch.setattr(study, "ROOT", tmp_path)
    monkeypatch.setattr(study, "POLICIES", tmp_path / "results" / "policies")
    trial = study.Stack("human", "trial", "human-backup-trial", "human-trial")
    monkeypatch.setattr(study, "STACKS", (trial,))
    with pytest.raises(ValueError, match=r"no risk stack labelled 'other' \(.*trial"):
        study.stack_named("other", "A")
    with pytest.raises(ValueError, match="human-backup-trial/policy.pt"):
        study.stack_named("trial", "A")
    for path in (trial.policy_file(), trial.network_file("A")):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"")
    assert study.stack_named("trial", "A") is trial
    with pytest.raises(ValueError, match="human-trial-state/network.pt"):  # B2b reads the state network
        study.stack_named("trial", "B2b")


def test_table_5_3_says_where_an_agent_was_trained_behind_another_threshold(tmp_path):
    """A Table 5.3 row whose agent's config.json names another q_Th than the row's (calibrated anew since) says so
    in its settings column; the same q_Th (to float noise) and a row without an agent say nothing."""
    import json

    from benchmark.risk import study

    policy = tmp_path / "agent" / "policy.pt"
    policy.parent.mkdir()
    (policy.parent / "config.json").write_text(json.dumps(
        {"config": {"env": {"shield_config": {"variant": "A", "threshold": 0.0321}}}}))
    trained = study._trained_shield_config(policy)
    wait = {"text": "1.0 s", "adjustment_rate": 0.07}
    row = {"method": "A", "shield": "risk", "thesis": None, "random": wait, "agent_shield_config": trained,
           "trained": {"targets_per_second": 0.5, "wait": wait}}
    for threshold, flagged in ((0.0321, False), (0.0321 * (1 + 1e-9), False), (0.05, True)):
        line = study.markdown_table_5_3([row | {"options": {"variant": "A", "threshold": threshold}}]).splitlines()[-1]
        assert ("agent trained at q_Th 0.0321" in line) == flagged, line
    untrained = {k: v for k, v in row.items() if k not in ("agent_shield_config", "trained")}
    line = study.markdown_table_5_3([untrained | {"options": {"threshold": 0.05}}]).splitlines()[-1]
    assert "agent trained" not in line and "not trained yet" in line
    assert study._trained_shield_config(tmp_path / "none" / "policy.pt") == {}
