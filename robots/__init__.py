"""Robot descriptions and their limits. Imports nothing else of shieldbench."""

from pathlib import Path

from robots.spec import JOINT_TYPES, JointLimits

ROBOTS_DIR = Path(__file__).resolve().parent


def joint_limits(name: str) -> JointLimits:
    """The joint limits stored in `robots/<name>/limits.toml`."""
    path = ROBOTS_DIR / name / "limits.toml"
    if not path.is_file():
        known = sorted(p.parent.name for p in ROBOTS_DIR.glob("*/limits.toml"))
        raise ValueError(f"unknown robot {name!r}; robots with limits: {', '.join(known)}")
    return JointLimits.from_toml(path)


__all__ = ["JOINT_TYPES", "JointLimits", "joint_limits", "ROBOTS_DIR"]
