"""The QP safety layer (baselines/qp.py; thesis section 2.2.2.2, eqs. 2.20, 2.21; section 5.5): the batched
interior point against daqp, the layer's constraints on real scene states, its Jacobian rows, the moving obstacles,
bad options."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
import torch
import warp as wp

from baselines.qp import FEASIBILITY_TOLERANCE, QPConfig, QPSafetyLayer, solve_projection
from benchmark import runner
from benchmark.agents import make_policy
from benchmark.envs import make_env


def random_qps(rng, W: int, K: int, J: int, infeasible: int):
    """W random projections onto polytopes with K rows and a box; the first `infeasible` made infeasible (two
    opposite rows with no room between them, or a row that the box cannot meet)."""
    G = rng.normal(size=(W, K, J))
    lo, hi = -rng.uniform(0.5, 10, (W, J)), rng.uniform(0.5, 10, (W, J))
    inside = rng.uniform(lo, hi)
    h = np.einsum("wkj,wj->wk", G, inside) + np.maximum(rng.normal(size=(W, K)), 0.0)  # some rows tight
    target = rng.normal(size=(W, J)) * 12
    for w in range(infeasible):
        if w % 2 == 0 and K >= 2:
            G[w, 1] = -G[w, 0]
            h[w, 1] = -h[w, 0] - rng.uniform(0.1, 1.0)
        else:
            reach = np.abs(G[w, 0]) @ np.maximum(np.abs(lo[w]), np.abs(hi[w]))
            h[w, 0] = -reach - rng.uniform(0.1, 1.0)
    return target, G, h, lo, hi


@pytest.mark.parametrize("J,K", [(3, 2), (7, 12), (17, 30)])
def test_batched_solver_equals_daqp_on_random_qps(J, K):
    rng = np.random.default_rng(100 + J)
    W, bad = 48, 12
    target, G, h, lo, hi = random_qps(rng, W, K, J, bad)
    mask = rng.uniform(size=(W, K)) < 0.8  # some rows switched off, as far pairs are
    mask[:bad, :2] = True
    sol = solve_projection(*(torch.tensor(x) for x in (target, G, h, lo, hi)), torch.tensor(mask))
    for w in range(W):
        rows = mask[w]
        x = qpsolvers.solve_qp(np.eye(J), -target[w], G[w, rows], h[w, rows], lb=lo[w], ub=hi[w], solver="daqp")
        if w < bad:
            assert x is None, w
            assert not sol.feasible[w], f"world {w}: infeasible QP not flagged"
            continue
        assert x is not None, w
        assert sol.feasible[w] and sol.converged[w], w
        np.testing.assert_allclose(sol.x[w].numpy(), x, atol=1e-4 * (1 + np.abs(x).max()), err_msg=f"world {w}")
        assert np.all(G[w, rows] @ sol.x[w].numpy() - h[w, rows] <= FEASIBILITY_TOLERANCE)
        assert np.all(sol.x[w].numpy() >= lo[w]) and np.all(sol.x[w].numpy() <= hi[w])


def test_warp_and_torch_solvers_agree():
    """The Warp kernel (a thread per world, the layer's solver) and the torch formulation of the same interior
    point give the same answers and flags."""
    rng = np.random.default_rng(7)
    problem = [torch.tensor(x) for x in random_qps(rng, 40, 9, 6, 8)]
    warp_sol = solve_projection(*problem, method="warp")
    torch_sol = solve_projection(*problem, method="torch")
    assert torch.equal(warp_sol.feasible, torch_sol.feasible)
    np.testing.assert_allclose(warp_sol.x[warp_sol.feasible].numpy(), torch_sol.x[torch_sol.feasible].numpy(),
                               atol=1e-6)


def test_batched_solver_handles_empty_and_degenerate_boxes():
    target = torch.tensor([[5.0, -5.0, 0.3]])
    lo, hi = torch.tensor([[-1.0, 0.0, 0.2]]), torch.tensor([[1.0, 0.0, 0.1]])  # a pinned joint, hi < lo
    sol = solve_projection(target, torch.zeros((1, 0, 3)), torch.zeros((1, 0)), lo, hi)
    assert sol.feasible.all()
    np.testing.assert_allclose(sol.x.numpy(), [[1.0, 0.0, 0.2]])
    G = torch.tensor([[[1.0, 1.0, 0.0]]])
    sol = solve_projection(target, G, torch.tensor([[0.5]]), lo, hi)
    assert sol.feasible.all()
    np.testing.assert_allclose(sol.x.numpy(), [[0.5, 0.0, 0.2]], atol=1e-7)
    for method in ("warp", "torch"):
        nan = solve_projection(target, G, torch.tensor([[float("nan")]]), lo, hi, method=method)
        assert not nan.feasible.any()  # a row that is not a number is never taken as met
        pinned = solve_projection(target, G, torch.tensor([[0.5]]), lo, hi, method=method)
        np.testing.assert_allclose(pinned.x.numpy(), [[0.5, 0.0, 0.2]], atol=1e-7)


def _states(scene: str, worlds: int, steps: int, seed: int = 0, **options):
    """(env, list of (state, action)) along a random agent's episode behind the QP layer."""
    env = make_env(scene, shield="qp", num_worlds=worlds, seed=seed, shield_options=options or None)
    policy = make_policy("random", env, seed=seed)
    obs = env.reset()
    out = []
    for _ in range(steps):
        action = wp.array(np.asarray(policy(obs), np.float32), dtype=wp.float32, device=env.device)
        out.append(((wp.clone(env.state.q), wp.clone(env.state.qd), wp.clone(env.state.qdd)), action))
        obs, *_ = env.step(action)
    return env, out


def test_layer_never_violates_its_linearised_constraints():
    """On states of a random agent in one_iiwa with active dampers: every world the layer does not report
    infeasible executes an acceleration within [lo, hi] that keeps G a1 <= h + tol (the float32 rounding of a1
    included), and some constraints are tight."""
    env, states = _states("one_iiwa", 16, 25)
    layer = env.shield
    tight = checked = 0
    for (q, qd, qdd), action in states:
        result = layer.filter((q, qd, qdd), action)
        desired, lo, hi = layer.kinematic.next_acceleration_and_bounds(action, q, qd, qdd)
        target, G, h, lo_t, hi_t, mask = layer.problem(q, qd, qdd, desired, lo, hi)
        x = torch.as_tensor(result.qdd_next.numpy(), dtype=torch.float64)
        ok = result.info["infeasible"].numpy() == 0
        lhs = (G @ x[..., None])[..., 0] - h
        lhs = torch.where(mask, lhs, torch.full_like(lhs, -1e9)).numpy()
        assert np.all(lhs[ok] <= FEASIBILITY_TOLERANCE + 1e-6), lhs[ok].max()
        assert np.all(x.numpy() >= lo_t.numpy() - 1e-6) and np.all(x.numpy() <= torch.maximum(hi_t, lo_t).numpy() + 1e-6)
        tight += int(np.sum(lhs[ok] > -1e-4))
        checked += int(ok.sum())
    assert checked > 0 and tight > 0, "no active constraint in the sample: the check checked nothing"


def test_batched_layer_equals_the_daqp_layer_on_scene_states():
    env, states = _states("two_iiwas", 8, 12, seed=3)
    peer = QPSafetyLayer(env.scene, dt=env.dt, solver="daqp")
    for state, action in states:
        ours, theirs = env.shield.filter(state, action), peer.filter(state, action)
        np.testing.assert_array_equal(ours.info["infeasible"].numpy(), theirs.info["infeasible"].numpy())
        np.testing.assert_allclose(ours.qdd_next.numpy(), theirs.qdd_next.numpy(), atol=2e-3)


def test_jacobian_rows_are_the_distance_gradients():
    """n^T (J_a - J_b) from the batched kernel equals the central difference of each row's distance (where the
    closest points move smoothly: nearly every row)."""
    env, states = _states("three_iiwas", 4, 3, seed=1)
    layer = env.shield
    q = states[-1][0][0].numpy()
    d, grad, _ = (x.numpy() for x in layer.constraint_rows(wp.array(q, dtype=wp.float32)))
    eps = 1e-3
    fd = np.zeros_like(grad)
    for j in range(q.shape[1]):
        plus, minus = q.copy(), q.copy()
        plus[:, j] += eps
        minus[:, j] -= eps
        dp = layer.constraint_rows(wp.array(plus, dtype=wp.float32))[0].numpy()
        dm = layer.constraint_rows(wp.array(minus, dtype=wp.float32))[0].numpy()
        fd[..., j] = (dp - dm) / (2 * eps)
    near = d < 0.3
    err = np.abs(fd - grad).max(axis=2)[near]
    assert near.sum() > 20
    assert np.mean(err < 2e-2) > 0.95, np.sort(err)[-10:]


def test_moving_rows_see_the_obstacles_velocity():
    """Space: the end effector vs the station and the asteroid (spheres); the rows' obstacle rate is n^T v_o with
    v_o the obstacle's own velocity (orbit speed 2 pi r / 5 s, about 1 m/s)."""
    env, states = _states("space", 4, 2)
    layer = env.shield
    assert layer.moving and layer.num_moving_rows == 2
    d, grad, rate = (x.numpy() for x in layer.constraint_rows(states[-1][0][0]))
    moving_rate = rate[:, layer.num_pair_rows:]
    assert np.all(np.abs(moving_rate) < 1.5) and np.abs(moving_rate).max() > 0.05
    assert np.all(rate[:, :layer.num_pair_rows] == 0)
    off = QPSafetyLayer(env.scene, dt=env.dt, moving=False)
    assert off.num_rows == layer.num_pair_rows
    human = make_env("human", shield="qp", num_worlds=2).shield
    assert human.num_obstacles == 8 and human.num_moving_rows == 8  # the human's 8 capsules as spheres


def test_qp_collides_less_than_none_with_moving_obstacles():
    """Table 5.3's scene (only robot vs moving obstacles checked): a random agent behind the QP layer collides in
    fewer episodes than without any shield (seeded, 16 episodes of 8 s)."""
    rows = {}
    for shield in ("none", "qp"):
        cfg = runner.RunConfig.make(scene="space_simplified", shield=shield, policy="random", episodes=16, worlds=16,
                                    episode_seconds=8.0)
        rows[shield] = runner.run_row(cfg, seed=11)
    assert rows["qp"]["collision_moving"] < rows["none"]["collision_moving"]
    assert rows["qp"]["collision_any"] < rows["none"]["collision_any"]


def test_simplified_space_checks_no_self_or_static_pair():
    """space_simplified (Table 5.3): the space scene without self and table checks, for shields and judge."""
    import scenes

    full, simple = scenes.make("space", num_worlds=2), scenes.make("space_simplified", num_worlds=2)
    assert simple.spec.checks == ("moving",)
    assert simple.pairs.counts() == {"self": 0, "static": 0, "moving": full.pairs.counts()["moving"]}
    assert len(simple.pairs.capsule_box) == len(simple.pairs.capsule_floor) == 0
    env = make_env("space_simplified", shield="kinematic", num_worlds=4, seed=2, episode_seconds=3.0)
    policy = make_policy("random", env, seed=2)
    obs = env.reset()
    for _ in range(30):
        obs, _, _, _, info = env.step(policy(obs))
        d = info["distances"].numpy()
        assert np.all(d["self"] >= 1e3) and np.all(d["static"] >= 1e3)  # no pair: the category reports FAR
        for e in info["episodes"]:
            assert not e.collision["self"] and not e.collision["static"]
    assert QPSafetyLayer(env.scene).num_pair_rows == 0


@pytest.mark.parametrize("options,field", [
    (dict(damping=0.0), "damping"), (dict(damping=float("nan")), "damping"),
    (dict(safety_distance=0.3, influence_distance=0.2), "safety_distance"),
    (dict(safety_distance=-0.01), "safety_distance"), (dict(influence_distance="far"), "influence_distance"),
    (dict(solver="magic"), "solver"), (dict(moving="yes"), "moving"), (dict(damping=True), "damping"),
])
def test_bad_options_raise_naming_the_field(options, field):
    with pytest.raises(ValueError, match=field):
        QPConfig(**options).validate()
    scene = make_env("one_iiwa", shield="none", num_worlds=1).scene
    with pytest.raises(ValueError, match=field):
        QPSafetyLayer(scene, **options)


def test_unknown_option_raises():
    scene = make_env("one_iiwa", shield="none", num_worlds=1).scene
    with pytest.raises(ValueError, match="gain"):
        QPSafetyLayer(scene, gain=2.0)
