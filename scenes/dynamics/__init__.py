"""Robot dynamics for the scenes and the braking shield: batched inverse dynamics and setpoint tracking.

- `template.py`: `WorldTemplate`, one world of a finalised fixed-base Newton model as compact arrays
  (`world_template`; every world has the same robots), with Newton's joint-type codes converted into the
  project's `scenes.kinematics.JointType`; and `check_same_chain`, which checks that the template and the scene's
  `KinematicTree` describe the same chain (the scene runs it when it builds its inverse dynamics or tracker).
- `inverse.py`: `InverseDynamics`, tau = M(q) qdd + C(q, qd) qd + g(q) of setpoints of shape (W, S, J) (W worlds x
  S sample times x J joints), one recursive Newton-Euler Warp kernel, one thread per (world, sample). It reads the
  template, so it needs no Newton `State` per evaluation and is graph-capturable.
- `tracking.py`: `SetpointTracker`, the "dynamic" fidelity. It steps `newton.solvers.SolverMuJoCo` over one
  decision step split into sub-steps, with a joint-space PD drive plus the inverse-dynamics feedforward of the
  setpoints, clamped to the effort limits and applied as `control.joint_f`. The applied torques are therefore
  known exactly; they are reported per sub-step (`TrackingStep`).

Why not Newton's own joint-target PD (`control.joint_target_q/qd` with `joint_target_ke/kd`): tracking the iiwa
within a millidegree by PD alone takes stiffness ~ tau/e ~ 5e6 N m/rad, which is stable at a 4 ms step only
because MuJoCo's implicit integrators treat the actuator damping implicitly. The integrator then applies
f - kd (v' - v) while the actuator force that MuJoCo reports (`qfrc_actuator`) is the explicit f: the two differ
by kd h qdd (~35 N m per rad/s^2 at those gains), and the effort limit (`actfrcrange`) clamps f, not what is
applied, so a saturated joint is braked by the implicit damping instead of its torque. With the feedforward the PD
only has to correct small errors, the gains can be low enough for an explicit drive, and "applied = reported =
clamped" holds exactly. (tracking.py explains the sub-step timing that makes the setpoints an exact solution of
MuJoCo's discrete dynamics.)
"""

from scenes.dynamics.inverse import InverseDynamics
from scenes.dynamics.template import (
    WorldTemplate,
    check_same_chain,
    joint_frames,
    newton_joint_types,
    world_template,
)
from scenes.dynamics.tracking import (
    GAIN_REFERENCE_POSES,
    GAIN_REFERENCE_SEED,
    TRACKING_DAMPING_RATIO,
    TRACKING_OMEGA_H,
    UNLIMITED_SAMPLE_RANGE,
    SetpointTracker,
    TrackingStep,
)

__all__ = [
    "GAIN_REFERENCE_POSES",
    "GAIN_REFERENCE_SEED",
    "TRACKING_DAMPING_RATIO",
    "TRACKING_OMEGA_H",
    "UNLIMITED_SAMPLE_RANGE",
    "InverseDynamics",
    "SetpointTracker",
    "TrackingStep",
    "WorldTemplate",
    "check_same_chain",
    "joint_frames",
    "newton_joint_types",
    "world_template",
]
