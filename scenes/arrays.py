"""Moving batched joint data between NumPy, torch and Warp without copies where possible.

Shields and scenes accept NumPy arrays, torch tensors or Warp arrays of shape (W, J) (or (J,) for one world, or
(W, S, J) for samples) and return the same kind. On the device, torch and Warp inputs of the right dtype are used
in place (no host copy); NumPy arrays are used in place on the CPU.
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
    added: int  # leading dimensions of size 1 added to the caller's array (a (J,) input is one world)


def _is_torch(x) -> bool:
    return type(x).__module__.startswith("torch")


def torch_device_matches(torch_device, device) -> bool:
    """Whether a torch device is the Warp device itself, not only of its type: a tensor on cuda:1 is not on
    cuda:0 (an index-less "cuda" means torch's current device)."""
    if torch_device.type != ("cuda" if device.is_cuda else "cpu"):
        return False
    if not device.is_cuda:
        return True
    index = torch_device.index
    if index is None:
        import torch

        index = torch.cuda.current_device()
    return index == device.ordinal


def share_torch_stream(device) -> None:
    """On a CUDA device, make torch's current stream of that device Warp's stream, so that tensors that share
    memory with Warp arrays (wp.to_torch / wp.from_torch) are read and written in order without a host
    synchronisation. (This way round, not Warp on torch's default stream: Warp captures CUDA graphs, e.g. the
    dynamic fidelity's tracking step, which the legacy default stream does not allow.) Nothing to do on a CPU."""
    device = wp.get_device(device)
    if not device.is_cuda:
        return
    import torch

    torch.cuda.set_stream(wp.stream_to_torch(wp.get_stream(device)))


def as_warp(x, name: str, dtype, device, num_joints: int, ndim: int = 2) -> tuple[wp.array, ArrayKind]:
    """`x` as a Warp array of `ndim` dimensions ending in `num_joints` on `device` (missing leading dimensions are
    taken as 1: a (J,) input is one world); a view where possible. Raises ValueError naming `name`."""
    np_dtype = np.dtype(dtype)
    scalar = warp_scalar(np_dtype)
    device = wp.get_device(device)
    if isinstance(x, wp.array):
        library = "warp"
        if x.dtype != scalar:
            raise ValueError(f"{name}: Warp array of dtype {x.dtype.__name__}, expected {np_dtype.name}")
        if x.device != device:
            raise ValueError(f"{name}: Warp array on {x.device}, expected {device}")
        arr = x
    elif _is_torch(x):
        import torch

        library = "torch"
        t = x.detach()
        want = torch.float64 if np_dtype == np.float64 else torch.float32
        if not torch_device_matches(t.device, device):
            raise ValueError(f"{name}: tensor on {t.device}, expected {device}")
        arr = wp.from_torch(t.to(want).contiguous(), dtype=scalar)
    else:
        library = "numpy"
        a = np.asarray(x)
        if not np.issubdtype(a.dtype, np.number):
            raise ValueError(f"{name}: expected numbers, got an array of {a.dtype}")
        arr = wp.array(np.ascontiguousarray(a, dtype=np_dtype), dtype=scalar, device=device, copy=not device.is_cpu)
    shape = tuple(arr.shape)
    if not 1 <= arr.ndim <= ndim or shape[-1] != num_joints:
        lead = ", ".join(["W", "S"][: ndim - 1])
        raise ValueError(f"{name}: expected shape ({lead}, {num_joints}) or with fewer leading dimensions, "
                         f"got {shape}")
    added = ndim - arr.ndim
    return (arr.reshape((1,) * added + shape) if added else arr), ArrayKind(library, added)


def hand_back(arr: wp.array, kind: ArrayKind, copy: bool = False):
    """`arr` as the kind and shape of array the caller passed in. copy=True for NumPy results of a buffer that is
    reused (on the CPU, `numpy()` shares the buffer's memory)."""
    if kind.added:
        arr = arr.reshape(arr.shape[kind.added:])
    if kind.library == "warp":
        return arr
    if kind.library == "torch":
        return wp.to_torch(arr)
    return arr.numpy().copy() if copy else arr.numpy()
