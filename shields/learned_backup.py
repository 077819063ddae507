"""The learned-backup shield (thesis section 4.6): before the task policy's action is executed, simulate it in
the background followed by N steps of a learned backup policy, with the moving obstacles as the environment
forecasts them; where that rollout comes closer than the safety distance to anything (self, static, moving), the
backup policy's action is executed instead (the thesis' Fig. 4.2 with a learned backup).

For all worlds at once: the rollout's N + 1 steps are batched over worlds (the kinematic mapping, chapter 3,
moves the setpoints; the backup policy's inference runs on the scene's device inside the loop over the N + 1
steps), and the distances of every checked pose of every step are computed in one launch. N = 0 checks only the
candidate step. The check rate is `samples` per step (3 per 0.1 s: the thesis' 100 Hz).

The backup policy and the forecasts come from the layer above, as data: `backup(q, qd, qdd, obstacles) -> action`
(W, J) (`benchmark.agents.backup.BackupPolicy`: a policy trained on the backup task, eq. 4.11), and
`shield.forecast`, a `scenes.obstacles.Forecast` of N + 1 steps that the environment sets before every decision.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from shields.base import ShieldConfig, ShieldResult, accept_every_start
from shields.kinematic.shield import KinematicShield

wp.set_module_options({"enable_backward": False})

FORECASTS = ("deterministic", "stochastic")


@dataclasses.dataclass(frozen=True)
class LearnedBackupConfig(ShieldConfig):
    policy: str = ""  # the backup policy's file (`python -m benchmark.training --task backup`); "" : the scene's
    horizon: int = 20  # N: backup steps simulated after the candidate step (Tables 4.8-4.10)
    samples: int = 3  # checked poses per step (t = dt k / samples, k = 1..samples)
    safety_distance: float = 0.01  # m, as the braking shield's: it also covers the gaps between checked samples
    forecast: str = "deterministic"  # the obstacles' true future, or one sampled future ("stochastic")
    inference: str = "torch"  # the backup policy's network: its TorchScript module, or in Warp kernels ("warp")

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
        qdd_task = self.kinematic.next_acceleration(action, q, qd, qdd)
        cur, qdd_next = (q, qd, qdd), qdd_task
        for i in range(N + 1):
            if i > 0:  # a backup step: the policy's action where the rollout stands, the obstacles forecast there
                a = self.backup(*cur, f.observations[i])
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
