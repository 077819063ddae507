"""The backup policy's two inference paths (`benchmark.agents.backup`): on fresh random robot states within the
limits and random obstacle observations, the Warp kernels (both layouts) equal the float64 NumPy reference of the
extracted network and the TorchScript module, for the committed space policy and for networks of other shapes,
activations and normalisers; a network the extractor does not understand is a clear ValueError."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import torch
import warp as wp
from rsl_rl.modules.mlp import MLP
from rsl_rl.modules.normalization import EmpiricalNormalization

import scenes
from benchmark.agents.backup import BackupPolicy, default_policy, extract, reference
from benchmark.envs import kernels
from benchmark.training import policy_file

TOL = 1e-5


@pytest.fixture(scope="module")
def meta():
    return policy_file.load(default_policy("space"))[1]


def _inputs(scene, W, seed):
    """Random (q, qd, qdd, obstacles) within the limits, as Warp arrays and as float64 NumPy."""
    lim, rng = scene.limits, np.random.default_rng(seed)
    lo = np.where(np.isfinite(lim.position_min), lim.position_min, -np.pi)
    hi = np.where(np.isfinite(lim.position_max), lim.position_max, np.pi)
    x = [rng.uniform(lo, hi, (W, len(lo))), rng.uniform(lim.velocity_min, lim.velocity_max, (W, len(lo))),
         rng.uniform(lim.acceleration_min, lim.acceleration_max, (W, len(lo))),
         rng.uniform(-1.5, 1.5, (W, scene.moving.observation_size))]
    x = [a.astype(np.float32) for a in x]
    return [wp.array(a, device=scene.device) for a in x], x


def _observation(scene, q, qd, qdd, moving):
    mid, p_scale, v_scale, a_scale = (np.asarray(s, np.float64) for s in kernels.observation_scales(scene.limits))
    f = lambda a: np.asarray(a, np.float64)  # noqa: E731
    return np.concatenate([(f(q) - mid) * p_scale, f(qd) * v_scale, f(qdd) * a_scale, f(moving)], axis=1)


def _check(path, scene_name="space", worlds=(1, 3, 64), seed=0, free=0.5):
    """Both inferences equal the reference on random inputs; at least `free` of the reference's actions are inside
    (-1, 1), not clamped (else the comparison would say little about the network)."""
    inside = []
    for k, W in enumerate(worlds):
        scene = scenes.make(scene_name, num_worlds=W, device="cpu", fidelity="kinematic")
        by_torch = BackupPolicy(path, scene)
        by_warp = {layout: BackupPolicy(path, scene, inference="warp", layout=layout)
                   for layout in ("fused", "per_layer")}
        for rep in range(2):  # a second call replays the recorded launches with new arrays
            arrays, host = _inputs(scene, W, seed + 10 * k + rep)
            obs = _observation(scene, *host)
            np.testing.assert_allclose(by_torch.observe(*arrays).numpy(), obs, rtol=0, atol=1e-5)
            ref = reference(by_warp["fused"].network.net, obs)
            assert ref.shape == (W, scene.num_joints) and np.abs(ref).max() <= 1
            inside.append((np.abs(ref) < 1).ravel())
            a_torch = by_torch(*arrays).numpy()
            np.testing.assert_allclose(a_torch, ref, rtol=0, atol=TOL)
            for layout, policy in by_warp.items():
                a = policy(*arrays)
                assert a.shape == (W, scene.num_joints) and a.dtype == wp.float32
                np.testing.assert_allclose(a.numpy(), ref, rtol=0, atol=TOL, err_msg=f"{layout}, W={W}")
                np.testing.assert_allclose(a.numpy(), a_torch, rtol=0, atol=TOL, err_msg=f"{layout}, W={W}")
    assert np.concatenate(inside).mean() >= free


def test_the_committed_policy_warp_equals_the_reference_and_torch(tmp_path, meta):
    _check(default_policy("space"), free=0.0)  # its actions are mostly at the bounds (95 % on random states)
    # hence also the same network with its output layer scaled down: the hidden layers as trained, actions inside
    module, _ = policy_file.load(default_policy("space"))
    with torch.no_grad():
        for name in ("weight", "bias"):
            getattr(getattr(module.mlp, "4"), name).mul_(0.02)
    _check(_policy(tmp_path, meta, module, "scaled"))


def test_the_extracted_normaliser_and_layers_are_the_modules():
    module, _ = policy_file.load(default_policy("space"))
    net = extract(module)
    norm = module.obs_normalizer
    np.testing.assert_array_equal(net.shift, norm._mean.numpy()[0])
    np.testing.assert_array_equal(net.divisor, (norm._std + norm.eps).numpy()[0])
    assert net.clip == (-np.inf, np.inf)
    linears = [m for name, m in module.mlp.named_children() if m.original_name == "Linear"]
    assert len(net.layers) == len(linears) == 3
    for layer, lin in zip(net.layers, linears):
        np.testing.assert_array_equal(layer.weight, lin.weight.detach().numpy())
        np.testing.assert_array_equal(layer.bias, lin.bias.detach().numpy())
    assert [layer.activation for layer in net.layers] == ["elu", "elu", "identity"]
    assert net.layers[0].params == (1.0, 1.0, 1.0)


class _Clip(torch.nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.clamp(x, -2.5, 2.5)


class _Scaled(torch.nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * 2.0


class _Residual(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.a, self.b = torch.nn.Linear(29, 29), torch.nn.Linear(29, 7)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.b(x + torch.relu(self.a(x)))


class _Exported:  # what policy_file.export takes: an object with as_jit()
    def __init__(self, module):
        self.module = module

    def as_jit(self):
        return self.module


def _normaliser(rng):
    norm = EmpiricalNormalization(29)
    norm._mean.copy_(torch.tensor(rng.uniform(-0.5, 0.5, (1, 29)), dtype=torch.float32))
    norm._std.copy_(torch.tensor(rng.uniform(0.05, 1.5, (1, 29)), dtype=torch.float32))
    return norm


def _policy(tmp_path, meta, module, name):
    header = {k: v for k, v in meta.items() if k not in ("format", "format_version")}
    return policy_file.export(_Exported(module), tmp_path / f"{name}.pt", json.loads(json.dumps(header)))


@pytest.mark.parametrize("kind", ["relu_no_normaliser", "tanh_clip", "selu_no_bias", "elu_alpha_sigmoid_out"])
def test_other_networks_warp_equals_the_reference_and_torch(tmp_path, meta, kind):
    rng = np.random.default_rng(len(kind))
    torch.manual_seed(len(kind))
    if kind == "relu_no_normaliser":
        module = torch.nn.Sequential(torch.nn.Identity(), MLP(29, 7, [40], "relu"))
    elif kind == "tanh_clip":
        module = torch.nn.Sequential(_normaliser(rng), _Clip(), MLP(29, 7, [33, 17, 50], "tanh"))
    elif kind == "selu_no_bias":
        module = torch.nn.Sequential(_normaliser(rng), torch.nn.Linear(29, 64, bias=False), torch.nn.SELU(),
                                     torch.nn.Linear(64, 7))
    else:
        module = torch.nn.Sequential(_normaliser(rng), torch.nn.Linear(29, 24), torch.nn.ELU(alpha=0.7),
                                     torch.nn.Linear(24, 7), torch.nn.Sigmoid())
    path = _policy(tmp_path, meta, module, kind)
    _check(path, worlds=(1, 5), seed=3)
    net = extract(policy_file.load(path)[0])
    if kind == "tanh_clip":
        assert net.clip == (-2.5, 2.5) and [la.activation for la in net.layers] == ["tanh"] * 3 + ["identity"]
    if kind == "elu_alpha_sigmoid_out":
        assert net.layers[0].params == pytest.approx((0.7, 1.0, 1.0)) and net.layers[-1].activation == "sigmoid"


@pytest.mark.parametrize("kind", ["layer_norm", "residual", "softplus", "mul_normaliser"])
def test_a_network_the_extractor_does_not_understand_is_a_value_error(tmp_path, meta, kind):
    rng = np.random.default_rng(0)
    if kind == "layer_norm":
        module = torch.nn.Sequential(_normaliser(rng), torch.nn.Linear(29, 16), torch.nn.LayerNorm(16),
                                     torch.nn.ELU(), torch.nn.Linear(16, 7))
    elif kind == "residual":
        module = _Residual()
    elif kind == "softplus":
        module = MLP(29, 7, [16], "softplus")
    else:
        module = torch.nn.Sequential(_Scaled(), torch.nn.Linear(29, 7))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path = _policy(tmp_path, meta, module, kind)
    scene = scenes.make("space", num_worlds=2, device="cpu", fidelity="kinematic")
    BackupPolicy(path, scene)  # the torch inference runs it
    with pytest.raises(ValueError, match="the Warp inference does not understand this network"):
        BackupPolicy(path, scene, inference="warp")


def test_an_unknown_inference_is_a_value_error():
    scene = scenes.make("space", num_worlds=1, device="cpu", fidelity="kinematic")
    with pytest.raises(ValueError, match="unknown inference 'onnx'; valid: torch, warp"):
        BackupPolicy(default_policy("space"), scene, inference="onnx")
    with pytest.raises(ValueError, match="unknown layout"):
        BackupPolicy(default_policy("space"), scene, inference="warp", layout="tiles")


def test_the_shield_config_picks_the_inference():
    from benchmark.envs import make_env
    from shields.learned_backup import LearnedBackupConfig

    with pytest.raises(ValueError, match="unknown inference 'onnx'; valid: torch, warp"):
        LearnedBackupConfig(inference="onnx")
    envs = {name: make_env("space", shield="learned_backup", num_worlds=4, seed=2, episode_seconds=30.0,
                           shield_options={"horizon": 3, "inference": name}) for name in ("torch", "warp")}
    assert {name: env.shield.backup.inference for name, env in envs.items()} == {"torch": "torch", "warp": "warp"}
    rng = np.random.default_rng(5)
    for _ in range(4):
        action = rng.uniform(-1, 1, (4, 7)).astype(np.float32)
        for env in envs.values():
            env.step(action)
        np.testing.assert_allclose(envs["warp"].state.q.numpy(), envs["torch"].state.q.numpy(), rtol=0, atol=1e-5)
