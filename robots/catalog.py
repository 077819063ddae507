"""`load(name)`: a `RobotSpec` from the files in `robots/<name>/`.

Each robot folder holds `robot.toml` (where the description comes from, base link, tip points, where the
capsules are), `limits.toml` (the controlled joints and their limits) and the description's own files.
`robot.toml` keys:
- `description = "file.urdf"` (a file in the folder), or a `[description]` table with `package` and `file` for a
  URDF shipped by another Python package, which is sanitised into the cache (see `robots.third_party`);
- `licence`, `base_link`, `[[tip]]` tables with `link` and `offset`;
- `capsules = "urdf"` (the URDF's `<collision>` capsules) or the name of a TOML file with `[[capsule]]` tables.
"""

from __future__ import annotations

from pathlib import Path

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from robots import third_party, urdf
from robots.model import Capsule, RobotSpec
from robots.spec import JointLimits

ROBOTS_DIR = Path(__file__).resolve().parent
ROBOT_NAMES = ("iiwa7", "armar6", "armar6_front", "human")


def _read_toml(path: Path) -> dict:
    with path.open("rb") as f:
        return tomllib.load(f)


def _check_name(name: str) -> Path:
    if name not in ROBOT_NAMES:
        raise ValueError(f"unknown robot {name!r}; valid names: {', '.join(ROBOT_NAMES)}")
    return ROBOTS_DIR / name


def description_path(name: str) -> Path:
    """The URDF that Newton imports for robot `name` (for a packaged one: its sanitised copy in the cache)."""
    folder = _check_name(name)
    source = _read_toml(folder / "robot.toml")["description"]
    if isinstance(source, str):
        return folder / source
    return third_party.sanitised_copy(source["package"], source["file"], robot=name)


def read_capsules(path: Path) -> tuple[Capsule, ...]:
    """`[[capsule]]` tables with `link`, `p0`, `p1` (link frame, m) and `radius`."""
    return tuple(Capsule(link=c["link"], p0=c["p0"], p1=c["p1"], radius=c["radius"])
                 for c in _read_toml(path)["capsule"])


def load(name: str) -> RobotSpec:
    """The robot `name` (one of ROBOT_NAMES). ValueError for an unknown name, listing the valid ones, or when
    the robot's data files name joints or links that its URDF lacks."""
    folder = _check_name(name)
    info = _read_toml(folder / "robot.toml")
    path = description_path(name)
    limits = JointLimits.from_toml(folder / "limits.toml")
    capsules = (urdf.read_collision_capsules(path) if info["capsules"] == "urdf"
                else read_capsules(folder / info["capsules"]))
    tips = info["tip"]
    spec = RobotSpec(
        name=name, description_path=path, base_link=info["base_link"], joint_names=tuple(limits.names),
        limits=limits, tip_links=tuple(t["link"] for t in tips),
        tip_offsets=tuple(tuple(float(x) for x in t["offset"]) for t in tips), capsules=capsules,
        licence=info["licence"])
    _check_against_urdf(spec)
    return spec


def _check_against_urdf(spec: RobotSpec) -> None:
    """Names in the robot's data files must exist in its URDF: a typo fails here, not deep in a scene."""
    links = set(urdf.read_links(spec.description_path))
    movable = {j.name for j in urdf.movable_joints(spec.description_path)}
    problems = [f"joint {n!r} is not a movable joint of the URDF" for n in spec.joint_names if n not in movable]
    problems += [f"URDF joint {n!r} is missing from limits.toml" for n in sorted(movable - set(spec.joint_names))]
    named = [("base link", spec.base_link)] + [("tip link", t) for t in spec.tip_links]
    named += [("capsule link", c.link) for c in spec.capsules]
    problems += [f"{kind} {link!r} is not a link of the URDF" for kind, link in named if link not in links]
    children = {j.child for j in urdf.read_joints(spec.description_path)}
    if spec.base_link in children:
        problems.append(f"base link {spec.base_link!r} is not the URDF's root link")
    if problems:
        raise ValueError(f"robot {spec.name!r} ({spec.description_path}): " + "; ".join(problems))
