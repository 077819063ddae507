"""`BackupPolicy`: a policy trained on the backup task (section 4.6.1, eq. 4.11; `python -m benchmark.training
--task backup`) as the learned-backup shield's backup (`shields.learned_backup`): an action for any robot state
and obstacle observation, batched over worlds, on the scene's device.

It builds the observation the backup task's environment would (`benchmark.envs.kernels.observe_kernel`: the
joints' setpoints normalised, then the obstacles' part), so that the shield can ask it about states of its
background rollout. The policy file must have been trained on the backup task in this scene.

Two ways to run the network, both on the scene's device (`inference`):
- "torch" (the default): the TorchScript module itself (any policy file), after `observe_kernel`;
- "warp": the network read out of the TorchScript module (`extract`: the observation normaliser
  (x - mean) / (std + eps), a clip if there is one, the Linear layers and their activations), held as Warp arrays
  and evaluated by Warp kernels that also build the observation (`observe_kernel`'s float32 expressions), with
  no torch call. On a CPU one launch (`_mlp_fused_kernel`): one thread per four worlds runs every layer, LANES
  output units at a time as one vector of sums (SIMD), each weight vector loaded once for the four worlds. On a
  GPU one launch per layer, one thread per (world, unit) (`_layer_kernel`: enough threads at any world count,
  neighbouring threads read neighbouring weights). `reference` is the same forward pass in float64 NumPy. A
  network that `extract` does not understand is a ValueError.
The Warp functions of the network (`observe_normalised`, `activate`, `mlp_forward`) live in
`shields.learned_backup`, whose fused rollout evaluates the network inside its own kernel: `network_arrays()` gives
it the fused layout's arrays, read out of the policy file whatever `inference` is.

Measured on the 2-core CPU shared with two trainings, torch on one thread (OMP_NUM_THREADS=1; with its default
two threads torch took 8 ms at W = 1 there), the space policy, medians of 7 alternating repeats
(`benchmark.perf.learned_backup.run_inference`): W = 1: warp 33 us, torch 95 us (torch / warp 2.8, range 2.4-3.2);
W = 64: 205 vs 178 us (0.85, 0.72-0.90); W = 1024: 3.4 vs 1.2 ms (0.35, 0.32-0.35: MKL's GEMM beats scalar Warp
code at large batches). The whole shield (N = 20, `shieldbench perf learned-backup`): warp 1.18x faster at one
world, about even at 64, 0.86x at 1024. Hence the default stays "torch"; "warp" pays at few worlds.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch
import warp as wp

from benchmark.envs import kernels, relative
from shields.learned_backup import (LANES, NetworkArrays, activate, lanes_vector,
                                     observe_normalised)

wp.set_module_options({"enable_backward": False})

# the backup policies trained for the moving-obstacle scenes (results/policies/<scene>-backup-s0/)
COMMITTED = Path(__file__).resolve().parents[2] / "results" / "policies"

INFERENCE = ("torch", "warp")
LAYOUTS = ("fused", "per_layer")  # the Warp inference's kernels: one launch, a thread per 4 worlds; or per layer

# activations the Warp inference evaluates (kernel codes); ELU's parameters: alpha, scale, input scale
ACTIVATIONS = {"identity": 0, "elu": 1, "relu": 2, "tanh": 3, "sigmoid": 4}
_SELU = (1.6732632423543772848170429916717, 1.0507009873554804934193349852946, 1.0)


def default_policy(scene: str) -> Path:
    return COMMITTED / f"{scene}-backup-s0" / "policy.pt"


def check_inference(inference: str) -> str:
    if inference not in INFERENCE:
        raise ValueError(f"unknown inference {inference!r}; valid: {', '.join(INFERENCE)}")
    return inference


# ---------------------------------------------------------------------------------------------------------------
# the network, read out of the TorchScript module


@dataclasses.dataclass(frozen=True)
class Layer:
    weight: np.ndarray  # (out, in) float32
    bias: np.ndarray  # (out,) float32
    activation: str = "identity"  # a key of ACTIVATIONS
    params: tuple = (1.0, 1.0, 1.0)  # ELU (and SELU): alpha, scale, input scale


@dataclasses.dataclass(frozen=True)
class Network:
    """action = clamp(MLP(clip((obs - shift) / divisor, *clip)), -1, 1)."""

    shift: np.ndarray  # (in,) float32: the normaliser's mean (0 without one)
    divisor: np.ndarray  # (in,) float32: std + eps as torch computes it in float32 (1 without one)
    clip: tuple  # (lo, hi); (-inf, inf) without a clip
    layers: tuple  # of Layer

    @property
    def in_size(self) -> int:
        return self.layers[0].weight.shape[1]

    @property
    def out_size(self) -> int:
        return self.layers[-1].weight.shape[0]

    @property
    def width(self) -> int:
        return max([self.in_size] + [layer.weight.shape[0] for layer in self.layers])


def extract(module, where: str = "policy") -> Network:
    """The network of a TorchScript policy (rsl-rl's exported actor: `obs_normalizer`, `mlp`,
    `deterministic_output`), read from its inlined graph op by op, so that exactly what it computes is kept:
    elementwise `sub`, `div` (and `clamp`) before the first `linear` (the normaliser), then `linear` layers, each
    optionally followed by one activation (elu, selu, relu, tanh, sigmoid), the output being the last of them.
    Constant subexpressions (std + eps) are folded with torch, in the module's precision. Anything else (another
    operation, a branch, a second input) is a ValueError."""

    def fail(msg):
        raise ValueError(f"{where}: the Warp inference does not understand this network: {msg} (inference='torch' "
                         "runs any TorchScript policy)")

    graph = module.inlined_graph
    inputs = list(graph.inputs())
    if len(inputs) != 2:
        fail(f"forward takes {len(inputs) - 1} inputs, not one observation tensor")
    values = {inputs[0].unique(): ("module", module)}  # value id -> ("module" | "const", object)
    current = inputs[1].unique()  # the activation flowing through the network
    activations = {current}
    pre, layers = [], []  # elementwise ops before the first linear; [weight, bias, activation, params]

    def const(v, kind):
        u = v.unique()
        if u in activations:
            fail(f"{kind} uses the network's input or an intermediate result twice (a branch)")
        if u not in values or values[u][0] != "const":
            fail(f"{kind} has an input that is not a constant ({v.type()})")
        return values[u][1]

    def tensor(v, kind):
        x = const(v, kind)
        if isinstance(x, torch.Tensor):
            if x.dtype != torch.float32:
                fail(f"{kind} with a {x.dtype} tensor")
            return x.detach().cpu()
        if isinstance(x, (int, float)) and not isinstance(x, bool):
            return torch.tensor(float(x), dtype=torch.float32)
        fail(f"{kind} with {x!r}")

    def unit(v, kind):
        if const(v, kind) != 1:
            fail(f"{kind} with alpha {const(v, kind)!r}")

    for node in graph.nodes():
        kind, outs, args = node.kind(), list(node.outputs()), list(node.inputs())
        if kind == "prim::Constant":
            values[outs[0].unique()] = ("const", outs[0].toIValue())
            continue
        if kind == "prim::GetAttr":
            base = values.get(args[0].unique())
            if base is None or base[0] != "module":
                fail("an attribute of something that is not a module")
            obj = getattr(base[1], node.s("name"))
            is_module = isinstance(obj, torch.nn.Module)
            values[outs[0].unique()] = ("module" if is_module else "const", obj)
            continue
        if len(outs) != 1:
            fail(f"operation {kind} with {len(outs)} outputs")
        if any(a.unique() in activations and a.unique() != current for a in args):
            fail(f"operation {kind} uses an earlier result again (a branch or a residual connection)")
        uses = [a.unique() == current for a in args]
        if not any(uses):  # a constant subexpression, e.g. std + eps
            if kind not in ("aten::add", "aten::sub", "aten::mul", "aten::div") or len(args) not in (2, 3):
                fail(f"operation {kind}")
            a, b = tensor(args[0], kind), tensor(args[1], kind)
            if len(args) == 3:
                unit(args[2], kind)
            values[outs[0].unique()] = ("const", getattr(torch, kind[6:])(a, b))
            continue
        if uses.index(True) != 0 or sum(uses) != 1:
            fail(f"operation {kind} whose first input is not the running activation")
        op = kind[6:].rstrip("_") if kind.startswith("aten::") else kind
        if op in ("sub", "add", "div", "clamp", "clip"):
            if layers:
                fail(f"elementwise {op} after the first linear layer")
            if op in ("sub", "add"):
                if len(args) != 3:
                    fail(f"{kind} with {len(args)} inputs")
                unit(args[2], kind)
                t = tensor(args[1], kind)
                pre.append(("sub", t if op == "sub" else -t))
            elif op == "div":
                if len(args) != 2:
                    fail(f"{kind} with a rounding mode")
                pre.append(("div", tensor(args[1], kind)))
            else:
                bounds = [const(a, kind) for a in args[1:]]
                if len(bounds) != 2 or not all(b is None or isinstance(b, (int, float)) for b in bounds):
                    fail(f"{kind} with bounds {bounds!r} (numbers expected)")
                pre.append(("clip", tuple((-np.inf, np.inf)[i] if b is None else float(np.float32(b))
                                          for i, b in enumerate(bounds))))  # as torch clamps float32
        elif op == "linear":
            w = tensor(args[1], kind)
            bias = const(args[2], kind)
            b = torch.zeros(w.shape[0]) if bias is None else tensor(args[2], kind)
            if w.dim() != 2 or b.shape != (w.shape[0],):
                fail(f"linear weight {tuple(w.shape)}, bias {tuple(b.shape)}")
            if layers and layers[-1][0].shape[0] != w.shape[1]:
                fail(f"linear layer of {w.shape[1]} inputs after one of {layers[-1][0].shape[0]} outputs")
            layers.append([w, b, "identity", (1.0, 1.0, 1.0)])
        elif op in ("elu", "selu", "relu", "tanh", "sigmoid"):
            if not layers or layers[-1][2] != "identity":
                fail(f"activation {op} not right after a linear layer")
            if op == "elu":
                if len(args) != 4:
                    fail(f"{kind} with {len(args)} inputs")
                params = tuple(float(const(a, kind)) for a in args[1:])
            elif len(args) != 1:
                fail(f"{kind} with {len(args)} inputs")
            else:
                params = _SELU if op == "selu" else (1.0, 1.0, 1.0)
            layers[-1][2:] = ["elu" if op == "selu" else op, params]
        else:
            fail(f"operation {kind}")
        current = outs[0].unique()
        activations.add(current)

    result = list(graph.outputs())
    if len(result) != 1 or result[0].unique() != current:
        fail("its output is not the last layer's")
    if not layers:
        fail("no linear layer")
    names = [p[0] for p in pre]
    if names not in ([], ["sub"], ["div"], ["sub", "div"], ["clip"], ["sub", "clip"], ["div", "clip"],
                     ["sub", "div", "clip"]):
        fail(f"normaliser {' then '.join(names)} (expected (x - mean) / (std + eps), then a clip)")
    n = layers[0][0].shape[1]
    parts = {"sub": np.zeros(n, np.float32), "div": np.ones(n, np.float32), "clip": (-np.inf, np.inf)}
    for name, t in pre:
        if name == "clip":
            parts[name] = t
            continue
        t = t.numpy()
        if t.size not in (1, n) or t.ndim > 2 or (t.ndim == 2 and t.shape[0] != 1):
            fail(f"normaliser {name} of shape {t.shape} for {n} inputs")
        parts[name] = np.broadcast_to(t.reshape(-1), (n,)).astype(np.float32)
    return Network(parts["sub"], parts["div"], tuple(parts["clip"]),
                   tuple(Layer(w.numpy().astype(np.float32), b.numpy().astype(np.float32), a, tuple(p))
                         for w, b, a, p in layers))


def _activate_np(x, activation, params):
    if activation == "elu":
        alpha, scale, input_scale = params
        return np.where(x > 0, scale * x, scale * alpha * np.expm1(x * input_scale))
    if activation == "relu":
        return np.maximum(x, 0.0)
    if activation == "tanh":
        return np.tanh(x)
    if activation == "sigmoid":
        return 0.5 * (1.0 + np.tanh(0.5 * x))  # 1 / (1 + exp(-x)), without overflow
    return x


def reference(net: Network, obs) -> np.ndarray:
    """The Warp inference's forward pass in float64 NumPy: (W, in) observations -> (W, out) actions in [-1, 1]."""
    x = np.asarray(obs, np.float64)
    x = np.clip((x - net.shift.astype(np.float64)) / net.divisor.astype(np.float64), *net.clip)
    for layer in net.layers:
        x = _activate_np(x @ layer.weight.astype(np.float64).T + layer.bias.astype(np.float64), layer.activation,
                         layer.params)
    return np.clip(x, -1.0, 1.0)


# ---------------------------------------------------------------------------------------------------------------
# Warp kernels

@wp.kernel
def _mlp_fused_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                      qdd: wp.array2d(dtype=wp.float32), moving: wp.array2d(dtype=wp.float32),
                      scales: wp.array2d(dtype=wp.float32), norm: wp.array2d(dtype=wp.float32), lo: float,
                      hi: float, weight: wp.array(dtype=lanes_vector), bias: wp.array(dtype=lanes_vector),
                      shape: wp.array2d(dtype=wp.int32), params: wp.array(dtype=wp.vec3),
                      h: wp.array3d(dtype=wp.float32), out: wp.array2d(dtype=wp.float32)):
    """Four worlds (4 g .. 4 g + 3; the last group repeats world W - 1) in one thread, the whole network: observe
    and normalise, every layer, clamp to [-1, 1]. Layer l (shape[l] = inputs, blocks of LANES outputs, weight
    offset, bias offset, activation): block b of its outputs sums weight[offset + i blocks + b] x[i] over the
    inputs i, LANES sums in one vector per world, each weight vector loaded once for the four worlds.
    h (W, 2, width): the layers' inputs and outputs, in turn."""
    g = wp.tid()
    last = q.shape[0] - 1
    w0 = wp.min(4 * g, last)
    w1 = wp.min(4 * g + 1, last)
    w2 = wp.min(4 * g + 2, last)
    w3 = wp.min(4 * g + 3, last)
    n = w3 - w0 + 1  # distinct worlds here: the repeated ones are summed along (in the same vector loop) but
    # neither activated nor stored
    observe_normalised(q, qd, qdd, moving, scales, norm, lo, hi, w0, h, 0)
    if n > 1:
        observe_normalised(q, qd, qdd, moving, scales, norm, lo, hi, w1, h, 0)
    if n > 2:
        observe_normalised(q, qd, qdd, moving, scales, norm, lo, hi, w2, h, 0)
    if n > 3:
        observe_normalised(q, qd, qdd, moving, scales, norm, lo, hi, w3, h, 0)
    src = int(0)
    for layer in range(shape.shape[0]):
        n_in = shape[layer, 0]
        blocks = shape[layer, 1]
        wo = shape[layer, 2]
        code = shape[layer, 4]
        p = params[layer]
        dst = 1 - src
        for b in range(blocks):
            a0 = bias[shape[layer, 3] + b]
            a1 = a0
            a2 = a0
            a3 = a0
            for i in range(n_in):
                v = weight[wo + i * blocks + b]
                a0 += v * h[w0, src, i]
                a1 += v * h[w1, src, i]
                a2 += v * h[w2, src, i]
                a3 += v * h[w3, src, i]
            for k in range(LANES):
                j = b * LANES + k
                h[w0, dst, j] = activate(a0[k], code, p)
                if n > 1:
                    h[w1, dst, j] = activate(a1[k], code, p)
                if n > 2:
                    h[w2, dst, j] = activate(a2[k], code, p)
                if n > 3:
                    h[w3, dst, j] = activate(a3[k], code, p)
        src = dst
    for j in range(out.shape[1]):
        out[w0, j] = wp.clamp(h[w0, src, j], -1.0, 1.0)
        if n > 1:
            out[w1, j] = wp.clamp(h[w1, src, j], -1.0, 1.0)
        if n > 2:
            out[w2, j] = wp.clamp(h[w2, src, j], -1.0, 1.0)
        if n > 3:
            out[w3, j] = wp.clamp(h[w3, src, j], -1.0, 1.0)


@wp.kernel
def _input_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                  qdd: wp.array2d(dtype=wp.float32), moving: wp.array2d(dtype=wp.float32),
                  scales: wp.array2d(dtype=wp.float32), norm: wp.array2d(dtype=wp.float32), lo: float, hi: float,
                  x: wp.array3d(dtype=wp.float32)):
    w = wp.tid()
    observe_normalised(q, qd, qdd, moving, scales, norm, lo, hi, w, x, 0)


@wp.kernel
def _layer_kernel(x: wp.array2d(dtype=wp.float32), weight_t: wp.array2d(dtype=wp.float32),
                  bias: wp.array(dtype=wp.float32), code: int, p: wp.vec3, last: int,
                  y: wp.array2d(dtype=wp.float32)):
    """One (world, unit) of one layer; weights transposed (in, out): neighbouring units read neighbouring words."""
    w, j = wp.tid()
    s = bias[j]
    for i in range(x.shape[1]):
        s += x[w, i] * weight_t[i, j]
    a = activate(s, code, p)
    if last != 0:
        a = wp.clamp(a, -1.0, 1.0)
    y[w, j] = a


class _WarpNetwork:
    """A `Network` as Warp arrays on `device`, evaluated by Warp kernels (see the module's docstring):
    `net(q, qd, qdd, moving) -> (W, out)`, the observation built in the first kernel."""

    def __init__(self, net: Network, scales, device, layout: str | None = None):
        self.net, self.device = net, wp.get_device(device)
        self.layout = layout or ("per_layer" if self.device.is_cuda else "fused")
        if self.layout not in LAYOUTS:
            raise ValueError(f"unknown layout {self.layout!r}; valid: {', '.join(LAYOUTS)}")
        f32 = lambda x, dtype=wp.float32: wp.array(np.ascontiguousarray(x, np.float32), dtype=dtype,  # noqa: E731
                                                   device=self.device)
        self.scales = f32(np.stack(scales))
        self.norm = f32(np.stack([net.shift, net.divisor]))
        self.lo, self.hi = float(net.clip[0]), float(net.clip[1])
        codes = [ACTIVATIONS[layer.activation] for layer in net.layers]
        params = [wp.vec3(*layer.params) for layer in net.layers]
        if self.layout == "fused":
            weights, biases, shape, wo, bo = [], [], [], 0, 0
            for layer, c in zip(net.layers, codes):
                n_out, n_in = layer.weight.shape
                blocks = -(-n_out // LANES)
                wt = np.zeros((n_in, blocks * LANES), np.float32)  # (in, padded out): zeros beyond n_out
                wt[:, :n_out] = layer.weight.T
                b = np.zeros(blocks * LANES, np.float32)
                b[:n_out] = layer.bias
                weights.append(wt.reshape(n_in * blocks, LANES))
                biases.append(b.reshape(blocks, LANES))
                shape.append([n_in, blocks, wo, bo, c])
                wo, bo = wo + n_in * blocks, bo + blocks
            self.weight = f32(np.concatenate(weights), lanes_vector)
            self.bias = f32(np.concatenate(biases), lanes_vector)
            self.shape = wp.array(np.asarray(shape, np.int32), dtype=wp.int32, device=self.device)
            self.params = wp.array(params, dtype=wp.vec3, device=self.device)
            self.width = max([net.in_size] + [s[1] * LANES for s in shape])
        else:
            self.layers = [(f32(layer.weight.T), f32(layer.bias), c, p)
                           for layer, c, p in zip(net.layers, codes, params)]
        self._launches = {}  # W -> recorded launches (replayed with this call's arrays: less Python per call)
        self._no_moving = {}

    def arrays(self) -> NetworkArrays:
        """The fused layout's arrays, as the learned-backup shield's fused rollout reads them."""
        if self.layout != "fused":
            raise ValueError("the network's arrays for a fused rollout come from the fused layout")
        return NetworkArrays(self.weight, self.bias, self.shape, self.params, self.scales, self.norm, self.lo,
                             self.hi, self.width, self.net.in_size, self.net.out_size)

    def _record(self, q, qd, qdd, moving, out):
        W, d = q.shape[0], self.device
        common = [q, qd, qdd, moving, self.scales, self.norm, self.lo, self.hi]
        if self.layout == "fused":
            h = wp.empty((W, 2, self.width), dtype=wp.float32, device=d)
            return [wp.launch(_mlp_fused_kernel, dim=(W + 3) // 4,
                              inputs=common + [self.weight, self.bias, self.shape, self.params, h], outputs=[out],
                              device=d, record_cmd=True)], [h]
        x = wp.empty((W, 1, self.net.in_size), dtype=wp.float32, device=d)
        cmds, scratch = [wp.launch(_input_kernel, dim=W, inputs=common, outputs=[x], device=d, record_cmd=True)], [x]
        x = x.reshape((W, self.net.in_size))
        for k, (weight_t, bias, code, p) in enumerate(self.layers):
            last = k == len(self.layers) - 1
            y = out if last else wp.empty((W, weight_t.shape[1]), dtype=wp.float32, device=d)
            cmds.append(wp.launch(_layer_kernel, dim=y.shape, inputs=[x, weight_t, bias, code, p, int(last)],
                                  outputs=[y], device=d, record_cmd=True))
            scratch.append(x)
            x = y
        return cmds, scratch

    def __call__(self, q, qd, qdd, moving) -> wp.array:
        W, J = q.shape
        if moving is None:
            if W not in self._no_moving:
                self._no_moving[W] = wp.zeros((W, 0), dtype=wp.float32, device=self.device)
            moving = self._no_moving[W]
        if 3 * J + moving.shape[1] != self.net.in_size:
            raise ValueError(f"backup policy: {3 * J + moving.shape[1]} observations, the network takes "
                             f"{self.net.in_size}")
        out = wp.empty((W, self.net.out_size), dtype=wp.float32, device=self.device)  # never shared between calls
        if W not in self._launches:
            self._launches[W] = self._record(q, qd, qdd, moving, out)  # (launches, the scratch arrays they use)
        cmds = self._launches[W][0]
        first, last = cmds[0], cmds[-1]
        for i, a in enumerate((q, qd, qdd, moving)):
            first.set_param_at_index(i, a)
        last.set_param_at_index(len(last.kernel.adj.args) - 1, out)
        for cmd in cmds:
            cmd.launch()
        return out


# ---------------------------------------------------------------------------------------------------------------


class BackupPolicy:
    """`policy(q, qd, qdd, obstacles) -> action` (W, J) in [-1, 1], deterministic. `inference`: "torch" (the
    TorchScript module) or "warp" (its network in Warp kernels; `layout` picks the kernels, default by device)."""

    def __init__(self, path, scene, inference: str = "torch", layout: str | None = None):
        from benchmark.training import policy_file
        from scenes.arrays import share_torch_stream

        self.inference = check_inference(inference)
        self.path = Path(path) if path else default_policy(scene.name)
        if not self.path.is_file():
            raise ValueError(f"learned_backup: no backup policy file {self.path} for scene {scene.name} (train one: "
                             f"python -m benchmark.training --scene {scene.name} --task backup --shield kinematic "
                             "--episode-seconds 2)")
        share_torch_stream(scene.device)
        self.device = scene.device
        torch_device = "cpu" if not scene.device.is_cuda else f"cuda:{scene.device.ordinal}"
        self.module, self.meta = policy_file.load(self.path, torch_device)
        J = scene.num_joints
        blocks = [("q", J), ("qd", J), ("qdd", J)]
        if scene.moving is not None:
            blocks.append(("moving", scene.moving.observation_size))
        # a backup trained with EnvConfig.backup_observation "relative" also observes each robot capsule's vector to
        # the nearest rigid moving obstacle (benchmark.envs.relative), built here from the poses asked about
        self.scene = scene
        self.relative = None
        if relative.BLOCK in [name for name, _ in self.meta["observation_layout"]["blocks"]]:
            self.relative = relative.RelativeObservation(scene)
            blocks.append((relative.BLOCK, self.relative.size))
            if self.inference == "warp":
                raise ValueError(f"backup policy file {self.path}: it observes the vectors to the moving obstacles "
                                 "(benchmark.envs.relative), which the Warp inference does not build; use "
                                 "inference='torch'")
        layout_ = {"scene": scene.name, "joints": list(scene.limits.names), "task": "backup", "targets": None,
                   "blocks": blocks}
        policy_file.check_layout(self.meta, layout_, f"backup policy file {self.path}")
        self.dt = float(self.meta["dt"])
        scales = kernels.observation_scales(scene.limits)
        self.network = None
        self._in_size, self._out_size, self._scale_rows, self._arrays = sum(n for _, n in blocks), J, scales, None
        if self.inference == "warp":
            self.network = _WarpNetwork(self._extract(), scales, self.device, layout)
        f32 = lambda x: wp.array(np.asarray(x, np.float32), device=self.device)  # noqa: E731
        self._scales = [f32(x) for x in scales]
        self._no_targets = None
        self._obs = None

    def network_arrays(self) -> NetworkArrays:
        """The network as Warp arrays for the learned-backup shield's fused rollout (`LearnedBackupConfig.rollout =
        "fused"`), read out of the policy file whatever `inference` is (a network `extract` does not understand is
        a ValueError)."""
        if self.relative is not None:
            raise ValueError(f"backup policy file {self.path}: it observes the vectors to the moving obstacles "
                             "(benchmark.envs.relative), which the fused rollout does not build; use rollout='loop'")
        if self._arrays is None:
            network = self.network
            if network is None or network.layout != "fused":
                net = network.net if network is not None else self._extract()
                network = _WarpNetwork(net, self._scale_rows, self.device, "fused")
            self._arrays = network.arrays()
        return self._arrays

    def _extract(self) -> Network:
        net = extract(self.module, f"backup policy file {self.path}")
        if net.in_size != self._in_size or net.out_size != self._out_size:
            raise ValueError(f"backup policy file {self.path}: a network of {net.in_size} inputs and "
                             f"{net.out_size} outputs, the scene has {self._in_size} observations and "
                             f"{self._out_size} joints")
        return net

    def observe(self, q, qd, qdd, obstacles, capsules=None, sample: int = 0) -> wp.array:
        """The backup task's observation of joint states q, qd, qdd (W, J) and the obstacles' observation (W, size).
        A relative policy also needs the rigid moving capsules (p0, p1, radius), each (W, S, M), of which time
        `sample` is taken; None: the scene's obstacles where they are now."""
        W = q.shape[0]
        extra = 0 if self.relative is None else self.relative.size
        if self._obs is None or self._obs.shape[0] != W:
            size = 3 * q.shape[1] + (obstacles.shape[1] if obstacles is not None else 0) + extra
            self._obs = wp.empty((W, size), dtype=wp.float32, device=self.device)
            self._no_targets = wp.zeros((W, 0), dtype=wp.vec3, device=self.device)
            self._no_moving = wp.zeros((W, 0), dtype=wp.float32, device=self.device)
        wp.launch(kernels.observe_kernel, dim=W,
                  inputs=[q, qd, qdd, *self._scales, self._no_targets, self._no_targets,
                          self._no_moving if obstacles is None else obstacles],
                  outputs=[self._obs], device=self.device)
        if self.relative is not None:
            if capsules is None:
                if W != self.scene.num_worlds:
                    raise ValueError(f"backup policy file {self.path}: {W} states but the scene's obstacles are in "
                                     f"{self.scene.num_worlds} worlds; pass the moving capsules for each state")
                capsules, sample = self.scene.moving.rigid_capsules_now(1), 0
            self.relative.write(q, capsules, self._obs, self._obs.shape[1] - extra, sample)
        return self._obs

    def __call__(self, q, qd, qdd, obstacles, capsules=None, sample: int = 0) -> wp.array:
        if self.network is not None:  # the observation is built in the network's first kernel
            return self.network(q, qd, qdd, obstacles)
        obs = self.observe(q, qd, qdd, obstacles, capsules, sample)
        with torch.inference_mode():
            action = self.module(wp.to_torch(obs)).clamp(-1.0, 1.0).contiguous()
        return wp.from_torch(action)
