"""The risk shield (thesis chapter 5, eq. 5.2): a risk network predicts, for every world at once, the probability
q_hat that the task policy's action followed by the learned backup would collide; where q_hat exceeds the
threshold q_Th the backup policy's action is executed instead:

    a_t = a_T  if q_hat <= q_Th,  a_B otherwise                                                      (5.2)

The variant decides what the network reads (section 5.4): A the state and the action (the action-based network);
B1 the state now, B2a the robot's next state from the kinematic mapping with the obstacles now, B2b the next
state with the obstacles' forecast (the state-based network). Compliance is encouraged, not guaranteed: the
network can be wrong (the thesis' trade-off, set by q_Th; `benchmark.risk.study.calibrate` picks q_Th for a
requested initial adjustment rate).

The network, the backup policy and the forecasts come from the layer above, as data: `estimator(now, action,
after) -> q_hat` (W,) (`benchmark.risk.network.RiskEstimator`), `backup(q, qd, qdd, obstacles) -> action`
(`benchmark.agents.backup.BackupPolicy`), and `shield.forecast` (`scenes.obstacles.Forecast`, the obstacles at t
and, for B2b, at t + 1), which the environment sets before every decision.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

from shields.base import ShieldConfig, ShieldResult, accept_every_start
from shields.kinematic.shield import KinematicShield

wp.set_module_options({"enable_backward": False})

VARIANTS = ("A", "B1", "B2a", "B2b")


@dataclasses.dataclass(frozen=True)
class RiskConfig(ShieldConfig):
    variant: str = "A"  # A, B1, B2a, B2b (section 5.4)
    threshold: float = 0.5  # q_Th of eq. 5.2: the backup acts where q_hat > q_Th
    network: str = ""  # the risk network's file; "": the scene's committed one (results/risk/<scene>-<network>/)
    policy: str = ""  # the backup policy's file; "": the scene's committed one (results/policies/<scene>-backup-s0)

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown risk variant {self.variant!r}; valid: {', '.join(VARIANTS)}")
        t = self.threshold
        if isinstance(t, bool) or not (isinstance(t, (int, float)) and math.isfinite(t) and 0 <= t <= 1):
            raise ValueError(f"threshold must be a probability in [0, 1], got {t!r}")


@wp.kernel
def _choose_kernel(risk: wp.array(dtype=wp.float32), threshold: float, action: wp.array2d(dtype=wp.float32),
                   qdd_task: wp.array2d(dtype=wp.float32), backup: wp.array2d(dtype=wp.float32),
                   qdd_backup: wp.array2d(dtype=wp.float32), executed: wp.array2d(dtype=wp.float32),
                   qdd_next: wp.array2d(dtype=wp.float32), adjusted: wp.array(dtype=wp.int32)):
    """Eq. 5.2 per world and joint; a risk that is not a number counts as risky (fail closed)."""
    w, j = wp.tid()
    r = risk[w]
    risky = wp.isnan(r) or r > threshold
    if risky:
        executed[w, j] = backup[w, j]
        qdd_next[w, j] = qdd_backup[w, j]
    else:
        executed[w, j] = action[w, j]
        qdd_next[w, j] = qdd_task[w, j]
    if j == 0:
        adjusted[w] = wp.where(risky, 1, 0)


class RiskShield:
    """See the module's docstring. `forecast` must be set (by the environment) before each `filter`."""

    name = "risk"
    penalty = None
    needs_forecast = True

    def __init__(self, scene, dt: float = 0.1, config: RiskConfig | None = None, estimator=None, backup=None):
        if estimator is None or backup is None:
            raise ValueError("risk: no risk network or backup policy (build the shield through benchmark.registry, "
                             "which loads the config's files)")
        if scene.moving is None:
            raise ValueError(f"risk: scene {scene.name} has no moving obstacles (the risk shield is for space, "
                             "ball, human)")
        self.scene, self.dt = scene, float(dt)
        self.config = config or RiskConfig()
        self.device = scene.device
        self.estimator, self.backup = estimator, backup
        self.kinematic = KinematicShield(scene.limits, self.dt, device=self.device, dtype=np.float32)
        self.forecast = None

    def forecast_request(self) -> tuple[int, int, bool]:
        """The obstacles now (and at t + 1 for B2b: the thesis assumes them forecast accurately)."""
        return (2 if self.config.variant == "B2b" else 1), 1, True

    def reset(self, q, qd=None, qdd=None, worlds=None):
        pass

    def accepts_start(self, q, worlds=None):
        return accept_every_start(q, worlds)

    def risk(self, state, action) -> tuple[wp.array, wp.array]:
        """(q_hat (W,), the task action's next acceleration (W, J))."""
        f = self.forecast
        steps = self.forecast_request()[0]
        if f is None or f.steps < steps:
            raise ValueError(f"risk: needs a forecast of {steps} step(s) for this decision, got "
                             f"{None if f is None else f.steps} (the environment sets shield.forecast before every "
                             "step)")
        q, qd, qdd = state
        qdd_task = self.kinematic.next_acceleration(action, q, qd, qdd)
        after = (*self.kinematic.step(q, qd, qdd, qdd_task), f.observations[1] if f.steps > 1 else f.observations[0])
        return self.estimator((q, qd, qdd, f.observations[0]), action, after), qdd_task

    def filter(self, state, action) -> ShieldResult:
        """The executed action (eq. 5.2). info: `risk` (q_hat per world)."""
        q, qd, qdd = state
        risk, qdd_task = self.risk(state, action)
        backup = self.backup(q, qd, qdd, self.forecast.observations[0])
        qdd_backup = self.kinematic.next_acceleration(backup, q, qd, qdd)
        executed, qdd_next = wp.empty_like(qdd_backup), wp.empty_like(qdd_backup)
        adjusted = wp.empty(q.shape[0], dtype=wp.int32, device=self.device)
        wp.launch(_choose_kernel, dim=q.shape,
                  inputs=[risk, float(self.config.threshold), action, qdd_task, backup, qdd_backup],
                  outputs=[executed, qdd_next, adjusted], device=self.device)
        self.forecast = None  # one forecast per decision: a stale one is never used twice
        return ShieldResult(executed, adjusted, qdd_next, {"risk": risk})
