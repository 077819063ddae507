"""Per-joint kinematic and torque limits.

`JointLimits` is the one place where a robot's limits live in memory. Everything downstream (the kinematic
shield's kernels, the braking shield, observations) reads its arrays; nothing hard-codes a limit.

Conventions: one entry per controlled joint, SI units (rad or m). A continuous joint has no position limit
(stored as -inf/+inf). Velocity, acceleration and jerk ranges must contain zero strictly inside them, so that
standing still is always allowed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

JOINT_TYPES = ("revolute", "prismatic", "continuous")

# (field, is position) in the order the validation reports them.
_RANGES = (
    ("position", True),
    ("velocity", False),
    ("acceleration", False),
    ("jerk", False),
)


def _as_array(name: str, values, n: int | None) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(values, dtype=np.float64)).copy()
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D sequence of per-joint values, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name}: expected {n} values (one per joint), got {arr.shape[0]}")
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True, eq=False)
class JointLimits:
    """Limits of J joints. Build it with `JointLimits.from_arrays(...)` or `JointLimits.from_toml(...)`."""

    names: tuple[str, ...]
    types: tuple[str, ...]
    position_min: np.ndarray
    position_max: np.ndarray
    velocity_min: np.ndarray
    velocity_max: np.ndarray
    acceleration_min: np.ndarray
    acceleration_max: np.ndarray
    jerk_min: np.ndarray
    jerk_max: np.ndarray
    torque_max: np.ndarray | None = None

    def __post_init__(self):
        n = len(self.names)
        if n == 0:
            raise ValueError("JointLimits: at least one joint is required")
        if len(set(self.names)) != n:
            raise ValueError(f"JointLimits: joint names must be unique, got {list(self.names)}")
        if len(self.types) != n:
            raise ValueError(f"types: expected {n} values (one per joint), got {len(self.types)}")
        for name, kind in zip(self.names, self.types):
            if kind not in JOINT_TYPES:
                raise ValueError(f"joint {name!r}: type {kind!r} is not one of {JOINT_TYPES}")
        for field in dataclasses.fields(self):
            if field.name in ("names", "types", "torque_max"):
                continue
            object.__setattr__(self, field.name, _as_array(field.name, getattr(self, field.name), n))
        if self.torque_max is not None:
            object.__setattr__(self, "torque_max", _as_array("torque_max", self.torque_max, n))
        self._validate()

    # ----------------------------------------------------------------------------------------------
    def _validate(self):
        for i, (name, kind) in enumerate(zip(self.names, self.types)):
            for field, is_position in _RANGES:
                lo = getattr(self, f"{field}_min")[i]
                hi = getattr(self, f"{field}_max")[i]
                if is_position:
                    if kind == "continuous":
                        if not (lo == -math.inf and hi == math.inf):
                            raise ValueError(
                                f"joint {name!r}: a continuous joint has no position limits, got [{lo}, {hi}]")
                        continue
                    if not (math.isfinite(lo) and math.isfinite(hi)):
                        raise ValueError(
                            f"joint {name!r}: position limits must be finite for a {kind} joint, got [{lo}, {hi}]"
                            " (use type 'continuous' for a joint without position limits)")
                    if not lo < hi:
                        raise ValueError(f"joint {name!r}: position_min ({lo}) must be < position_max ({hi})")
                    continue
                if not (math.isfinite(lo) and math.isfinite(hi)):
                    raise ValueError(f"joint {name!r}: {field} limits must be finite, got [{lo}, {hi}]")
                if not hi > 0.0:
                    raise ValueError(f"joint {name!r}: {field}_max must be positive, got {hi}")
                if not lo < 0.0:
                    raise ValueError(f"joint {name!r}: {field}_min must be negative, got {lo}")
            if self.torque_max is not None:
                tau = self.torque_max[i]
                if not (math.isfinite(tau) and tau > 0.0):
                    raise ValueError(f"joint {name!r}: torque_max must be finite and positive, got {tau}")

    # ----------------------------------------------------------------------------------------------
    @classmethod
    def from_arrays(
        cls,
        *,
        velocity,
        acceleration,
        jerk,
        position=None,
        torque=None,
        names: Sequence[str] | None = None,
        types: Sequence[str] | None = None,
    ) -> "JointLimits":
        """Limits from per-joint arrays.

        `velocity`, `acceleration`, `jerk`: either maxima (the range is then symmetric, [-max, max]) or a pair
        `(min, max)` of arrays. `position`: a pair `(min, max)`; an entry of +-inf, or `types[i] ==
        "continuous"`, marks a joint without position limits. `torque`: per-joint maxima, optional.
        """

        def split(label, value):
            if isinstance(value, tuple) and len(value) == 2:
                return _as_array(f"{label}_min", value[0], None), _as_array(f"{label}_max", value[1], None)
            hi = _as_array(f"{label}_max", value, None)
            return -hi, hi

        v_lo, v_hi = split("velocity", velocity)
        a_lo, a_hi = split("acceleration", acceleration)
        j_lo, j_hi = split("jerk", jerk)
        if position is None:
            p_lo, p_hi = np.full(v_hi.shape, -math.inf), np.full(v_hi.shape, math.inf)
        else:
            if not (isinstance(position, tuple) and len(position) == 2):
                raise ValueError("position: expected a pair (position_min, position_max)")
            p_lo, p_hi = _as_array("position_min", position[0], None), _as_array("position_max", position[1], None)
        n = len(names) if names is not None else p_lo.shape[0]
        for label, arr in (("position_min", p_lo), ("position_max", p_hi), ("velocity", v_hi),
                           ("acceleration", a_hi), ("jerk", j_hi)):
            if arr.shape[0] != n:
                raise ValueError(f"{label}: expected {n} values (one per joint), got {arr.shape[0]}")
        names = tuple(names) if names is not None else tuple(f"joint_{i}" for i in range(n))
        if types is None:
            types = tuple("continuous" if (math.isinf(lo) and math.isinf(hi)) else "revolute"
                          for lo, hi in zip(p_lo, p_hi))
        return cls(names=names, types=tuple(types), position_min=p_lo, position_max=p_hi,
                   velocity_min=v_lo, velocity_max=v_hi, acceleration_min=a_lo, acceleration_max=a_hi,
                   jerk_min=j_lo, jerk_max=j_hi, torque_max=torque)

    @classmethod
    def from_mapping(cls, table: Mapping, source: str = "limits") -> "JointLimits":
        """Limits from a parsed TOML table with a `[[joint]]` array (see `robots/iiwa7/limits.toml`).

        Per joint: `name`, `type` (revolute, prismatic or continuous), `position = [min, max]` (not for
        continuous joints), `velocity`, `acceleration`, `jerk` (a maximum, or `[min, max]`), optional `torque`.
        A top-level `position_margin` shrinks every finite position range on both sides (the iiwa's 0.035 rad
        buffer).
        """
        joints = table.get("joint")
        if not joints:
            raise ValueError(f"{source}: expected at least one [[joint]] table")
        margin = float(table.get("position_margin", 0.0))
        fields = {k: [] for k in ("names", "types", "p_lo", "p_hi", "v_lo", "v_hi", "a_lo", "a_hi", "j_lo",
                                  "j_hi", "tau")}
        for k, joint in enumerate(joints):
            name = joint.get("name", f"joint_{k}")
            kind = joint.get("type", "revolute")

            def pair(key, joint=joint, name=name):
                if key not in joint:
                    raise ValueError(f"{source}: joint {name!r} has no {key!r}")
                value = joint[key]
                if isinstance(value, (list, tuple)):
                    if len(value) != 2:
                        raise ValueError(f"{source}: joint {name!r}: {key} must be a maximum or [min, max]")
                    return float(value[0]), float(value[1])
                return -float(value), float(value)

            if kind == "continuous":
                if "position" in joint:
                    raise ValueError(f"{source}: joint {name!r} is continuous and must not have a position range")
                p_lo, p_hi = -math.inf, math.inf
            else:
                p_lo, p_hi = pair("position")
                p_lo, p_hi = p_lo + margin, p_hi - margin
            fields["names"].append(name)
            fields["types"].append(kind)
            fields["p_lo"].append(p_lo)
            fields["p_hi"].append(p_hi)
            for key, short in (("velocity", "v"), ("acceleration", "a"), ("jerk", "j")):
                lo, hi = pair(key)
                fields[f"{short}_lo"].append(lo)
                fields[f"{short}_hi"].append(hi)
            fields["tau"].append(joint.get("torque"))
        if any(t is None for t in fields["tau"]) and not all(t is None for t in fields["tau"]):
            raise ValueError(f"{source}: give a torque for every joint or for none")
        torque = None if fields["tau"][0] is None else np.asarray(fields["tau"], dtype=np.float64)
        return cls(names=tuple(fields["names"]), types=tuple(fields["types"]),
                   position_min=fields["p_lo"], position_max=fields["p_hi"],
                   velocity_min=fields["v_lo"], velocity_max=fields["v_hi"],
                   acceleration_min=fields["a_lo"], acceleration_max=fields["a_hi"],
                   jerk_min=fields["j_lo"], jerk_max=fields["j_hi"], torque_max=torque)

    @classmethod
    def from_toml(cls, path: str | Path) -> "JointLimits":
        path = Path(path)
        with path.open("rb") as f:
            return cls.from_mapping(tomllib.load(f), source=str(path))

    # ----------------------------------------------------------------------------------------------
    @property
    def num_joints(self) -> int:
        return len(self.names)

    @property
    def continuous(self) -> np.ndarray:
        """Boolean mask of joints without position limits."""
        return np.array([t == "continuous" for t in self.types])

    def replace(self, **changes) -> "JointLimits":
        return dataclasses.replace(self, **changes)

    def for_time_step(self, dt: float) -> "JointLimits":
        """Cap the jerk at what one time step can use: |j| <= (a_max - a_min) / dt.

        A larger jerk cannot change anything (the acceleration range is crossed within one step), so the robot
        descriptions store the hardware jerk and the time step decides the rest, as in the thesis'
        min(2 a_max / dt, j_max).
        """
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be positive and finite, got {dt}")
        span = (self.acceleration_max - self.acceleration_min) / dt
        return self.replace(jerk_min=np.maximum(self.jerk_min, -span), jerk_max=np.minimum(self.jerk_max, span))

    def scaled(self, *, acceleration: float = 1.0, jerk: float = 1.0, velocity: float = 1.0,
               torque: float = 1.0) -> "JointLimits":
        """The same joints with velocity, acceleration, jerk and torque ranges scaled (e.g. braking limits)."""
        for label, s in (("velocity", velocity), ("acceleration", acceleration), ("jerk", jerk),
                         ("torque", torque)):
            if not (0.0 < s <= 1.0):
                raise ValueError(f"{label} scale must be in (0, 1], got {s}")
        return self.replace(
            velocity_min=self.velocity_min * velocity, velocity_max=self.velocity_max * velocity,
            acceleration_min=self.acceleration_min * acceleration,
            acceleration_max=self.acceleration_max * acceleration,
            jerk_min=self.jerk_min * jerk, jerk_max=self.jerk_max * jerk,
            torque_max=None if self.torque_max is None else self.torque_max * torque)

    def select(self, indices) -> "JointLimits":
        """A subset of the joints, in the given order."""
        idx = np.asarray(indices, dtype=np.int64)
        arrays = {f.name: getattr(self, f.name)[idx] for f in dataclasses.fields(self)
                  if f.name not in ("names", "types", "torque_max")}
        return JointLimits(names=tuple(self.names[i] for i in idx), types=tuple(self.types[i] for i in idx),
                           torque_max=None if self.torque_max is None else self.torque_max[idx], **arrays)

    @staticmethod
    def concatenate(parts: Sequence["JointLimits"], prefixes: Sequence[str] | None = None) -> "JointLimits":
        """The joints of several robots side by side (a scene's controlled joints)."""
        if prefixes is None:
            prefixes = [""] * len(parts)
        names = tuple(p + n for part, p in zip(parts, prefixes) for n in part.names)
        arrays = {f.name: np.concatenate([getattr(part, f.name) for part in parts])
                  for f in dataclasses.fields(JointLimits) if f.name not in ("names", "types", "torque_max")}
        torque = None
        if all(part.torque_max is not None for part in parts):
            torque = np.concatenate([part.torque_max for part in parts])
        return JointLimits(names=names, types=tuple(t for part in parts for t in part.types), torque_max=torque,
                           **arrays)

    def __repr__(self) -> str:
        return f"JointLimits({self.num_joints} joints: {', '.join(self.names)})"
