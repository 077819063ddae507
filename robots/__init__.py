"""Robot descriptions and their limits. Imports nothing else of shieldbench.

`load(name)` gives a `RobotSpec` (URDF, controlled joints and limits, tip points, collision capsules) for one of
`ROBOT_NAMES`; `joint_limits(name)` reads only the limits.
"""

from pathlib import Path

from robots.catalog import ROBOT_NAMES, load
from robots.model import Capsule, RobotSpec
from robots.spec import JOINT_TYPES, JointLimits

ROBOTS_DIR = Path(__file__).resolve().parent


def joint_limits(name: str) -> JointLimits:
    """The joint limits stored in `robots/<name>/limits.toml`."""
    path = ROBOTS_DIR / name / "limits.toml"
    if not path.is_file():
        known = sorted(p.parent.name for p in ROBOTS_DIR.glob("*/limits.toml"))
        raise ValueError(f"unknown robot {name!r}; robots with limits: {', '.join(known)}")
    return JointLimits.from_toml(path)


__all__ = ["Capsule", "JOINT_TYPES", "JointLimits", "ROBOT_NAMES", "ROBOTS_DIR", "RobotSpec", "joint_limits",
           "load"]
