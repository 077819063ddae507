"""Moving batched joint data between NumPy, torch and Warp without copies where possible.

Shields accept NumPy arrays, torch tensors or Warp arrays of shape (W, J) (or (J,) for one world) and return
the same kind. On the shield's device, torch and Warp inputs of the shield's dtype are used in place (no host
copy); NumPy arrays are used in place on the CPU.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

_WARP_OF_NUMPY = {np.dtype(np.float32): wp.float32, np.dtype(np.float64): wp.float64}


def warp_scalar(dtype) -> type:
    try:
        return _WARP_OF_NUMPY[np.dtype(dtype)]
    except (KeyError, TypeError):
        raise ValueError(f"dtype must be float32 or float64, got {dtype!r}") from None


@dataclasses.dataclass(frozen=True)
class ArrayKind:
    """What the caller passed in, so that results can be handed back the same way."""

    library: str  # "numpy", "torch" or "warp"
    one_world: bool  # the input was (J,) rather than (W, J)


def _is_torch(x) -> bool:
    return type(x).__module__.startswith("torch")


def as_warp(x, name: str, dtype, device, num_joints: int) -> tuple[wp.array, ArrayKind]:
    """A (W, J) Warp view (or copy) of `x` on `device`; raises ValueError naming `name` on bad input."""
    np_dtype = np.dtype(dtype)
    scalar = warp_scalar(np_dtype)
    device = wp.get_device(device)
    if isinstance(x, wp.array):
        library = "warp"
        if x.dtype != scalar:
            raise ValueError(f"{name}: Warp array of dtype {x.dtype.__name__}, the shield uses {np_dtype.name}")
        if x.device != device:
            raise ValueError(f"{name}: Warp array on {x.device}, the shield runs on {device}")
        arr = x
    elif _is_torch(x):
        import torch

        library = "torch"
        t = x.detach()
        want = torch.float64 if np_dtype == np.float64 else torch.float32
        if t.device.type != ("cuda" if device.is_cuda else "cpu"):
            raise ValueError(f"{name}: tensor on {t.device}, the shield runs on {device}")
        if t.dtype != want:
            t = t.to(want)
        arr = wp.from_torch(t.contiguous(), dtype=scalar)
    else:
        library = "numpy"
        a = np.asarray(x)
        if not np.issubdtype(a.dtype, np.number):
            raise ValueError(f"{name}: expected numbers, got an array of {a.dtype}")
        a = np.ascontiguousarray(a, dtype=np_dtype)
        arr = wp.array(a, dtype=scalar, device=device, copy=not device.is_cpu)
    one_world = arr.ndim == 1
    if one_world:
        arr = arr.reshape((1, arr.shape[0]))
    if arr.ndim != 2 or arr.shape[1] != num_joints:
        raise ValueError(f"{name}: expected shape (W, {num_joints}) or ({num_joints},), got {tuple(x.shape)}")
    return arr, ArrayKind(library, one_world)


def hand_back(arr: wp.array, kind: ArrayKind):
    """`arr` as the kind of array the caller passed in."""
    if kind.one_world:
        arr = arr.reshape(arr.shape[1:])
    if kind.library == "warp":
        return arr
    if kind.library == "torch":
        return wp.to_torch(arr)
    return arr.numpy()
