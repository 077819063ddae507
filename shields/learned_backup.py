"""The learned-backup shield (thesis section 4.6): before the task policy's action is executed, simulate it in
the background followed by N steps of a learned backup policy, with the moving obstacles as the environment
forecasts them; where that rollout comes closer than the safety distance to anything (self, static, moving), the
backup policy's action is executed instead (the thesis' Fig. 4.2 with a learned backup).

For all worlds at once: the rollout's N + 1 steps run for every world in one launch (the kinematic mapping,
chapter 3, moves the setpoints; the backup policy's network is evaluated inside the same kernel, on the scene's
device), and the distances of every checked pose of every step are computed in one launch after it. N = 0 checks
only the candidate step. The check rate is `samples` per step (3 per 0.1 s: 30 Hz, where the thesis
checks at 100 Hz, section 4.5.3; the safety distance covers the gaps between checks).

The backup policy and the forecasts come from the layer above, as data: `backup(q, qd, qdd, obstacles, capsules=None,
sample=0) -> action` (W, J) (`benchmark.agents.backup.BackupPolicy`: a policy trained on the backup task, eq. 4.11;
`capsules`, `sample`: the forecast's rigid moving capsules and the index of the check at the step's start, for a
policy that observes where they are; None: where they are now), and
`shield.forecast`, a `scenes.obstacles.Forecast` of N + 1 steps that the environment sets before every decision.

Two ways to run the N + 1 steps (`LearnedBackupConfig.rollout`):
- "loop" (the default): a Python loop over the steps, each step a few batched launches (the backup policy's inference, torch
  or Warp as `inference` says, `kinematic.next_acceleration`, `interpolate`, a copy, `step`): 5 N + 3 launches.
- "fused": one launch (`_fused_rollout_kernel`), one thread per world running all N + 1 steps: the mapping of the
  action to the next acceleration (eq. 3.5, `map_action` of `shields.kinematic.kernels`), the checked poses
  (`substep`), the backup policy's observation (`observe_normalised`: `benchmark.envs.kernels.observe_kernel`'s
  expressions; the obstacles' part is the forecast's `observations[i]`), its network (`mlp_forward`, the arrays
  of `NetworkArrays`, built by the backup policy from its TorchScript file whatever its `inference`), the clamp to
  [-1, 1], and the constant-jerk step. A thread per world, because the steps of one world are sequential (each
  step's action depends on where the previous one ended) and the worlds are independent: at 4096 and more
  worlds that fills a GPU, and on a CPU Warp runs a launch's threads one after another anyway, so one launch saves
  the 5 N + 2 other launches' Python and dispatch. The network's hidden activations live in a global scratch
  array (W, 2, width), the rolled-out state in (3, W, J), allocated once per world count.
The distances of the checked poses are one launch after either (`scene.distances`). The fused rollout checks the
same poses as the loop with inference="warp", bit for bit (tests/test_learned_backup.py); with inference="torch"
the loop's network differs from the Warp one in the last bits (MKL's sums), which long rollouts may amplify
(`inference` then only decides the backup action the shield executes, `filter`). A network the Warp inference does
not understand (`benchmark.agents.backup.extract`) needs rollout="loop" with inference="torch".

Measured on this project's 2-core CPU, shared with other jobs (`shieldbench perf learned-backup --horizons 20
--worlds 1,64 --inference torch,warp --rollout loop,fused --repeats 5`, one torch thread, medians of 5 alternating
repeats, the environment's whole decision step): space, one world 14.7 -> 6.6 ms per decision (torch), 12.5 -> 6.1
ms (warp); 64 worlds 31.3 -> 26.4 and 30.1 -> 25.7 ms; ball about the same; human one world 23.4 -> 14.8 and
20.8 -> 14.9 ms, 64 worlds 53.0 -> 51.8 and 57.9 -> 49.4 ms. The rollout alone (`run_rollout`, space, N = 20, warp):
6.3 -> 0.49 ms at one world, 31.7 -> 24.9 ms at 64 (there the fused kernel takes 15 ms, the distances 9 ms). The default stays
"loop" all the same: every stored learned-backup result (leaderboard rows, Tables 4.8-4.10, the risk datasets'
labels) was computed with it, a fused rollout with inference="torch" differs from it in the last bits, which long
rollouts amplify (so the rows would change), and the fused kernel is not measured on a GPU yet (a thread per world:
W threads, each running the whole network and 7 x (N + 1) joint mappings one after another; the loop's launches
spread them over (world, joint) and (world, unit) threads). rollout="fused" is a result configuration of its own
(`EnvConfig.identity` leaves the field out only at "loop"); measure it on a GPU with `--rollout loop,fused`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from scenes.arrays import as_warp
from shields.base import ShieldConfig, ShieldResult, accept_every_start
from shields.kinematic.kernels import kernels_for
from shields.kinematic.shield import KinematicShield

wp.set_module_options({"enable_backward": False})

FORECASTS = ("deterministic", "stochastic")
ROLLOUTS = ("loop", "fused")  # see the module's docstring

_K = kernels_for(wp.float32)  # the kinematic mapping's functions (the shield's arrays are float32)
_Joint = _K.Joint
_map_action = _K.map_action
_substep = _K.substep
_step_position = _K.step_position
_step_velocity = _K.step_velocity


@dataclasses.dataclass(frozen=True)
class LearnedBackupConfig(ShieldConfig):
    policy: str = ""  # the backup policy's file (`python -m benchmark.training --task backup`); "" : the scene's
    horizon: int = 20  # N: backup steps simulated after the candidate step (Tables 4.8-4.10)
    samples: int = 3  # checked poses per step (t = dt k / samples, k = 1..samples)
    safety_distance: float = 0.01  # m, as the braking shield's: it also covers the gaps between checked samples
    forecast: str = "deterministic"  # the obstacles' true future, or one sampled future ("stochastic")
    inference: str = "torch"  # the backup policy's network: its TorchScript module, or in Warp kernels ("warp")
    rollout: str = "loop"  # the N + 1 steps as a Python loop of batched launches, or in one launch ("fused")

    def __post_init__(self):
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 0:
            raise ValueError(f"horizon must be an integer >= 0 (backup steps after the candidate), got "
                             f"{self.horizon!r}")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise ValueError(f"samples must be a positive integer, got {self.samples!r}")
        if not (isinstance(self.safety_distance, (int, float)) and np.isfinite(self.safety_distance)
                and self.safety_distance >= 0):
            raise ValueError(f"safety_distance must be a distance >= 0 m, got {self.safety_distance!r}")
        if self.forecast not in FORECASTS:
            raise ValueError(f"unknown forecast {self.forecast!r}; valid: {', '.join(FORECASTS)}")
        if self.inference not in ("torch", "warp"):
            raise ValueError(f"unknown inference {self.inference!r}; valid: torch, warp")
        if self.rollout not in ROLLOUTS:
            raise ValueError(f"unknown rollout {self.rollout!r}; valid: {', '.join(ROLLOUTS)} (fused: the N + 1 "
                             "steps in one Warp launch, the backup policy's network read out of its file whatever "
                             "the inference)")


# ---------------------------------------------------------------------------------------------------------------
# The backup policy's network as Warp functions, one world at a time (also used by `benchmark.agents.backup`'s
# inference kernels, which the layer above builds on them)

LANES = 16  # output units per step of a layer: one 16-wide vector of sums (SIMD on the CPU)
lanes_vector = wp.types.vector(length=LANES, dtype=wp.float32)


@dataclasses.dataclass(frozen=True)
class NetworkArrays:
    """A backup policy's network (an MLP: normaliser, Linear layers, activations) as Warp arrays, as `mlp_forward`
    reads them (built by `benchmark.agents.backup`): layer l has shape[l] = (inputs, blocks of LANES outputs,
    weight offset, bias offset, activation code); block b of its outputs is bias[bias offset + b] + the sum over
    inputs i of weight[weight offset + i blocks + b] x[i] (outputs padded with zero weights to whole blocks)."""

    weight: wp.array  # (rows,) lanes_vector
    bias: wp.array  # (blocks,) lanes_vector
    shape: wp.array  # (layers, 5) int32
    params: wp.array  # (layers,) vec3: ELU's alpha, scale, input scale
    scales: wp.array  # (4, J) float32: position mid, 1 / half range, 1 / v_max, 1 / a_max (observe_kernel's)
    norm: wp.array  # (2, inputs) float32: the normaliser's shift and divisor
    lo: float  # the normaliser's clip
    hi: float
    width: int  # the widest layer (inputs or padded outputs): the scratch's last dimension
    in_size: int
    out_size: int


@wp.func
def activate(x: float, code: int, p: wp.vec3):
    """Activation `code` (identity 0, ELU/SELU 1, ReLU 2, tanh 3, sigmoid 4) of x; p: ELU's parameters."""
    y = x
    if code == 1:  # ELU: scale x, or scale alpha (exp(input_scale x) - 1)
        if x > 0.0:
            y = p[1] * x
        else:
            y = p[1] * p[0] * (wp.exp(x * p[2]) - 1.0)
    elif code == 2:
        y = wp.max(x, 0.0)
    elif code == 3:
        y = wp.tanh(x)
    elif code == 4:
        y = 1.0 / (1.0 + wp.exp(-x))
    return y


@wp.func
def observe_normalised(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                       qdd: wp.array2d(dtype=wp.float32), moving: wp.array2d(dtype=wp.float32),
                       scales: wp.array2d(dtype=wp.float32), norm: wp.array2d(dtype=wp.float32), lo: float,
                       hi: float, w: int, x: wp.array3d(dtype=wp.float32), k: int):
    """x[w, k, :] = the backup policy's normalised observation: `benchmark.envs.kernels.observe_kernel`'s (the same
    float32 expressions; scales rows: position mid, 1 / half range, 1 / v_max, 1 / a_max; no targets in the
    backup task), then clip((obs - norm[0]) / norm[1], lo, hi)."""
    n = q.shape[1]
    for j in range(n):
        x[w, k, j] = wp.clamp(((q[w, j] - scales[0, j]) * scales[1, j] - norm[0, j]) / norm[1, j], lo, hi)
        x[w, k, n + j] = wp.clamp((qd[w, j] * scales[2, j] - norm[0, n + j]) / norm[1, n + j], lo, hi)
        x[w, k, 2 * n + j] = wp.clamp((qdd[w, j] * scales[3, j] - norm[0, 2 * n + j]) / norm[1, 2 * n + j], lo, hi)
    for i in range(moving.shape[1]):
        x[w, k, 3 * n + i] = wp.clamp((moving[w, i] - norm[0, 3 * n + i]) / norm[1, 3 * n + i], lo, hi)


@wp.func
def dense_block(weight: wp.array(dtype=lanes_vector), bias: wp.array(dtype=lanes_vector),
                shape: wp.array2d(dtype=wp.int32), layer: int, b: int, h: wp.array3d(dtype=wp.float32), w: int,
                src: int):
    """Block b (LANES outputs) of layer `layer`'s sums for world w, before the activation: the bias plus the
    weights times the layer's inputs h[w, src, :]."""
    blocks = shape[layer, 1]
    wo = shape[layer, 2]
    acc = bias[shape[layer, 3] + b]
    for i in range(shape[layer, 0]):
        acc += weight[wo + i * blocks + b] * h[w, src, i]
    return acc


@wp.func
def mlp_forward(weight: wp.array(dtype=lanes_vector), bias: wp.array(dtype=lanes_vector),
                shape: wp.array2d(dtype=wp.int32), params: wp.array(dtype=wp.vec3), h: wp.array3d(dtype=wp.float32),
                w: int):
    """Every layer for world w, from its normalised observation in h[w, 0, :]; h[w, 0] and h[w, 1] hold the
    layers' inputs and outputs in turn. Returns the slot (0 or 1) that holds the network's output (unclamped)."""
    src = int(0)
    for layer in range(shape.shape[0]):
        code = shape[layer, 4]
        p = params[layer]
        dst = 1 - src
        for b in range(shape[layer, 1]):
            acc = dense_block(weight, bias, shape, layer, b, h, w, src)
            for k in range(LANES):
                h[w, dst, b * LANES + k] = activate(acc[k], code, p)
        src = dst
    return src


# ---------------------------------------------------------------------------------------------------------------
# The rollout's kernels


@wp.kernel
def _fused_rollout_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                          qdd: wp.array2d(dtype=wp.float32), action: wp.array2d(dtype=wp.float32),
                          joints: wp.array(dtype=_Joint), dt: wp.float32, samples: int,
                          observations: wp.array3d(dtype=wp.float32), weight: wp.array(dtype=lanes_vector),
                          bias: wp.array(dtype=lanes_vector), shape: wp.array2d(dtype=wp.int32),
                          params: wp.array(dtype=wp.vec3), scales: wp.array2d(dtype=wp.float32),
                          norm: wp.array2d(dtype=wp.float32), lo: float, hi: float,
                          state: wp.array3d(dtype=wp.float32), h: wp.array3d(dtype=wp.float32),
                          poses: wp.array3d(dtype=wp.float32), qdd_task: wp.array2d(dtype=wp.float32)):
    """World w's whole rollout (see the module's docstring): the candidate step (`action`), then one backup step
    per further row of `observations` (N + 1, W, M): observe, the network, clamp, map (eq. 3.5), the checked
    poses at t = dt k / samples, k = 1..samples, into poses[w, i samples + k - 1], the constant-jerk step.
    state (3, W, J): the rolled-out q, qd, qdd; h (W, 2, width): the network's scratch."""
    w = wp.tid()
    J = q.shape[1]
    cur_q = state[0]
    cur_qd = state[1]
    cur_qdd = state[2]
    for j in range(J):
        cur_q[w, j] = q[w, j]
        cur_qd[w, j] = qd[w, j]
        cur_qdd[w, j] = qdd[w, j]
    for i in range(observations.shape[0]):
        out = int(0)
        if i > 0:  # a backup step: the policy's action where the rollout stands, the obstacles forecast there
            observe_normalised(cur_q, cur_qd, cur_qdd, observations[i], scales, norm, lo, hi, w, h, 0)
            out = mlp_forward(weight, bias, shape, params, h, w)
        for j in range(J):
            p = cur_q[w, j]
            v = cur_qd[w, j]
            a = cur_qdd[w, j]
            m = float(0.0)
            if i == 0:
                m = action[w, j]
            else:
                m = wp.clamp(h[w, out, j], -1.0, 1.0)
            a1, a_lo, a_hi, code = _map_action(m, p, v, a, joints[j])
            if i == 0:
                qdd_task[w, j] = a1
            for k in range(samples):
                pk, vk, ak = _substep(p, v, a, a1, dt, k, samples)
                poses[w, i * samples + k, j] = pk
            cur_q[w, j] = _step_position(p, v, a, a1, dt)
            cur_qd[w, j] = _step_velocity(v, a, a1, dt)
            cur_qdd[w, j] = a1


@wp.kernel
def _put_kernel(src: wp.array3d(dtype=wp.float32), offset: int, dst: wp.array3d(dtype=wp.float32)):
    w, s, j = wp.tid()
    dst[w, offset + s, j] = src[w, s, j]


@wp.kernel
def _unsafe_kernel(dist: wp.array3d(dtype=wp.float32), safety: float, unsafe: wp.array(dtype=wp.int32),
                   closest: wp.array(dtype=wp.float32)):
    """Per world: the rollout's closest distance over every checked pose and category; unsafe below `safety`
    (a distance that is not a number is unsafe: fail closed)."""
    w = wp.tid()
    best = float(1.0e9)
    bad = int(0)
    for s in range(dist.shape[1]):
        for c in range(3):
            d = dist[w, s, c]
            if wp.isnan(d):
                bad = 1
            else:
                best = wp.min(best, d)
    if best < safety:
        bad = 1
    unsafe[w] = bad
    closest[w] = best


@wp.kernel
def _choose_kernel(unsafe: wp.array(dtype=wp.int32), action: wp.array2d(dtype=wp.float32),
                   qdd_task: wp.array2d(dtype=wp.float32), backup: wp.array2d(dtype=wp.float32),
                   qdd_backup: wp.array2d(dtype=wp.float32), executed: wp.array2d(dtype=wp.float32),
                   qdd_next: wp.array2d(dtype=wp.float32)):
    w, j = wp.tid()
    if unsafe[w] != 0:
        executed[w, j] = backup[w, j]
        qdd_next[w, j] = qdd_backup[w, j]
    else:
        executed[w, j] = action[w, j]
        qdd_next[w, j] = qdd_task[w, j]


class LearnedBackupShield:
    """See the module's docstring. `forecast` must be set (by the environment) before each `filter`."""

    name = "learned_backup"
    penalty = None
    needs_forecast = True
    reports_min_distance = True  # ShieldResult.info["min_distance"]: the rollout's closest distance

    def __init__(self, scene, dt: float = 0.1, config: LearnedBackupConfig | None = None, backup=None):
        if backup is None:
            raise ValueError("learned_backup: no backup policy (build the shield through benchmark.registry, which "
                             "loads the config's policy file)")
        self.scene, self.dt = scene, float(dt)
        self.config = config or LearnedBackupConfig()
        self.device = scene.device
        self.backup = backup
        self.kinematic = KinematicShield(scene.limits, self.dt, device=self.device, dtype=np.float32)
        self.forecast = None
        self.network = None  # NetworkArrays, for the fused rollout
        self._scratch = {}  # W -> (state (3, W, J), network scratch (W, 2, width)) of the fused rollout
        if self.config.rollout == "fused":
            arrays = getattr(backup, "network_arrays", None)
            if arrays is None:
                raise ValueError("learned_backup: rollout='fused' needs a backup policy that gives its network as "
                                 "Warp arrays (`network_arrays()`, as benchmark.agents.backup.BackupPolicy does); "
                                 f"{type(backup).__name__} does not (use rollout='loop')")
            self.network = arrays()
            J = scene.num_joints
            if self.network.out_size != J or self.network.in_size < 3 * J:
                raise ValueError(f"learned_backup: the backup policy's network has {self.network.in_size} inputs and "
                                 f"{self.network.out_size} outputs; the scene has {J} joints")

    def forecast_request(self) -> tuple[int, int, bool]:
        """What `forecast` must hold for a decision: (steps, samples per step, deterministic)."""
        cfg = self.config
        return cfg.horizon + 1, cfg.samples, cfg.forecast == "deterministic"

    def reset(self, q, qd=None, qdd=None, worlds=None):
        pass  # any start within the limits (the environment keeps its sampling margins to every obstacle)

    def accepts_start(self, q, worlds=None) -> np.ndarray:
        return accept_every_start(q, worlds)

    def rollout(self, state, action) -> dict:
        """The background rollout: the candidate step, then N backup steps. Returns the checked poses
        (W, (N + 1) samples, J), their distances (scenes.Distances), the candidate's next acceleration, and per
        world `unsafe` and the rollout's `closest` distance."""
        cfg, f = self.config, self.forecast
        q, qd, qdd = state
        W, J = q.shape
        n, N = cfg.samples, cfg.horizon
        if f is None or f.steps != N + 1 or f.samples != n:
            raise ValueError(f"learned_backup: needs a forecast of {N + 1} steps with {n} samples each for this "
                             f"decision, got {None if f is None else (f.steps, f.samples)} (the environment sets "
                             "shield.forecast before every step)")
        poses = wp.empty((W, (N + 1) * n, J), dtype=wp.float32, device=self.device)
        if cfg.rollout == "fused":
            qdd_task = self._fused(q, qd, qdd, action, f.observations, poses)
        else:
            qdd_task = self.kinematic.next_acceleration(action, q, qd, qdd)
            cur, qdd_next = (q, qd, qdd), qdd_task
            for i in range(N + 1):
                if i > 0:  # a backup step: the policy's action where the rollout stands, the obstacles forecast there
                    a = self.backup(*cur, f.observations[i], capsules=f.capsules, sample=i * n - 1)
                    qdd_next = self.kinematic.next_acceleration(a, *cur)
                qs = self.kinematic.interpolate(*cur, qdd_next, n)[0]
                wp.launch(_put_kernel, dim=qs.shape, inputs=[qs, i * n], outputs=[poses], device=self.device)
                if i < N:
                    cur = self.kinematic.step(*cur, qdd_next)
        distances = self.scene.distances(poses, human_q=f.human_q, moving=f.capsules)
        unsafe = wp.empty(W, dtype=wp.int32, device=self.device)
        closest = wp.empty(W, dtype=wp.float32, device=self.device)
        wp.launch(_unsafe_kernel, dim=W, inputs=[distances.distance, float(cfg.safety_distance)],
                  outputs=[unsafe, closest], device=self.device)
        return {"poses": poses, "distances": distances, "qdd_task": qdd_task, "unsafe": unsafe, "closest": closest}

    def _fused(self, q, qd, qdd, action, observations, poses) -> wp.array:
        """The fused rollout (one launch) into `poses`; returns the candidate's next acceleration (W, J)."""
        W, J = q.shape
        q, qd, qdd, action = (as_warp(x, name, np.float32, self.device, J)[0]
                              for x, name in ((q, "q"), (qd, "qd"), (qdd, "qdd"), (action, "action")))
        net = self.network
        if observations.shape[1] != W or 3 * J + observations.shape[2] != net.in_size:
            raise ValueError(f"learned_backup: forecast observations of shape {tuple(observations.shape)} for {W} "
                             f"worlds; the backup policy's network takes {net.in_size - 3 * J} obstacle inputs")
        if W not in self._scratch:
            self._scratch[W] = (wp.empty((3, W, J), dtype=wp.float32, device=self.device),
                                wp.empty((W, 2, net.width), dtype=wp.float32, device=self.device))
        state, h = self._scratch[W]
        qdd_task = wp.empty((W, J), dtype=wp.float32, device=self.device)
        wp.launch(_fused_rollout_kernel, dim=W,
                  inputs=[q, qd, qdd, action, self.kinematic.joints, float(self.dt), int(self.config.samples),
                          observations, net.weight, net.bias, net.shape, net.params, net.scales, net.norm,
                          net.lo, net.hi, state, h],
                  outputs=[poses, qdd_task], device=self.device)
        return qdd_task

    def filter(self, state, action) -> ShieldResult:
        """The executed action: the task policy's where its rollout stays safe, the backup policy's elsewhere.

        info: `min_distance` (the rollout's closest distance per world)."""
        roll = self.rollout(state, action)
        q, qd, qdd = state
        backup = self.backup(q, qd, qdd, self.forecast.observations[0])
        qdd_backup = self.kinematic.next_acceleration(backup, q, qd, qdd)
        executed, qdd_next = wp.empty_like(qdd_backup), wp.empty_like(qdd_backup)
        wp.launch(_choose_kernel, dim=q.shape,
                  inputs=[roll["unsafe"], action, roll["qdd_task"], backup, qdd_backup],
                  outputs=[executed, qdd_next], device=self.device)
        self.forecast = None  # one forecast per decision: a stale one is never used twice
        return ShieldResult(executed, roll["unsafe"], qdd_next, {"min_distance": roll["closest"]})
