"""One shield interface, configs as dataclasses, the environment's named reward terms, the human agent."""

import dataclasses

import numpy as np
import pytest
import warp as wp

import scenes
from benchmark import registry
from benchmark.agents import HumanReachAgent
from benchmark.envs import EnvConfig, make_env
from shields.base import Shield, ShieldConfig, ShieldResult
from shields.braking import BrakingConfig, Reason


@pytest.mark.parametrize("name", list(registry.SHIELDS))
def test_every_shield_implements_the_interface(name):
    # the learned backup and the risk shield need moving obstacles (their committed policies are the space scene's)
    scene = scenes.make("space" if name in ("learned_backup", "risk") else "one_iiwa", num_worlds=3,
                        fidelity="kinematic", seed=1)
    shield = registry.make_shield(name, scene)
    assert isinstance(shield, Shield) and shield.name == name
    assert isinstance(shield.config, ShieldConfig)
    q = scene.sample_poses()
    qd, qdd = wp.zeros_like(q), wp.zeros_like(q)
    shield.reset(q, qd, qdd)
    if getattr(shield, "needs_forecast", False):  # what the environment hands it before every decision
        from types import SimpleNamespace

        from benchmark.envs.forecast import make_forecast

        env = SimpleNamespace(scene=scene, dt=0.1, num_worlds=3, device=scene.device, human=None)
        steps, samples, deterministic = shield.forecast_request()
        shield.forecast = make_forecast(env, steps, samples, deterministic)
    action = wp.array(np.random.default_rng(0).uniform(-1, 1, (3, 7)).astype(np.float32))
    result = shield.filter((q, qd, qdd), action)
    assert isinstance(result, ShieldResult)
    assert result.action.shape == (3, 7) and result.adjusted.shape == (3,) and result.qdd_next.shape == (3, 7)
    assert np.isfinite(result.qdd_next.numpy()).all()
    assert set(np.unique(result.adjusted.numpy())) <= {0, 1}


def test_shield_configs_have_defaults_in_the_registry_and_reject_unknown_options():
    assert registry.shield_config("braking") == BrakingConfig()
    assert registry.shield_config("braking", torque_scale=0.6).torque_scale == 0.6
    with pytest.raises(ValueError, match="shield 'braking' has no option warp_speed"):
        registry.shield_config("braking", warp_speed=9)
    with pytest.raises(ValueError, match="torque_scale: invalid value 1.5"):
        registry.make_shield("braking", scenes.make("one_iiwa", fidelity="kinematic"), torque_scale=1.5)
    assert [r.name.lower() for r in Reason] == ["safe", "self", "static", "moving", "torque", "timeout",
                                                "uncertified"]


def test_env_config_identity_and_errors():
    a = EnvConfig(scene="one_iiwa", shield="braking")
    assert a.hash() == EnvConfig(scene="one_iiwa", shield="braking", seed=9).hash()  # the seed is not identity
    assert a.hash() == EnvConfig(scene="one_iiwa", shield="braking", shield_config=BrakingConfig()).hash()
    assert a.hash() != EnvConfig(scene="one_iiwa", shield="braking",
                                 shield_config=BrakingConfig(safety_distance=0.02)).hash()
    assert a.hash() != a.replace(dt=0.05).hash()
    for fields, message in ((dict(scene="moon"), "unknown scene 'moon'"),
                            (dict(scene="one_iiwa", fidelity="lofi"), "unknown fidelity 'lofi'"),
                            (dict(scene="one_iiwa", num_worlds=0), "num_worlds must be a positive integer"),
                            (dict(scene="one_iiwa", dt=float("nan")), "dt must be a positive number"),
                            (dict(scene="one_iiwa", shield="qp", shield_config=BrakingConfig()),
                             "shield 'qp' takes a QPConfig, got BrakingConfig")):
        with pytest.raises(ValueError, match=message):
            EnvConfig(**fields)


@pytest.mark.parametrize("task, shield, terms", [("reach", "kinematic", ("progress",)),
                                                 ("reach", "penalty_soft", ("progress", "limit_penalty",
                                                                            "collision_penalty")),
                                                 ("velocity", "penalty_hard", ("speed", "violation"))])
def test_reward_terms_are_named_and_sum_to_the_episode_reward(task, shield, terms):
    env = make_env("one_iiwa", task=task, shield=shield, num_worlds=4, seed=2, episode_seconds=0.5)
    assert env.reward_terms == terms
    env.reset()
    rng = np.random.default_rng(1)
    episodes = []
    for _ in range(5):
        _, _, _, _, info = env.step(rng.uniform(-1, 1, (4, 7)).astype(np.float32))
        episodes += list(info["episodes"])
    assert len(episodes) == 4
    for e in episodes:
        assert set(e.reward_terms) == set(terms)
        if task == "reach" and shield == "kinematic":
            assert e.reward_terms["progress"] == pytest.approx(e.reward, rel=1e-5, abs=1e-6)
        if shield == "penalty_soft":  # reward = progress + limit_penalty + collision_penalty, step by step
            assert sum(e.reward_terms.values()) == pytest.approx(e.reward, rel=1e-4, abs=1e-5)
            assert e.reward_terms["limit_penalty"] <= 0.0
        if shield == "penalty_hard":
            assert e.reward_terms["violation"] >= 0.0 and e.reward_terms["speed"] >= e.reward - 1e-6


def test_the_human_scene_keeps_the_body_and_an_agent_moves_it():
    scene = scenes.make("human", num_worlds=2, fidelity="kinematic", seed=3)
    body = scene.moving
    assert not body.autonomous and not hasattr(body, "step")
    agent = HumanReachAgent(body, 0.1, seed=3)
    agent.reset()
    agent.step(0.1, action=wp.array(np.ones((2, 8), np.float32)))  # an external action (PettingZoo's human)
    qd = body.qd.numpy()  # full positive acceleration from rest: every joint speeds up in + (or stays, at a limit)
    assert np.all(qd >= 0.0) and np.count_nonzero(qd > 1e-3) >= 8
    with pytest.raises(ValueError, match="decision steps of 0.1 s"):
        agent.step(0.05)
    with pytest.raises(ValueError, match="human q: expected shape"):
        body.set_state(wp.zeros((3, 8)), wp.zeros((2, 8)), wp.zeros((2, 8)))
    env = make_env("human", num_worlds=2, seed=3, episode_seconds=1.0)
    q0 = env.scene.moving.q.numpy().copy()
    env.step(np.zeros((2, env.num_actions), np.float32))
    assert not np.array_equal(env.scene.moving.q.numpy(), q0)  # the scripted human agent moved it


def test_env_config_and_keywords_give_the_same_environment():
    cfg = EnvConfig(scene="two_iiwas", shield="braking", num_worlds=2, seed=4,
                    shield_config=dataclasses.replace(BrakingConfig(), safety_distance=0.02))
    a = make_env(cfg)
    b = make_env("two_iiwas", shield="braking", num_worlds=2, seed=4, shield_options={"safety_distance": 0.02})
    assert a.config == b.config and a.shield.safety_distance == 0.02
    np.testing.assert_array_equal(a.reset().numpy(), b.reset().numpy())
